//! `bedload record`: SPT, sizing and MPT into one MCAP log.

use std::io::BufWriter;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};

use super::config::ConfigSource;
use super::signals::StopSignal;
use crate::config::Config;
use crate::config::{CouplingMode, OptionName, RoughnessRegime};
use crate::formulas::{self, TransportFormula};
use crate::log::encoding::Encoding;
use crate::log::topics::seconds;
use crate::log::topics::Stage;
use crate::log::writer::LogWriter;
use crate::output::Output;
use crate::physics::system::System;
use crate::record::{record, ExchangeStats, RecordError, RecordHooks, RunSummary, StageCounts};

/// Arguments of `bedload record`.
#[derive(Debug, clap::Args)]
pub struct RecordArgs {
    /// Config source.
    #[command(flatten)]
    pub source: ConfigSource,
    /// Output MCAP file.
    #[arg(short, long, default_value = "run.mcap")]
    pub output: PathBuf,
    /// Overwrite the output file if it exists.
    #[arg(long)]
    pub force: bool,
    /// No progress bars.
    #[arg(long, short)]
    pub quiet: bool,
    /// Message encoding of the data channels (sets `log.encoding`); `json`
    /// opens in Foxglove and Lichtblick.
    #[arg(long, value_enum)]
    pub encoding: Option<Encoding>,
}

/// Progress bars, and stopping on SIGINT, SIGTERM or SIGHUP.
struct Progress {
    quiet: bool,
    stop: StopSignal,
    bar: Option<ProgressBar>,
    dt: f64,
    started: Instant,
    stopped_at: Option<(Stage, f64)>,
    /// The log's file name (for the viewer note of a msgpack log).
    name: Option<String>,
}

impl RecordHooks for Progress {
    fn log_name(&self) -> Option<String> {
        self.name.clone()
    }

    fn stage_started(&mut self, stage: Stage, steps: u64) {
        self.started = Instant::now();
        if self.quiet {
            return;
        }
        let bar = ProgressBar::new(steps);
        bar.set_style(
            ProgressStyle::with_template("{prefix:>4} [{bar:32}] {msg} | ETA {eta}")
                .expect("static template")
                .progress_chars("=> "),
        );
        bar.set_prefix(stage.name().to_uppercase());
        bar.enable_steady_tick(Duration::from_millis(200));
        self.bar = Some(bar);
    }

    fn keep_going(&mut self, stage: Stage, sys: &System) -> bool {
        if sys.step % 256 == 0 {
            if let Some(bar) = &self.bar {
                bar.set_position(sys.step);
                bar.set_message(format!(
                    "t = {:.1} / {:.1} s | {:.0} steps/s",
                    sys.time(),
                    bar.length().unwrap_or(0) as f64 * self.dt,
                    sys.step as f64 / self.started.elapsed().as_secs_f64().max(1e-9)
                ));
            }
        }
        if self.stop.requested() {
            self.stopped_at = Some((stage, sys.time()));
            return false;
        }
        true
    }

    fn stage_finished(&mut self, _: Stage, c: &StageCounts) {
        if let Some(bar) = self.bar.take() {
            bar.set_position(c.totals.steps);
            bar.finish_with_message(format!(
                "t = {:.1} s, {:.0} steps/s",
                c.t_end,
                c.totals.steps as f64 / self.started.elapsed().as_secs_f64().max(1e-9)
            ));
            eprintln!();
        }
    }
}

/// Record a run.
pub fn run(args: &RecordArgs) -> anyhow::Result<ExitCode> {
    let mut cfg = args.source.resolve()?;
    if let Some(e) = args.encoding {
        cfg.log.encoding = e;
    }
    for c in cfg.consistency_checks().iter().filter(|c| c.warn) {
        eprintln!(
            "warning: {} = {} {} differs by more than 10 % from {} = {:.4} {} (Table 1 is not self-consistent; MODEL.md §9)",
            c.input, c.value, c.unit, c.derived_from, c.derived, c.unit
        );
    }
    if let Some(w) = cfg.roughness_warning() {
        eprintln!("warning: {w}");
    }
    // written as OUTPUT.partial, renamed into place once finished
    let inputs: Vec<&std::path::Path> = args.source.config.iter().map(|p| p.as_path()).collect();
    let mut out = Output::create_from(&args.output, args.force, &inputs)?;
    out.keep_on_failure();
    let opts = cfg.log.writer_options();
    let log = LogWriter::new(BufWriter::with_capacity(1 << 20, out.writer()?), &opts)
        .with_context(|| format!("cannot start the log {}", out.partial().display()))?;

    let mut progress = Progress {
        quiet: args.quiet,
        stop: StopSignal::install()?,
        bar: None,
        dt: cfg.time.dt,
        started: Instant::now(),
        stopped_at: None,
        name: args
            .output
            .file_name()
            .map(|n| n.to_string_lossy().into_owned()),
    };
    let wall = Instant::now();
    let mut written = args.output.clone();
    let summary = match record(&cfg, &args.source.preset, log, &mut progress) {
        Ok((summary, w)) => {
            drop(w);
            if summary.completed() {
                out.commit()?;
            } else {
                written = ended_early(out)?;
            }
            summary
        }
        Err(e @ RecordError::Sink(_)) => {
            // unfinished: the partial file stays for `bedload repair`
            let left = if out.partial() == out.target() {
                String::new() // a device or FIFO, written in place
            } else {
                format!(
                    "; what was written is left in {} (`bedload repair` recovers its complete chunks)",
                    out.partial().display()
                )
            };
            return Err(anyhow::Error::from(e).context(format!(
                "recording into {} failed{left}",
                args.output.display(),
            )));
        }
        Err(e) => {
            // a physics error: the file is finished, saying why it stopped
            let at = ended_early(out)?;
            return Err(anyhow::Error::from(e).context(format!(
                "recording into {} failed (the log {} is finished, its bedload.end says why)",
                args.output.display(),
                at.display()
            )));
        }
    };
    let size = std::fs::metadata(&written).map(|m| m.len()).unwrap_or(0);
    print_summary(&cfg, &summary, &written, size, wall.elapsed());
    if let Some((stage, t)) = progress.stopped_at {
        eprintln!(
            "interrupted by {}: stopped in the {} stage at t = {} s; {} is finished and readable up to there",
            progress.stop.name(),
            stage.name().to_uppercase(),
            seconds(t),
            written.display()
        );
        if written != args.output {
            eprintln!(
                "{} holds a complete run and was kept: --force replaces a complete run only with a complete one",
                args.output.display()
            );
        }
        return Ok(progress.stop.exit_code());
    }
    Ok(ExitCode::SUCCESS)
}

fn print_summary(
    cfg: &Config,
    s: &RunSummary,
    output: &std::path::Path,
    size: u64,
    wall: Duration,
) {
    let d = cfg.particle.diameter;
    if let Some(z) = &s.sizing {
        print_sizing(cfg, z);
    }
    print_stage_counts(cfg, "SPT", &s.spt);
    if let Some(m) = &s.mpt {
        print_stage_counts(cfg, "MPT", m);
        if let Some(x) = &m.exchange {
            print_exchange(cfg, x, m.t_end);
        }
    }
    for (name, c) in [("SPT", Some(&s.spt)), ("MPT", s.mpt.as_ref())] {
        if let Some(c) = c {
            print_flow(name, c);
        }
    }
    print_checks(cfg);
    print_regime(cfg);
    println!(
        "log-law zero level: {} d below the crests (y0 = {} m); d = {d} m",
        cfg.flow.zero_level,
        formulas::zero_level(d, cfg.flow.zero_level)
    );
    println!(
        "output:  {} ({:.1} MB, {} data channels) in {:.2} s wall",
        output.display(),
        size as f64 / 1e6,
        cfg.log.encoding.name(),
        wall.as_secs_f64()
    );
    println!("viewer:  {}", viewer_hint(s, output));
}

/// The sizing of MODEL.md §8.2.
fn print_sizing(cfg: &Config, z: &crate::physics::stages::Sizing) {
    println!(
        "sizing:  q_B = {:.4e} m²/s (q* = {:.4}, τ* = {}, {}), mean SPT velocity ū_p = {:.4} m/s",
        z.q_b,
        z.q_star,
        significant(z.tau_star),
        cfg.sizing.formula.name(),
        z.mean_u_spt
    );
    // a graded row's spheres are not all d (d_m) wide: L/d is not n_b there
    let d = cfg.particle.diameter;
    let unit = if cfg.sediment.is_some() { "d_m" } else { "d" };
    println!(
        "         N = {} grains, L = {} m = {} {unit} (n_b = {}), implied q = {:.4e} m²/s",
        z.n_particles,
        significant(z.length),
        significant(z.length / d),
        z.n_bed,
        z.implied_q_b
    );
}

/// `x` rounded to 6 significant digits and printed in its shortest form, so
/// that a derived value (τ* = u*²/((s − 1)·g·d), a sum of diameters) does
/// not print its round-off (0.17145769622833842 → 0.171458, 0.2040000…1 →
/// 0.204); values with fewer digits print as they are.
fn significant(x: f64) -> String {
    match format!("{x:.5e}").parse::<f64>() {
        Ok(r) if r.is_finite() => format!("{r}"),
        _ => format!("{x}"),
    }
}

/// A stage's event counts, with a warning for event-cap hits and a note on
/// steps with more than one event per grain.
fn print_stage_counts(cfg: &Config, name: &str, c: &StageCounts) {
    println!(
        "{name}:     {} steps, t = {} s{}; {} bed contacts ({} stops), {} pick-ups{}, {} particle collisions, {} steps with multiple events, {} event-cap hits, {} segment corrections",
        c.totals.steps,
        seconds(c.t_end),
        if c.completed { "" } else { " (stopped early)" },
        c.totals.bed_contacts,
        c.stops,
        c.pickups,
        match &c.exchange {
            Some(x) => format!(" ({} entrainments)", x.totals.entrained),
            None => String::new(),
        },
        c.totals.collisions,
        c.totals.multi_steps,
        c.totals.cap_hits,
        c.totals.segment_corrections,
    );
    if let Some(g) = &c.graded {
        let classes = cfg.class_count();
        let inside: Vec<String> = g.contacts_inside_envelope[..classes]
            .iter()
            .map(u64::to_string)
            .collect();
        println!(
            "graded:  {} rebounds on a hidden arc, contacts from inside the envelope per class {}, {} overlapping pair-steps (MODEL §18b)",
            g.rebound_hidden_arc,
            inside.join(" / "),
            g.overlap_pairs
        );
    }
    if c.totals.cap_hits > 0 {
        println!(
            "warning: the event cap ({} per grain and step) was hit in {} steps: reduce time.dt",
            cfg.collision.max_events_per_grain, c.totals.cap_hits
        );
    }
    if c.totals.multi_steps > 0 && name == "MPT" {
        println!(
            "note:    {} of {} steps had a grain in more than one event (the paper chose Δt to avoid this; they are resolved in time order)",
            c.totals.multi_steps, c.totals.steps
        );
    }
}

/// The exchange of MODEL.md §15: what the bed did, the mean `N`, and the
/// transport rate the model gives against Meyer-Peter–Müller.
fn print_exchange(cfg: &Config, x: &ExchangeStats, t_end: f64) {
    let t = &x.totals;
    let (d, s, g) = (
        cfg.particle.diameter,
        cfg.particle.density_ratio,
        cfg.fluid.gravity,
    );
    let theta = formulas::shields_number(cfg.flow.shear_velocity, s, g, d);
    let q_star = x.mean_q / formulas::transport_scale(s, g, d);
    let mpm = TransportFormula::MeyerPeterMuller.dimensionless_rate(theta);
    println!(
        "exchange: {} entrained, {} deposited, {} candidates blocked, {} capped over {} s; mean N = {:.2}; q* = {:.4} ({:.2}× Meyer-Peter–Müller's {:.4} at θ = {:.4})",
        t.entrained,
        t.deposited,
        t.blocked,
        t.capped,
        t_end,
        x.mean_n,
        q_star,
        q_star / mpm,
        mpm,
        theta
    );
    if cfg.flow.coupling == CouplingMode::TwoWay {
        // the stage's θ_f is taken at its reference class, the finest of a
        // graded bed (MODEL.md §18c); printed at d (d_m), as θ above
        let theta_f = match cfg.sediment.as_ref().filter(|s| s.classes.len() > 1) {
            Some(s) => x.mean_theta_f * s.classes[0].diameter / d,
            None => x.mean_theta_f,
        };
        println!(
            "          mean fluid Shields number at the bed θ_f = {:.4} (θ_c = {} of the pick-up rate)",
            theta_f, cfg.exchange.theta_c
        );
    }
}

/// The stress partition of a coupled stage (MODEL §12) and the rms of the
/// fluctuations of a turbulent one (§13).
fn print_flow(name: &str, c: &StageCounts) {
    if let Some(f) = &c.flow {
        println!(
            "flow:    {name} stress partition over {} column updates after t = {} s: fluid (τ_w) {:.3}, grains (drag) {:.3}, sum {:.3} of ρu*² = {:.3} Pa",
            f.updates,
            f.from_t,
            f.fluid_share(),
            f.grain_share(),
            f.fluid_share() + f.grain_share(),
            f.bed_stress
        );
    }
    if let Some(t) = &c.fluctuations {
        println!(
            "turb.:   {name} rms of the fluctuations seen: u' {:.4} m/s, v' {:.4} m/s ({} grain-steps)",
            t.rms_u, t.rms_v, t.samples
        );
    }
}

/// The near-bed regime of the flow and the §17 options in force: `k_s+`,
/// `k_s` and `k_s'`, and the lift.
fn print_regime(cfg: &Config) {
    println!(
        "regime:  k_s+ = u*·k_s/ν = {:.1}, k_s = {} m, k_s' = {:.6e} m (flow.roughness = {}{}); lift = {}",
        cfg.roughness_reynolds(),
        cfg.flow.roughness_height,
        cfg.effective_roughness_height(),
        cfg.flow.roughness.name(),
        match cfg.flow.roughness {
            RoughnessRegime::Rough => ": k_s' = k_s",
            RoughnessRegime::Transitional => ": k_s + 3.3·ν/u*",
        },
        match cfg.lift_coefficient() {
            Some(c_l) => format!("{} (C_L = {c_l}), on in both stages", cfg.flow.lift.name()),
            None => cfg.flow.lift.name(),
        }
    );
}

/// The Table 1 consistency checks (MODEL.md §9).
fn print_checks(cfg: &Config) {
    for c in cfg.consistency_checks() {
        println!(
            "check:   {} = {} {} vs {} = {:.4} {}{}",
            c.input,
            significant(c.value),
            c.unit,
            c.derived_from,
            c.derived,
            c.unit,
            if c.warn {
                "  WARNING: differ by > 10 %"
            } else {
                ""
            }
        );
    }
}

/// The commands that make the run open in Foxglove or Lichtblick, to paste
/// as printed (paths quoted for the shell; `--force` so that they work again
/// after a second `record --force`): the stage alone in json (one time axis,
/// the plots decode) and a layout framed for the log.
fn viewer_hint(s: &RunSummary, output: &std::path::Path) -> String {
    let stage = if s.mpt.is_some() { "mpt" } else { "spt" };
    let log = output.with_extension(format!("{stage}.json.mcap"));
    let layout = output.with_extension(format!("{stage}.layout.json"));
    format!(
        "bedload convert {} --stage {stage} -o {} --force && bedload layout {stage} --log {} -o {}\n         \
         then open {} in Foxglove or Lichtblick (File → Open local file) and import {} (Layouts → Import layout)",
        quoted(output),
        quoted(&log),
        quoted(output),
        quoted(&layout),
        log.display(),
        layout.display()
    )
}

/// A path in single quotes for a POSIX shell (a `'` in it as `'\''`).
fn quoted(p: &std::path::Path) -> String {
    format!("'{}'", p.display().to_string().replace('\'', "'\\''"))
}

/// Commit a log whose run ended early: over the target, unless the target
/// holds a complete run (kept; the log goes beside it). Where it went.
fn ended_early(out: Output) -> anyhow::Result<std::path::PathBuf> {
    let keep = crate::log::ended::holds_complete_run(out.target());
    Ok(out.commit_ended_early(keep)?)
}

#[cfg(test)]
mod tests {
    use super::significant;

    #[test]
    fn significant_drops_round_off_and_keeps_short_values() {
        assert_eq!(significant(0.17145769622833842), "0.171458");
        assert_eq!(significant(0.20400000000000001), "0.204");
        assert_eq!(significant(0.16), "0.16");
        assert_eq!(significant(47.0), "47");
        assert_eq!(significant(0.188 / 0.004), "47");
        assert_eq!(significant(1e-6), "0.000001");
    }
}
