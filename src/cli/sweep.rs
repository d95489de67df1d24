//! `bedload sweep`: the arguments, progress and exit codes. The sweep
//! itself (plan, grid entries, reuse of complete logs, task manifests and
//! the merge against the plan) is [`crate::sweep`].

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};

use super::signals::StopSignal;
use crate::sweep::{self, manifest, Entry, Status};

/// Arguments of `bedload sweep`.
#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    /// The sweep plan (TOML): `preset`, optional `config` file, `seeds`, and
    /// `[[cases]]` each with a `name` and a list of `overrides`.
    pub plan: PathBuf,
    /// Output directory for the logs and `manifest.csv`.
    #[arg(long, default_value = "sweep")]
    pub out: PathBuf,
    /// Parallel runs (default: the number of cores).
    #[arg(long, short)]
    pub jobs: Option<usize>,
    /// Run only grid entry K (0-based; e.g. `$SLURM_ARRAY_TASK_ID`) and write
    /// `manifest-task-K.csv`.
    #[arg(long, value_name = "K")]
    pub task: Option<usize>,
    /// Print the number of grid entries (for `--array=0-(N-1)`) and exit.
    #[arg(long)]
    pub count: bool,
    /// Join the `manifest-task-K.csv` files of `--out` into `manifest.csv`,
    /// checked against the plan; exit 3 and print the `--array` list of
    /// the entries to run again if any is missing or failed.
    #[arg(long)]
    pub merge: bool,
    /// Record every log again, even one that is complete and of its config
    /// (which is otherwise reused), and replace a log of another config.
    #[arg(long)]
    pub force: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Run a sweep, one task of it, or its merge.
pub fn run(args: &SweepArgs) -> anyhow::Result<ExitCode> {
    let plan = sweep::load_plan(&args.plan)?;
    let entries = sweep::entries(&plan, &args.plan, &args.out)?;
    if args.count {
        println!("{}", entries.len());
        return Ok(ExitCode::SUCCESS);
    }
    if args.merge {
        return merge(args, &entries);
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let signal = StopSignal::install()?;
    let stop = || signal.received().map(|_| signal.name());
    match args.task {
        Some(k) => task(args, &entries, k, &stop, &signal),
        None => local(args, &entries, &stop, &signal),
    }
}

fn describe(e: &Entry) -> String {
    format!("task {} ({} seed {})", e.index, e.case, e.seed)
}

/// One entry (one array task): reuse or record its log, write its task
/// manifest, unless that would put a failure over a row `ok`. Errors also
/// go to stderr (the scheduler's output file).
fn task(
    args: &SweepArgs,
    entries: &[Entry],
    k: usize,
    stop: &(dyn Fn() -> Option<&'static str> + Sync),
    signal: &StopSignal,
) -> anyhow::Result<ExitCode> {
    let entry = entries.get(k).with_context(|| {
        format!(
            "--task {k}: the plan has {} entries (0 to {})",
            entries.len(),
            entries.len() - 1
        )
    })?;
    let path = sweep::task_manifest(&args.out, k);
    // the earlier row of this very entry (case, seed and overrides)
    let previous = manifest::read(&path)
        .ok()
        .and_then(|rows| rows.into_iter().next())
        .filter(|r| {
            r.task == k
                && r.case == entry.case
                && r.seed == entry.seed
                && r.overrides == entry.overrides_field()
        });
    let marker = sweep::running_marker(&args.out, k);
    let out = sweep::run_entry(entry, args.force, stop, previous.as_ref(), Some(&marker));
    if out.busy {
        eprintln!("error: {}: {}", describe(entry), out.row.note);
        eprintln!(
            "nothing done: {} and the running task's marker are left to it",
            path.display()
        );
        return Ok(ExitCode::from(1));
    }
    if let Some(a) = &out.action {
        eprintln!("{a}");
    }
    let row = &out.row;
    if let Some(at) = &out.kept_earlier {
        eprintln!(
            "{}: stopped; {} (a complete run) was kept, the stopped rerun's log is {}",
            describe(entry),
            entry.log.display(),
            at.display()
        );
    }
    let kept_ok = previous.as_ref().is_some_and(|p| p.status == Status::Ok);
    if row.status != Status::Ok {
        eprintln!(
            "error: {}: {}: {}",
            describe(entry),
            row.status.as_str(),
            row.note
        );
    }
    let written = if row.status != Status::Ok && kept_ok {
        eprintln!(
            "{} (status ok) kept as it was, not replaced by this failure",
            path.display()
        );
        Ok(())
    } else if !(kept_ok && out.reused) {
        // (a reused log's good task manifest is left as it is)
        manifest::write(&path, std::slice::from_ref(row))
    } else {
        Ok(())
    };
    if out.marked {
        let _ = std::fs::remove_file(&marker);
    }
    written?;
    println!("{}", path.display());
    Ok(match row.status {
        Status::Ok if out.kept_earlier.is_some() => signal.exit_code(),
        Status::Ok => ExitCode::SUCCESS,
        Status::Interrupted => signal.exit_code(),
        Status::Error => ExitCode::from(1),
    })
}

/// Every entry on the local cores, with a progress bar; `manifest.csv`.
fn local(
    args: &SweepArgs,
    entries: &[Entry],
    stop: &(dyn Fn() -> Option<&'static str> + Sync),
    signal: &StopSignal,
) -> anyhow::Result<ExitCode> {
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::new(entries.len() as u64);
        b.set_style(
            ProgressStyle::with_template(
                "sweep [{bar:32}] {pos}/{len} runs | {elapsed} | ETA {eta} {msg}",
            )
            .expect("static template")
            .progress_chars("=> "),
        );
        b
    };
    let done = |e: &Entry, o: &sweep::EntryOutcome| {
        let say = |m: String| {
            if bar.is_hidden() {
                eprintln!("{m}");
            } else {
                bar.println(m);
            }
        };
        if let Some(a) = &o.action {
            say(a.clone());
        }
        if o.row.status != Status::Ok {
            say(format!(
                "error: {}: {}: {}",
                describe(e),
                o.row.status.as_str(),
                o.row.note
            ));
        }
        bar.set_message(format!("{}-seed{}", e.case, e.seed));
        bar.inc(1);
    };
    let rows = sweep::run_local(entries, jobs, args.force, stop, &done);
    bar.finish();
    let path = args.out.join("manifest.csv");
    manifest::write(&path, &rows)?;
    let failed = rows.iter().filter(|r| r.status != Status::Ok).count();
    println!(
        "{} of {} runs, {failed} not ok; manifest: {}",
        rows.len(),
        entries.len(),
        path.display()
    );
    Ok(if signal.requested() {
        signal.exit_code()
    } else if failed == 0 && rows.len() == entries.len() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// `--merge`: what is complete into `manifest.csv`; what is missing,
/// failed or changed named, with the `--array` list to run again (exit 3).
/// The report is printed first, whether or not writing `manifest.csv`
/// then succeeds.
fn merge(args: &SweepArgs, entries: &[Entry]) -> anyhow::Result<ExitCode> {
    let r = sweep::merge(entries, &args.out)?;
    for (p, why) in &r.stale {
        eprintln!("ignored: {}: {why}", p.display());
    }
    for (k, why) in &r.notes {
        eprintln!("note:    {}: {why}", describe(&entries[*k]));
    }
    for (k, why) in &r.missing {
        eprintln!("missing: {}: {why}", describe(&entries[*k]));
    }
    for (k, why) in &r.failed {
        eprintln!(
            "failed:  {}: {why}; record it again with `bedload sweep {} --out {} --task {k}`",
            describe(&entries[*k]),
            args.plan.display(),
            args.out.display()
        );
    }
    for (k, why) in &r.changed {
        eprintln!("changed: {}: {why}", describe(&entries[*k]));
    }
    let ok = entries.len() - r.failed.len() - r.missing.len() - r.changed.len();
    let path = args.out.join("manifest.csv");
    println!(
        "{} entries: {ok} complete, {} failed, {} missing, {} changed; {} rows in {}",
        entries.len(),
        r.failed.len(),
        r.missing.len(),
        r.changed.len(),
        r.rows.len(),
        path.display()
    );
    if !r.to_rerun().is_empty() {
        println!("run again: --array={}", r.to_rerun());
    }
    if !r.to_force().is_empty() {
        println!(
            "record again (changed entries, replacing their logs): --array={} with `bedload sweep {} --out {} --task $SLURM_ARRAY_TASK_ID --force`",
            r.to_force(),
            args.plan.display(),
            args.out.display()
        );
    }
    manifest::write(&path, &r.rows).with_context(|| {
        format!(
            "the report above stands, but {} was not written",
            path.display()
        )
    })?;
    Ok(if r.complete() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    })
}
