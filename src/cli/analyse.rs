//! `bedload analyse LOG...`: replay logs into tables, figures and `summary.json`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context};

use super::provenance::Input;
use crate::analysis::figures::{self, PlotFormat};
use crate::analysis::{self, pool, summary, tables, HeightOrigin, Options};
use crate::log::run::RunRecordError;
use crate::log::topics::Stage;

/// Which stages to analyse.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum StageArg {
    /// Single-particle tracing only.
    Spt,
    /// Multiple-particle tracing only.
    Mpt,
    /// Both.
    All,
}

/// Arguments of `bedload analyse`.
#[derive(Debug, clap::Args)]
pub struct AnalyseArgs {
    /// Recorded logs (several: per-log results and pooled, with the spread
    /// between logs). An argument ending in `.csv` is a `bedload sweep`
    /// manifest: its logs with status `ok` are analysed.
    #[arg(required = true)]
    pub logs: Vec<PathBuf>,
    /// Output directory (default: LOG.analysis/ beside the first log, without its extension).
    #[arg(short, long)]
    pub out: Option<PathBuf>,
    /// Height bin width, in d.
    #[arg(long, default_value_t = Options::default().bin_width)]
    pub bin_width: f64,
    /// Height range LO:HI, in d.
    #[arg(long, default_value_t = default_range())]
    pub range: String,
    /// Spin-up to drop at the start of each stage, s.
    #[arg(long, default_value_t = Options::default().skip)]
    pub skip: f64,
    /// Averaging window T_a, s (a whole number of time steps).
    #[arg(long, default_value_t = Options::default().window)]
    pub window: f64,
    /// Reference height of the normalised profile (Fig. 12), in d.
    #[arg(long, default_value_t = Options::default().ref_height)]
    pub ref_height: f64,
    /// Origin of heights.
    #[arg(long, value_enum, default_value_t = Options::default().height_origin)]
    pub height_origin: HeightOrigin,
    /// Stages to analyse.
    #[arg(long, value_enum, default_value_t = StageArg::All)]
    pub stage: StageArg,
    /// Figures: png, svg or none.
    #[arg(long, value_enum, default_value_t = PlotFormat::Png)]
    pub plots: PlotFormat,
    /// Time of the first Fig. 8 snapshot (and start of Fig. 9), s into the MPT stage.
    #[arg(long, default_value_t = Options::default().snapshot_at)]
    pub snapshot_at: f64,
    /// Interval between the ten Fig. 8 snapshots, s.
    #[arg(long, default_value_t = Options::default().snapshot_every)]
    pub snapshot_every: f64,
    /// Grains drawn in Fig. 9 (those with the most particle collisions in the span).
    #[arg(long, default_value_t = Options::default().trajectory_grains)]
    pub trajectory_grains: usize,
    /// Time span of Fig. 9, s.
    #[arg(long, default_value_t = Options::default().trajectory_span)]
    pub trajectory_span: f64,
    /// `case` (sweep manifests only): pool per case, one output folder per
    /// case, `OUT/CASE/`, each with its logs and their pooled results;
    /// without it every log given, of every case, is pooled together.
    /// `class` (graded logs only, a `bedload.grains` record): the whole
    /// one-class analysis of the MPT stage for each size class's grains
    /// alone, in `OUT/class-I-dD/` (I the class index from 0, D its
    /// diameter in m), heights and lengths in that class's `d_i`; the
    /// mixture's analysis is the one without `--by class`. Both may be
    /// given (`--by case --by class`): `OUT/CASE/class-I-dD/`.
    #[arg(long, value_enum)]
    pub by: Vec<GroupBy>,
}

/// How `--by` groups the logs of sweep manifests.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum GroupBy {
    /// The manifest's `case` column.
    Case,
    /// The size classes of a graded log (MODEL.md §18d).
    Class,
}

/// `--range`'s default, `LO:HI` of [`Options::default`].
fn default_range() -> String {
    let (lo, hi) = Options::default().range;
    format!("{lo}:{hi}")
}

fn parse_range(s: &str) -> anyhow::Result<(f64, f64)> {
    let (a, b) = s
        .split_once(':')
        .with_context(|| format!("--range {s}: expected LO:HI, e.g. 0:12"))?;
    let a: f64 = a
        .trim()
        .parse()
        .with_context(|| format!("--range {s}: bad LO"))?;
    let b: f64 = b
        .trim()
        .parse()
        .with_context(|| format!("--range {s}: bad HI"))?;
    Ok((a, b))
}

impl AnalyseArgs {
    /// The options (validated where they are used: `analyse_log`).
    pub fn options(&self) -> anyhow::Result<Options> {
        let o = Options {
            bin_width: self.bin_width,
            range: parse_range(&self.range)?,
            skip: self.skip,
            window: self.window,
            ref_height: self.ref_height,
            height_origin: self.height_origin,
            stages: match self.stage {
                StageArg::Spt => vec![Stage::Spt.name()],
                StageArg::Mpt => vec![Stage::Mpt.name()],
                StageArg::All => vec![Stage::Spt.name(), Stage::Mpt.name()],
            },
            snapshot_at: self.snapshot_at,
            snapshot_every: self.snapshot_every,
            trajectory_grains: self.trajectory_grains,
            trajectory_span: self.trajectory_span,
            class: None,
        };
        // checked once, by the analysis of each log before it opens the file
        Ok(o)
    }

    fn out_dir(&self) -> PathBuf {
        match &self.out {
            Some(o) => o.clone(),
            None => {
                let first = &self.logs[0];
                let stem = first
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_else(|| "run".into());
                first.with_file_name(format!("{stem}.analysis"))
            }
        }
    }
}

/// Whether an input is a sweep manifest (`*.csv`).
fn is_manifest(p: &Path) -> bool {
    p.extension()
        .is_some_and(|e| e.to_string_lossy().eq_ignore_ascii_case("csv"))
}

/// The inputs with every manifest (`*.csv`) replaced by its logs (found
/// relative to the manifest's folder), in order, each with its group.
pub fn expand_inputs(inputs: &[PathBuf], by_case: bool) -> anyhow::Result<Vec<Input>> {
    let mut out = Vec::new();
    for p in inputs {
        if is_manifest(p) {
            out.extend(
                crate::sweep::resolve::ok_rows(p)?
                    .into_iter()
                    .map(|l| Input {
                        path: l.path.clone(),
                        group: by_case.then(|| l.case.clone()),
                        manifest: Some((p.clone(), l)),
                    }),
            );
        } else if by_case {
            bail!(
                "--by case: {} is not a sweep manifest (*.csv); cases come from a manifest's `case` column",
                p.display()
            );
        } else {
            out.push(Input {
                path: p.clone(),
                group: None,
                manifest: None,
            });
        }
    }
    Ok(out)
}

/// Runs `bedload analyse`. Exit code 0, or 3 when an input is truncated
/// (results written, flagged partial); errors give 1 (see `main`).
/// glibc's malloc raises its mmap threshold each time a large block is
/// freed, after which buffers of varying size (chunks, table columns) come
/// from the heap and leave holes it cannot return: peak RSS then creeps up
/// with the length of the log although the live heap does not. A fixed
/// threshold of 64 KiB hands every large block back to the system on free.
fn fix_malloc_mmap_threshold() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets a glibc tuning parameter; it is called on
    // the main thread before the analysis allocates anything large.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 64 << 10);
    }
}

pub fn run(args: &AnalyseArgs) -> anyhow::Result<ExitCode> {
    fix_malloc_mmap_threshold();
    let o = args.options()?;
    let by_class = args.by.contains(&GroupBy::Class);
    let inputs = expand_inputs(&args.logs, args.by.contains(&GroupBy::Case))?;
    // groups in order of first appearance: one output folder each
    let mut groups: Vec<(Option<String>, Vec<Input>)> = Vec::new();
    for i in inputs {
        match groups.iter_mut().find(|(k, _)| *k == i.group) {
            Some((_, v)) => v.push(i),
            None => groups.push((i.group.clone(), vec![i])),
        }
    }
    let mut partial = false;
    for m in args.logs.iter().filter(|p| is_manifest(p)) {
        for why in crate::sweep::resolve::not_ok_rows(m) {
            eprintln!("warning: left out: {why}");
            partial = true;
        }
    }
    for (g, paths) in &groups {
        let dir = match g {
            Some(case) => args.out_dir().join(case),
            None => args.out_dir(),
        };
        partial |= if by_class {
            analyse_by_class(args, &o, paths, &dir)?
        } else {
            analyse_group(args, &o, paths, &dir)?
        };
    }
    if partial {
        eprintln!("warning: results are partial: at least one log is truncated, damaged, not complete, or of a run that ended early (exit code 3)");
        return Ok(ExitCode::from(3));
    }
    Ok(ExitCode::SUCCESS)
}

/// `--by class`: the one-class analysis of each size class of the graded
/// logs `inputs` (all of the same classes), class `i` into
/// `dir/class-i-dD_i/`; whether a result is partial.
fn analyse_by_class(
    args: &AnalyseArgs,
    o: &Options,
    inputs: &[Input],
    dir: &Path,
) -> anyhow::Result<bool> {
    if args.stage == StageArg::Spt {
        bail!("--by class analyses the MPT stage only (the SPT stage's grain has no class): leave out --stage spt");
    }
    let mut diameters: Option<(Vec<f64>, &Path)> = None;
    for input in inputs {
        let p = &input.path;
        let g = analysis::read_grains(p)
            .with_context(|| format!("--by class: reading {}", p.display()))?;
        let Some(g) = g.filter(|g| g.diameters().len() > 1) else {
            bail!(
                "--by class: {} has no bedload.grains record: it is a log of one size class, and --by class needs a graded log (a [sediment] table of more than one class); analyse it without --by class",
                p.display()
            );
        };
        let d = g.diameters();
        match &diameters {
            None => diameters = Some((d, p)),
            Some((d0, p0)) if *d0 != d => bail!(
                "--by class: {} has size classes {:?} m and {} {:?} m; the logs analysed together must have the same classes",
                p0.display(),
                d0,
                p.display(),
                d
            ),
            Some(_) => {}
        }
    }
    let Some((diameters, _)) = diameters else {
        return analyse_group(args, o, inputs, dir);
    };
    let mut partial = false;
    for (i, d) in diameters.iter().enumerate() {
        let sub = dir.join(format!("class-{i}-d{d}"));
        println!(
            "--by class: class {i} (d = {} mm) into {}",
            d * 1e3,
            sub.display()
        );
        let oc = Options {
            class: Some(i as u8),
            stages: vec![Stage::Mpt.name()],
            ..o.clone()
        };
        partial |= analyse_group(args, &oc, inputs, &sub)?;
    }
    Ok(partial)
}

/// Analyse `inputs` per log and pooled into `dir`; whether a result is partial.
fn analyse_group(
    args: &AnalyseArgs,
    o: &Options,
    inputs: &[Input],
    dir: &Path,
) -> anyhow::Result<bool> {
    let o = o.clone();
    let started = std::time::Instant::now();
    let figs = args.plots != PlotFormat::None;
    let mut logs: Vec<analysis::LogResult> = Vec::new();
    let mut sources = Vec::new();
    let mut left_out = false;
    for input in inputs {
        let (p, k) = (&input.path, logs.len());
        let mut r = match (analyse_one(p, k, &o, figs && k == 0), &input.manifest) {
            (Ok(r), _) => r,
            (Err(e), None) => return Err(e),
            (Err(e), Some((m, row))) => {
                // one damaged log of a manifest: the others are analysed
                eprintln!(
                    "error: {e:#}\n  left out: row {} of {} (task {}, case {}, seed {}) is failed, not ok; record it again with `bedload sweep PLAN --out {} --task {}` (or the local sweep, which redoes it)",
                    row.row,
                    m.display(),
                    row.task,
                    row.case,
                    row.seed,
                    m.parent().map_or(".".into(), |d| d.display().to_string()),
                    row.task
                );
                left_out = true;
                continue;
            }
        };
        for w in &r.warnings {
            eprintln!("warning: {}: {w}", p.display());
        }
        // Labels must be unique across logs.
        if logs.iter().any(|l| l.label == r.label) {
            r.label = format!("{}#{}", r.label, k + 1);
        }
        logs.push(r);
        sources.push(input);
    }
    if logs.is_empty() {
        eprintln!(
            "error: no log of {} could be analysed: nothing written there",
            dir.display()
        );
        return Ok(true);
    }
    let pooled: Vec<pool::Pooled<'_>> = Stage::ALL
        .iter()
        .filter_map(|&s| pool::pool(&logs, s))
        .collect();
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    tables::write_all(dir, &logs, &pooled, &o)?;
    let has_exchange = logs
        .iter()
        .any(|l| l.stages.iter().any(|r| r.exchange.is_some()));
    let has_classes = s_has_classes(&logs);
    let mut flow_tables = crate::analysis::flow::write_tables(dir, &logs)?;
    flow_tables.extend(crate::analysis::lift::write_table(dir, &logs)?);
    let written = figures::write_all(dir, args.plots, &logs, &pooled, &o)?;
    let mut s = summary::build(&logs, &pooled, &o);
    super::provenance::complete_summary(&mut s, &logs, &sources);
    s.partial |= left_out;
    let path = dir.join("summary.json");
    let json = serde_json::to_string_pretty(&s)?;
    crate::output::write_whole(&path, (json + "\n").as_bytes())
        .with_context(|| format!("writing {}", path.display()))?;
    for l in &s.logs {
        for (stage, st) in &l.stages {
            print_stage(&l.label, stage, st, l.partial);
        }
    }
    println!(
        "wrote {} tables (csv + parquet), {} figures and summary.json to {} in {:.2} s",
        6 + flow_tables.len() + usize::from(has_exchange) * 3 + usize::from(has_classes) * 3,
        written.len(),
        dir.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(s.partial)
}

/// Analyses log `k` of the group, naming the record a format or config
/// error is in.
fn analyse_one(
    p: &Path,
    k: usize,
    o: &Options,
    figures: bool,
) -> anyhow::Result<analysis::LogResult> {
    analysis::analyse_log(p, k, o, figures)
        .map_err(|e| {
            let bad_run = matches!(
                &e,
                analysis::AnalysisError::Run(
                    RunRecordError::UnknownFormat(_) | RunRecordError::BadConfig(_)
                )
            );
            let e = anyhow::Error::from(e);
            if bad_run {
                e.context("in its bedload.run metadata record")
            } else {
                e
            }
        })
        .with_context(|| format!("analysing {}", p.display()))
}

/// The printed lines of one stage of one log: its scalars, and with a
/// coupled column or turbulence their MODEL §14 summaries.
fn print_stage(label: &str, stage: &str, st: &summary::StageSummary, partial: bool) {
    println!(
        "{label} {stage}: {} samples over {:.3} s, mean u {} m/s, q {} m²/s, {} saltations{}",
        st.samples,
        st.duration_s.unwrap_or(0.0),
        fmt_opt(st.mean_u),
        fmt_opt(st.q),
        st.saltations,
        if partial { " (PARTIAL)" } else { "" }
    );
    if let Some(f) = &st.flow {
        println!(
            "{label} {stage}: stress partition over {} flow messages: fluid (τ_w) {} + grains (drag) {} = {} of ρu*²; 1 − U/U_log at y/d {}",
            f.messages,
            fmt_opt(f.tau_wall_share),
            fmt_opt(f.drag_share),
            fmt_opt(f.sum),
            f.reduction_at
                .iter()
                .map(|(h, r)| format!("{h}: {}", r.map_or("n/a".into(), |r| format!("{:.3}", r))))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    if let Some(t) = &st.turbulence {
        println!(
            "{label} {stage}: fluctuations rms u' {} m/s, v' {} m/s; below 5 d rms/target u' {}, v' {}, correlation {} (target {})",
            fmt_opt(t.rms_uf),
            fmt_opt(t.rms_vf),
            fmt_opt(t.rms_uf_over_target_below_5d),
            fmt_opt(t.rms_vf_over_target_below_5d),
            fmt_opt(t.correlation_below_5d),
            fmt_opt(t.target_r_below_5d),
        );
    }
    if let Some(l) = &st.lift {
        println!(
            "{label} {stage}: lift (flow.lift on) mean a_L/G_y {}, negative in {} and above G_y in {} of {} samples{}",
            fmt_opt(Some(l.mean_lift_over_g_y)),
            fmt_opt(Some(l.fraction_negative)),
            fmt_opt(Some(l.fraction_above_g_y)),
            l.samples,
            if l.exact {
                ""
            } else {
                " (coupled, /mpt/flow not logged at every update: the column's deviation is the latest logged)"
            }
        );
    }
    if let Some(x) = &st.exchange {
        print_exchange(&format!("{label} {stage}"), x);
    }
    if let Some(g) = &st.graded {
        print_graded(&format!("{label} {stage}"), g);
    }
}

/// Whether some stage of the logs is graded (the `classes` table is written).
fn s_has_classes(logs: &[analysis::LogResult]) -> bool {
    logs.iter().any(|l| {
        l.stages
            .iter()
            .any(|r| crate::analysis::classes::summary(r).is_some())
    })
}

/// The printed lines of MODEL.md §18d (graded logs): one per class and
/// the mixture's.
fn print_graded(at: &str, g: &crate::analysis::classes::GradedSummary) {
    let f3 = |v: f64| {
        if v.is_finite() {
            format!("{v:.3}")
        } else {
            "n/a".into()
        }
    };
    for c in &g.classes {
        println!(
            "{at}: class {} d {} mm (d/d_m' {}, F' {}): ⟨N⟩ {}, q {} m²/s, p {}, p/F' {} (W&C {}), W* {} against W&C {} at φ {}: ratio {}{}",
            c.class,
            c.diameter_m * 1e3,
            f3(c.size_ratio),
            f3(c.fraction),
            f3(c.n_mean),
            fmt_opt(Some(c.q)),
            f3(c.share),
            f3(c.share_over_fraction),
            f3(c.wc_share_over_fraction),
            f3(c.w_star),
            f3(c.wc_w_star),
            f3(c.wc_phi),
            f3(c.w_star_over_wc),
            match (c.w_star_coupled, c.w_star_over_wc_coupled) {
                (Some(w), Some(r)) => format!("; coupled W* {} ratio {}", f3(w), f3(r)),
                _ => String::new(),
            }
        );
    }
    let o3 = |v: Option<f64>| v.map_or("n/a".into(), f3);
    for c in &g.classes {
        let x = &c.exchange;
        println!(
            "{at}: class {} exchange: {} entrained/s, {} of candidates blocked, {} deposited/s; {} lives, residence {} s (median {}), step {} d_i (median {})",
            c.class,
            o3(x.entrained_per_s),
            o3(x.blocked_fraction),
            o3(x.deposited_per_s),
            x.lives.unwrap_or(0),
            o3(x.residence_mean_s),
            o3(x.residence_median_s),
            o3(x.step_length_mean_d),
            o3(x.step_length_median_d),
        );
    }
    let k = &g.counters;
    let o = |v: Option<u64>| v.map_or("n/a".into(), |v| v.to_string());
    println!(
        "{at}: counters: {} rebounds on a hidden arc, {} contacts from inside the envelope, {} overlapping pair-steps",
        o(k.rebound_hidden_arc),
        o(k.contacts_inside_envelope),
        o(k.overlap_pairs),
    );
    println!(
        "{at}: mixture Σq {} m²/s, equal-mobility ratio {} (W&C {}), τ/τ_rm {}, d_m' {} mm, d_g' {} mm, F_s' {}",
        fmt_opt(Some(g.total_q)),
        o3(g.equal_mobility_ratio),
        o3(g.wc_equal_mobility_ratio),
        f3(g.tau_over_tau_rm),
        f3(g.d_m_realised * 1e3),
        f3(g.d_g_realised * 1e3),
        f3(g.sand_fraction),
    );
}

/// The printed lines of MODEL.md §16 (exchange logs).
fn print_exchange(at: &str, x: &crate::analysis::exchange::ExchangeSummary) {
    let f3 = |v: Option<f64>| v.map_or("n/a".into(), |v| format!("{v:.3}"));
    let f4 = |v: Option<f64>| v.map_or("n/a".into(), |v| format!("{v:.4}"));
    println!(
        "{at}: N mean {} sd {} (min {}, max {}), variance/mean {}; q {} m²/s, q* {} at θ {}",
        f3(x.n_mean),
        f3(x.n_sd),
        x.n_min.map_or("n/a".into(), |v| v.to_string()),
        x.n_max.map_or("n/a".into(), |v| v.to_string()),
        f3(x.n_variance_to_mean),
        fmt_opt(x.q_mean),
        f4(x.q_star),
        f4(x.theta),
    );
    println!(
        "{at}: q* / formula: {}",
        x.formulas
            .iter()
            .map(|f| format!("{} {} (q* {})", f.formula, f3(f.ratio), f4(f.q_star)))
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!(
        "{at}: exchange per s: {} entrained, {} blocked ({} of candidates), {} capped, {} deposited; candidate rate per surface grain {} /s (made {} /s) against the formula's {} /s: ratio {}",
        f3(x.per_s[0]),
        f3(x.per_s[1]),
        f3(x.blocked_fraction),
        f3(x.per_s[2]),
        f3(x.per_s[3]),
        f4(x.candidate_rate_per_surface_grain),
        f4(x.entrainment_rate_per_surface_grain),
        f4(x.formula_rate_per_surface_grain),
        f3(x.candidate_over_formula),
    );
    println!(
        "{at}: lives: {} complete ({} shorter than one saltation), cut by the start {}, the end {}, both {}; residence mean {} s median {} s; step length mean {} d median {} d",
        x.lives_complete,
        x.lives_short,
        x.lives_cut_start,
        x.lives_cut_end,
        x.lives_cut_both,
        f3(x.residence_s.mean),
        f3(x.residence_s.median),
        f3(x.step_length_d.mean),
        f3(x.step_length_d.median),
    );
    println!(
        "{at}: Little (clipped lives) ⟨N⟩·T {} = Σ time {} grain-s (ratio {}); transport ⟨q⟩·T {} = (A3·d²/L)·Σ advance {} m² (ratio {}); complete lives: ⟨N⟩ {} vs rate·⟨T_r⟩ {} (ratio {}), ⟨q⟩ {} vs rate·⟨Λ⟩·A3·d²/L {} (ratio {})",
        f4(x.little_clipped.left),
        f4(x.little_clipped.right),
        f4(x.little_clipped.ratio),
        fmt_opt(x.transport_clipped.left),
        fmt_opt(x.transport_clipped.right),
        f4(x.transport_clipped.ratio),
        f3(x.little_complete.left),
        f3(x.little_complete.right),
        f4(x.little_complete.ratio),
        fmt_opt(x.transport_complete.left),
        fmt_opt(x.transport_complete.right),
        f4(x.transport_complete.ratio),
    );
    if x.steps_theta_f_coupled > 0 {
        println!(
            "{at}: mean θ_f {} (coupled column, {} steps) against θ_c {}",
            f4(x.theta_f_mean),
            x.steps_theta_f_coupled,
            f4(x.theta_c),
        );
    }
}

fn fmt_opt(x: Option<f64>) -> String {
    x.map(|v| format!("{v:.6}")).unwrap_or_else(|| "n/a".into())
}
