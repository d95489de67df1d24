//! `bedload analyse LOG...`: replay logs into tables, figures and `summary.json`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context};

use crate::analysis::figures::{self, PlotFormat};
use crate::analysis::{self, pool, summary, tables, HeightOrigin, Options};
use crate::log::run::RunError;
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
    #[arg(long, default_value_t = 0.25)]
    pub bin_width: f64,
    /// Height range LO:HI, in d.
    #[arg(long, default_value = "0:12")]
    pub range: String,
    /// Spin-up to drop at the start of each stage, s.
    #[arg(long, default_value_t = 0.0)]
    pub skip: f64,
    /// Averaging window T_a, s (a whole number of time steps).
    #[arg(long, default_value_t = 1.0)]
    pub window: f64,
    /// Reference height of the normalised profile (Fig. 12), in d.
    #[arg(long, default_value_t = 4.1)]
    pub ref_height: f64,
    /// Origin of heights.
    #[arg(long, value_enum, default_value_t = HeightOrigin::Centres)]
    pub height_origin: HeightOrigin,
    /// Stages to analyse.
    #[arg(long, value_enum, default_value_t = StageArg::All)]
    pub stage: StageArg,
    /// Figures: png, svg or none.
    #[arg(long, value_enum, default_value_t = PlotFormat::Png)]
    pub plots: PlotFormat,
    /// Time of the first Fig. 8 snapshot (and start of Fig. 9), s into the MPT stage.
    #[arg(long, default_value_t = 1.0)]
    pub snapshot_at: f64,
    /// Interval between the ten Fig. 8 snapshots, s.
    #[arg(long, default_value_t = 0.01)]
    pub snapshot_every: f64,
    /// Grains drawn in Fig. 9 (those with the most particle collisions in the span).
    #[arg(long, default_value_t = 3)]
    pub trajectory_grains: usize,
    /// Time span of Fig. 9, s.
    #[arg(long, default_value_t = 1.0)]
    pub trajectory_span: f64,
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
    /// The validated options.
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
        };
        o.validate()?;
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

/// Splits one CSV line into fields (RFC 4180 quoting: `"a,b"`, `""` for `"`).
fn csv_fields(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', true) => quoted = false,
            ('"', false) if cur.is_empty() => quoted = true,
            (',', false) => out.push(std::mem::take(&mut cur)),
            (c, _) => cur.push(c),
        }
    }
    out.push(cur);
    out
}

/// The logs of a `bedload sweep` manifest (`task,case,seed,log,status,...`):
/// the `log` column of the rows whose `status` is `ok`. A log path is taken
/// relative to the current directory (as the sweep wrote it: `DIR/x.mcap`)
/// and, if no file is there, relative to the manifest's directory; failing
/// both, its file name in the manifest's directory (where the sweep wrote
/// it), so a manifest works from any directory.
pub fn manifest_logs(manifest: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let text = std::fs::read_to_string(manifest)
        .with_context(|| format!("cannot read manifest {}", manifest.display()))?;
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header = csv_fields(
        lines
            .next()
            .with_context(|| format!("manifest {} is empty", manifest.display()))?,
    );
    let col = |name: &str| {
        header.iter().position(|h| h.trim() == name).with_context(|| {
            format!(
                "manifest {}: no `{name}` column in the header (expected task,case,seed,log,status,...)",
                manifest.display()
            )
        })
    };
    let (log_col, status_col) = (col("log")?, col("status")?);
    let base = manifest.parent().unwrap_or(Path::new(""));
    let mut logs = Vec::new();
    for (k, line) in lines.enumerate() {
        let f = csv_fields(line);
        let row = k + 2;
        let (Some(log), Some(status)) = (f.get(log_col), f.get(status_col)) else {
            bail!(
                "manifest {} line {row}: {} fields, the header has {}",
                manifest.display(),
                f.len(),
                header.len()
            );
        };
        if status.trim() != "ok" {
            continue;
        }
        let p = PathBuf::from(log.trim());
        let alt = base.join(&p);
        // `bedload sweep --out DIR` writes its logs beside the manifest.
        let beside = p.file_name().map(|n| base.join(n));
        if p.is_file() {
            logs.push(p);
        } else if alt.is_file() {
            logs.push(alt);
        } else if let Some(b) = beside.filter(|b| b.is_file()) {
            logs.push(b);
        } else {
            bail!(
                "manifest {} line {row}: log {} found neither relative to the current directory nor as {}",
                manifest.display(),
                p.display(),
                alt.display()
            );
        }
    }
    if logs.is_empty() {
        bail!("manifest {}: no row with status ok", manifest.display());
    }
    Ok(logs)
}

/// The inputs with every manifest (`*.csv`) replaced by its logs, in order.
pub fn expand_inputs(inputs: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in inputs {
        let is_csv = p
            .extension()
            .is_some_and(|e| e.to_string_lossy().eq_ignore_ascii_case("csv"));
        if is_csv {
            out.extend(manifest_logs(p)?);
        } else {
            out.push(p.clone());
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
    let started = std::time::Instant::now();
    let figs = args.plots != PlotFormat::None;
    let inputs = expand_inputs(&args.logs)?;
    let mut logs: Vec<analysis::LogResult> = Vec::new();
    for (k, p) in inputs.iter().enumerate() {
        let mut r = analysis::analyse_log(p, k, &o, figs && k == 0)
            .map_err(|e| {
                // name the record a format or config error is in
                let bad_run = matches!(
                    &e,
                    analysis::AnalysisError::Run(
                        RunError::UnknownFormat(_) | RunError::BadConfig(_)
                    )
                );
                let e = anyhow::Error::from(e);
                if bad_run {
                    e.context("in its bedload.run metadata record")
                } else {
                    e
                }
            })
            .with_context(|| format!("analysing {}", p.display()))?;
        for w in &r.warnings {
            eprintln!("warning: {}: {w}", p.display());
        }
        // Labels must be unique across logs.
        if logs.iter().any(|l| l.label == r.label) {
            r.label = format!("{}#{}", r.label, k + 1);
        }
        logs.push(r);
    }
    let pooled: Vec<pool::Pooled<'_>> = Stage::ALL
        .iter()
        .filter_map(|&s| pool::pool(&logs, s))
        .collect();
    let dir = args.out_dir();
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    tables::write_all(&dir, &logs, &pooled, &o)?;
    let written = figures::write_all(&dir, args.plots, &logs, &pooled, &o)?;
    let s = summary::build(&logs, &pooled, &o);
    let path = dir.join("summary.json");
    let json = serde_json::to_string_pretty(&s)?;
    std::fs::write(&path, json + "\n").with_context(|| format!("writing {}", path.display()))?;

    for l in &s.logs {
        for (stage, st) in &l.stages {
            println!(
                "{} {}: {} samples over {:.3} s, mean u {} m/s, q {} m²/s, {} saltations{}",
                l.label,
                stage,
                st.samples,
                st.duration_s.unwrap_or(0.0),
                fmt_opt(st.mean_u),
                fmt_opt(st.q),
                st.saltations,
                if l.partial { " (PARTIAL)" } else { "" }
            );
        }
    }
    println!(
        "wrote {} tables (csv + parquet), {} figures and summary.json to {} in {:.2} s",
        6,
        written.len(),
        dir.display(),
        started.elapsed().as_secs_f64()
    );
    if s.partial {
        eprintln!("warning: results are partial: at least one log is truncated (exit code 3)");
        return Ok(ExitCode::from(3));
    }
    Ok(ExitCode::SUCCESS)
}

fn fmt_opt(x: Option<f64>) -> String {
    x.map(|v| format!("{v:.6}")).unwrap_or_else(|| "n/a".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_fields_handle_quotes() {
        assert_eq!(csv_fields("a,b,,c"), ["a", "b", "", "c"]);
        assert_eq!(
            csv_fields(r#"1,"x,y.mcap","say ""hi""",ok"#),
            ["1", "x,y.mcap", r#"say "hi""#, "ok"]
        );
    }

    #[test]
    fn manifest_rows_ok_only_relative_to_cwd_or_manifest() {
        let dir = tempfile::tempdir().unwrap();
        let sub = dir.path().join("sweep");
        std::fs::create_dir(&sub).unwrap();
        std::fs::write(sub.join("a.mcap"), b"x").unwrap();
        std::fs::write(sub.join("b,1.mcap"), b"x").unwrap();
        let m = sub.join("manifest.csv");
        std::fs::write(
            &m,
            "task,case,seed,log,status,wall_s\n\
             0,base,1,elsewhere/a.mcap,error: boom,0.1\n\
             1,base,1,a.mcap,ok,0.1\n\
             2,base,2,\"b,1.mcap\",ok,0.1\n\
             3,base,3,gone.mcap,interrupted,0.1\n",
        )
        .unwrap();
        let logs = manifest_logs(&m).unwrap();
        assert_eq!(logs, [sub.join("a.mcap"), sub.join("b,1.mcap")]);
        std::fs::write(&m, "task,case,seed,log,status\n0,base,1,nope.mcap,ok\n").unwrap();
        let e = format!("{:#}", manifest_logs(&m).unwrap_err());
        assert!(e.contains("nope.mcap") && e.contains("line 2"), "{e}");
        std::fs::write(&m, "task,case,seed,path\n").unwrap();
        let e = format!("{:#}", manifest_logs(&m).unwrap_err());
        assert!(e.contains("no `log` column"), "{e}");
    }
}
