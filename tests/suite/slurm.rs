//! The guide's cluster recipe (docs/sweeps.md) on a real single-node
//! Slurm 22.05, provisioned from Debian's packages by `tests/slurm/setup`
//! (as root). The `sbatch --wrap` commands are the guide's own, read from
//! it (`exec bedload …`, so that Slurm signals and waits for bedload
//! itself), with the built binary first on `PATH`. A plan of 2 cases × 2
//! seeds runs as a job array with the merge as an `afterany` job; task 1 is
//! cancelled mid-run (`scancel`: SIGTERM), task 3 is suspended for 2 s
//! mid-run (`scontrol suspend`/`resume`). The afterany merge must already
//! see task 1 as interrupted (not missing), name it and exit 3; task 1
//! resubmitted alone, the merge passes, `analyse --by case` runs, and every
//! log has the sha256 of the same plan's local sweep. Then a long entry is
//! submitted twice, 4 s apart, with a time limit of one minute: the second
//! copy is refused, naming the first, and leaves its log alone; the first
//! is stopped by the time limit (SIGTERM), finishes its log and says
//! `interrupted`, and the merge lists it to run again. Before that, a
//! complete task rerun with `--force` and cancelled keeps its complete log.
//!
//! Every wait has a deadline. The test holds a lock file while it uses the
//! cluster (another run of it waits) and stops the daemons at the end only
//! if it started them. If Slurm cannot be started the test fails, saying
//! why; it never passes without a cluster. It needs root and Debian's
//! packages, so `cargo test` skips it (`#[ignore]`) and `tests/run.sh`
//! runs it when those are there, else names it as not run.

use std::fs::File;
use std::os::unix::io::AsRawFd;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use sha2::{Digest, Sha256};
use tempfile::TempDir;

use super::common::{bin, repo_file, run_in};

/// Four entries of about 2 s each here (debug build; paper physics, MPT
/// 150 s, no viewer channels): long enough to be cancelled and suspended
/// mid-run.
const PLAN: &str = r#"
preset = "paper"
seeds = [1, 2]
[[cases]]
name = "base"
overrides = ["log.scene=false", "mpt.duration=150"]
[[cases]]
name = "geometric"
overrides = ["log.scene=false", "mpt.duration=150", "bed.rebound=geometric"]
"#;

/// Longest wait for anything (a task to start, the array to finish).
const PATIENCE: Duration = Duration::from_secs(240);

fn text(o: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Run `prog args` under `timeout SECS` (coreutils), in `dir`.
fn run_bounded(secs: u64, dir: &Path, prog: &str, args: &[&str]) -> Output {
    Command::new("timeout")
        .arg(secs.to_string())
        .arg(prog)
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {prog}: {e}"))
}

/// Poll `ok` every 20 ms until it holds; panic naming `what` after `limit`.
fn wait_for(what: &str, limit: Duration, mut ok: impl FnMut() -> bool) {
    let start = Instant::now();
    while !ok() {
        assert!(
            start.elapsed() < limit,
            "timed out after {limit:?} waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The cluster for the test's duration: a lock against other runs of the
/// test, started with `setup`, stopped with `teardown` if it was not
/// running before.
struct Cluster {
    _lock: File,
    started: bool,
}

fn slurm_script(name: &str) -> PathBuf {
    repo_file(&format!("tests/slurm/{name}"))
}

/// The guide's `--wrap '…'` command of the cluster recipe (docs/sweeps.md,
/// section *Sweeps, and clusters*; other sections show it for other plans)
/// that contains `what` (`--task`, `--merge`): the test submits exactly
/// what users read.
fn readme_wrap(what: &str) -> String {
    let readme = std::fs::read_to_string(repo_file("docs/sweeps.md")).unwrap();
    let start = readme
        .find("\n## Sweeps, and clusters\n")
        .expect("docs/sweeps.md has a section `## Sweeps, and clusters`");
    let section = &readme[start + 1..];
    let section = &section[..section.find("\n## ").unwrap_or(section.len())];
    let wraps: Vec<String> = section
        .split("--wrap")
        .skip(1)
        .filter_map(|rest| {
            let rest = rest.trim_start_matches([' ', '\\', '\n']);
            let rest = rest.strip_prefix('\'')?;
            rest.split_once('\'').map(|(w, _)| w.to_string())
        })
        .filter(|w| w.contains(what))
        .collect();
    let first = wraps
        .first()
        .unwrap_or_else(|| panic!("docs/sweeps.md has no `--wrap '…{what}…'` command"));
    assert!(
        wraps.iter().all(|w| w == first),
        "the guide's --wrap commands with {what} differ: {wraps:?}"
    );
    assert!(first.starts_with("exec bedload "), "{first}");
    first.clone()
}

/// The Slurm test's recipe is where it reads it, without Slurm: the guide's
/// section holds the array's and the merge's `--wrap` commands, each run as
/// `exec bedload sweep …`, on the plan and output the section's local
/// sweep uses.
#[test]
fn the_guides_cluster_recipe_is_where_the_slurm_test_reads_it() {
    let task = readme_wrap("--task");
    let merge = readme_wrap("--merge");
    assert!(task.contains("--task $SLURM_ARRAY_TASK_ID"), "{task}");
    for w in [&task, &merge] {
        assert!(
            w.starts_with("exec bedload sweep plan.toml --out sweep "),
            "{w}"
        );
    }
}

fn slurm_up() -> bool {
    Command::new("timeout")
        .args(["10", "scontrol", "ping"])
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).contains("UP"))
}

impl Cluster {
    fn start() -> Cluster {
        let lock =
            File::create(std::env::temp_dir().join("bedload-slurm-test.lock")).expect("lock file");
        // SAFETY: flock on a file descriptor we own; released when it closes.
        let r = unsafe { libc::flock(lock.as_raw_fd(), libc::LOCK_EX) };
        assert_eq!(r, 0, "cannot lock: {}", std::io::Error::last_os_error());
        let was_up = slurm_up();
        let setup = slurm_script("setup");
        assert!(
            setup.exists(),
            "Slurm cannot be started: {} is missing",
            setup.display()
        );
        let o = Command::new("timeout")
            .arg("600")
            .arg("bash")
            .arg(&setup)
            .output()
            .expect("run the Slurm setup");
        assert!(
            o.status.success() && slurm_up(),
            "Slurm could not be started by {} (it needs root and Debian's packages):\n{}",
            setup.display(),
            text(&o)
        );
        Cluster {
            _lock: lock,
            started: !was_up,
        }
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        if self.started {
            let _ = Command::new("timeout")
                .arg("60")
                .arg("bash")
                .arg(slurm_script("teardown"))
                .status();
        }
    }
}

/// `sbatch --parsable ARGS` in `dir`, with the built `bedload` first on
/// the `PATH` the job inherits: the job id.
fn sbatch(dir: &Path, args: &[&str]) -> String {
    let mut all = vec!["--parsable", "--chdir", dir.to_str().unwrap()];
    all.extend_from_slice(args);
    let bin_dir = bin().parent().unwrap().to_path_buf();
    let path = format!(
        "{}:{}",
        bin_dir.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let o = Command::new("timeout")
        .arg("60")
        .arg("sbatch")
        .args(&all)
        .env("PATH", path)
        .current_dir(dir)
        .output()
        .expect("run sbatch");
    assert!(o.status.success(), "sbatch {args:?}: {}", text(&o));
    let id = String::from_utf8_lossy(&o.stdout).trim().to_string();
    assert!(
        !id.is_empty() && id.chars().all(|c| c.is_ascii_digit()),
        "{id}"
    );
    id
}

/// The state of a job or array task in `squeue` (empty once it has left).
fn squeue_state(dir: &Path, job: &str) -> String {
    let o = run_bounded(30, dir, "squeue", &["-h", "-j", job, "-o", "%T"]);
    String::from_utf8_lossy(&o.stdout).trim().to_string()
}

fn wait_gone(dir: &Path, job: &str) {
    wait_for(&format!("job {job} to end"), PATIENCE, || {
        squeue_state(dir, job).is_empty()
    });
}

fn sha256(p: &Path) -> String {
    let bytes = std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    Sha256::digest(&bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Wait until the log of an entry is being written (its partial file, its
/// task running), its task manifest not yet.
fn wait_running(dir: &Path, log: &str, k: usize) {
    let log = dir.join("sweep").join(format!("{log}.partial"));
    let manifest = dir.join(format!("sweep/manifest-task-{k}.csv"));
    wait_for(
        &format!("task {k} to start writing {}", log.display()),
        PATIENCE,
        || std::fs::metadata(&log).is_ok_and(|m| m.len() > 0),
    );
    assert!(
        !manifest.exists(),
        "task {k} ended before it could be stopped"
    );
}

/// One long entry (MPT 100,000 s: it runs until a time limit stops it).
const LONG_PLAN: &str = r#"
preset = "paper"
seeds = [1]
[[cases]]
name = "long"
overrides = ["log.scene=false", "mpt.duration=100000"]
"#;

#[test]
#[ignore = "needs root and Debian's slurm and munge: tests/run.sh runs it when present"]
fn readme_recipe_on_a_real_slurm_survives_scancel_and_suspend() {
    let _cluster = Cluster::start();
    let tmp = TempDir::new().unwrap();
    let dir = tmp.path();
    std::fs::write(dir.join("plan.toml"), PLAN).unwrap();
    let wrap = readme_wrap("--task");
    let merge_wrap = readme_wrap("--merge");
    assert_eq!(
        wrap,
        "exec bedload sweep plan.toml --out sweep --task $SLURM_ARRAY_TASK_ID --quiet"
    );
    assert_eq!(
        merge_wrap,
        "exec bedload sweep plan.toml --out sweep --merge"
    );

    // the reference: the same plan swept locally
    let local = run_in(dir, &["sweep", "plan.toml", "--out", "local", "--quiet"]);
    assert!(local.status.success(), "local sweep: {}", text(&local));

    // the guide's recipe: the array, then the merge as an afterany job
    let n = run_in(dir, &["sweep", "plan.toml", "--out", "sweep", "--count"]);
    assert_eq!(String::from_utf8_lossy(&n.stdout).trim(), "4");
    let job = sbatch(
        dir,
        &[
            "--array=0-3",
            "--cpus-per-task=2",
            "-o",
            "slurm-%A_%a.out",
            "--wrap",
            &wrap,
        ],
    );
    let merge_job = sbatch(
        dir,
        &[
            &format!("--dependency=afterany:{job}"),
            "-o",
            "merge-%j.out",
            "--wrap",
            &merge_wrap,
        ],
    );

    // task 1 cancelled mid-run (Slurm sends SIGTERM, then SIGKILL after 30 s)
    wait_running(dir, "base-seed2.mcap", 1);
    let o = run_bounded(30, dir, "scancel", &[&format!("{job}_1")]);
    assert!(o.status.success(), "scancel: {}", text(&o));

    // task 3 suspended for 2 s mid-run
    wait_running(dir, "geometric-seed2.mcap", 3);
    let task3 = format!("{job}_3");
    let o = run_bounded(30, dir, "scontrol", &["suspend", &task3]);
    assert!(o.status.success(), "scontrol suspend: {}", text(&o));
    wait_for(
        "task 3 to show as suspended",
        Duration::from_secs(30),
        || squeue_state(dir, &task3) == "SUSPENDED",
    );
    std::thread::sleep(Duration::from_secs(2));
    let o = run_bounded(30, dir, "scontrol", &["resume", &task3]);
    assert!(o.status.success(), "scontrol resume: {}", text(&o));

    wait_gone(dir, &job);
    // `exec bedload`: Slurm waited for bedload itself, so the cancelled
    // task's manifest exists as soon as the array has left the queue
    assert!(
        dir.join("sweep/manifest-task-1.csv").is_file(),
        "the cancelled task outlived its job: no task manifest when the array ended"
    );
    wait_gone(dir, &merge_job);

    // the cancelled task finished its log and said so in its Slurm output
    let out1 = std::fs::read_to_string(dir.join(format!("slurm-{job}_1.out"))).unwrap();
    assert!(
        out1.contains("interrupted") && out1.contains("SIGTERM"),
        "task 1's Slurm output: {out1}"
    );
    let rows = bedload::sweep::manifest::read(&dir.join("sweep/manifest-task-1.csv")).unwrap();
    assert_eq!(
        rows[0].status,
        bedload::sweep::Status::Interrupted,
        "{rows:?}"
    );
    let md = bedload::log::summary::finished_metadata(&dir.join("sweep/base-seed2.mcap"))
        .unwrap()
        .expect("the cancelled task's log has its summary");
    assert_eq!(md["bedload.end"]["completed"], "false");
    assert!(!dir.join("sweep/base-seed2.mcap.partial").exists());
    assert!(!dir.join("sweep/manifest-task-1.running").exists());

    // the afterany merge saw task 1 interrupted (not missing), names it and
    // exits 3; so does a merge run by hand
    let merged = std::fs::read_to_string(dir.join(format!("merge-{merge_job}.out"))).unwrap();
    assert!(
        merged.contains("failed:  task 1 (base seed 2): interrupted")
            && merged.contains("--array=1\n")
            && !merged.contains("missing:"),
        "merge job output: {merged}"
    );
    let m = run_in(dir, &["sweep", "plan.toml", "--out", "sweep", "--merge"]);
    let mt = text(&m);
    assert_eq!(m.status.code(), Some(3), "{mt}");
    assert!(
        mt.contains("task 1 (base seed 2)") && mt.contains("--array=1\n"),
        "{mt}"
    );
    let rows = bedload::sweep::manifest::read(&dir.join("sweep/manifest.csv")).unwrap();
    assert_eq!(rows[1].status, bedload::sweep::Status::Interrupted);

    // resubmit task 1 alone, merge again, analyse per case
    let again = sbatch(
        dir,
        &[
            "--array=1",
            "--cpus-per-task=2",
            "-o",
            "slurm-%A_%a.out",
            "--wrap",
            &wrap,
        ],
    );
    wait_gone(dir, &again);
    let out = std::fs::read_to_string(dir.join(format!("slurm-{again}_1.out"))).unwrap();
    assert!(out.contains("recorded again"), "resubmitted task 1: {out}");
    let m = run_in(dir, &["sweep", "plan.toml", "--out", "sweep", "--merge"]);
    assert_eq!(m.status.code(), Some(0), "{}", text(&m));
    let a = run_in(
        dir,
        &[
            "analyse",
            "sweep/manifest.csv",
            "--by",
            "case",
            "--plots",
            "none",
            "-o",
            "an",
        ],
    );
    assert_eq!(a.status.code(), Some(0), "{}", text(&a));
    for case in ["base", "geometric"] {
        assert!(
            dir.join(format!("an/{case}/summary.json")).is_file(),
            "{case}"
        );
    }

    // every log, the cancelled-and-resubmitted and the suspended ones too,
    // is the local sweep's, byte for byte
    for log in [
        "base-seed1.mcap",
        "base-seed2.mcap",
        "geometric-seed1.mcap",
        "geometric-seed2.mcap",
    ] {
        assert_eq!(
            sha256(&dir.join("sweep").join(log)),
            sha256(&dir.join("local").join(log)),
            "{log} differs from the local sweep's"
        );
    }

    forced_rerun_cancelled_keeps_the_complete_log(dir, &wrap);
    duplicate_submission_and_time_limit();
}

/// Over the complete sweep, task 1 submitted again with `--force` and
/// cancelled mid-run (`scancel`: SIGTERM): its complete log stays byte for
/// byte, the stopped rerun's finished file is `base-seed2.stopped.mcap`,
/// the task's row stays `ok` naming it, `info` names it, and the merge
/// passes, noting it.
fn forced_rerun_cancelled_keeps_the_complete_log(dir: &Path, wrap: &str) {
    let log = dir.join("sweep/base-seed2.mcap");
    let before = sha256(&log);
    let forced = format!("{wrap} --force");
    let job = sbatch(
        dir,
        &[
            "--array=1",
            "--cpus-per-task=2",
            "-o",
            "force-%A_%a.out",
            "--wrap",
            &forced,
        ],
    );
    wait_for("the forced rerun to start writing", PATIENCE, || {
        std::fs::metadata(dir.join("sweep/base-seed2.mcap.partial")).is_ok_and(|m| m.len() > 0)
    });
    let c = run_bounded(30, dir, "scancel", &[&format!("{job}_1")]);
    assert!(c.status.success(), "{}", text(&c));
    wait_gone(dir, &job);
    let out = std::fs::read_to_string(dir.join(format!("force-{job}_1.out"))).unwrap();
    assert_eq!(sha256(&log), before, "the complete log was replaced: {out}");
    assert!(
        out.contains("was kept, the stopped rerun's log is sweep/base-seed2.stopped.mcap"),
        "the forced rerun's Slurm output: {out}"
    );
    assert!(dir.join("sweep/base-seed2.stopped.mcap").is_file());
    let row = std::fs::read_to_string(dir.join("sweep/manifest-task-1.csv")).unwrap();
    assert!(
        row.contains(",ok,") && row.contains("base-seed2.stopped.mcap"),
        "{row}"
    );
    let info = run_in(dir, &["info", "sweep/base-seed2.mcap"]);
    let it = text(&info);
    assert!(
        it.contains("complete file, complete run") && it.contains("base-seed2.stopped.mcap holds"),
        "{it}"
    );
    let m = run_in(dir, &["sweep", "plan.toml", "--out", "sweep", "--merge"]);
    let mt = text(&m);
    assert_eq!(m.status.code(), Some(0), "{mt}");
    assert!(
        mt.contains("base-seed2.stopped.mcap holds a later run"),
        "{mt}"
    );
}

/// The same entry submitted twice, 4 s apart, with a time limit of one
/// minute: the second copy is refused while the first runs, naming it; the
/// first is stopped by the time limit (SIGTERM), finishes its log, and the
/// merge lists it to run again.
fn duplicate_submission_and_time_limit() {
    let tmp = TempDir::new().unwrap();
    let dir = tmp.path();
    std::fs::write(dir.join("plan.toml"), LONG_PLAN).unwrap();
    let wrap = readme_wrap("--task");
    let submit = |extra: &str| {
        sbatch(
            dir,
            &[
                "--array=0",
                "--cpus-per-task=1",
                extra,
                "-o",
                "slurm-%A_%a.out",
                "--wrap",
                &wrap,
            ],
        )
    };
    let first = submit("--time=1");
    wait_for("the first copy to start writing its log", PATIENCE, || {
        std::fs::metadata(dir.join("sweep/long-seed1.mcap.partial")).is_ok_and(|m| m.len() > 0)
    });
    std::thread::sleep(Duration::from_secs(4));
    let second = submit("--time=5");
    wait_gone(dir, &second);
    let out2 = std::fs::read_to_string(dir.join(format!("slurm-{second}_0.out"))).unwrap();
    assert!(
        out2.contains("is being written by another process (pid ")
            && out2.contains("long-seed1.mcap.partial"),
        "the second copy's Slurm output: {out2}"
    );
    assert!(
        !dir.join("sweep/manifest-task-0.csv").exists(),
        "the refused copy wrote a task manifest"
    );
    // a merge while the first runs says so, with its job and host
    let m = run_in(dir, &["sweep", "plan.toml", "--out", "sweep", "--merge"]);
    let mt = text(&m);
    assert_eq!(m.status.code(), Some(3), "{mt}");
    assert!(
        mt.contains("missing: task 0 (long seed 1): no ") && mt.contains("running: "),
        "{mt}"
    );
    // the time limit (1 min; Slurm checks about every 30 s) stops the first
    let limit = Duration::from_secs(200);
    wait_for("the time limit to stop the first copy", limit, || {
        squeue_state(dir, &first).is_empty()
    });
    let out1 = std::fs::read_to_string(dir.join(format!("slurm-{first}_0.out"))).unwrap();
    assert!(
        out1.contains("interrupted") && out1.contains("SIGTERM"),
        "the first copy's Slurm output: {out1}"
    );
    let log = dir.join("sweep/long-seed1.mcap");
    let md = bedload::log::summary::finished_metadata(&log)
        .unwrap()
        .expect("the time-limited log is finished, one writer's");
    assert_eq!(md["bedload.end"]["completed"], "false");
    let info = run_in(dir, &["info", "sweep/long-seed1.mcap"]);
    assert_eq!(info.status.code(), Some(0), "{}", text(&info));
    let m = run_in(dir, &["sweep", "plan.toml", "--out", "sweep", "--merge"]);
    let mt = text(&m);
    assert_eq!(m.status.code(), Some(3), "{mt}");
    assert!(
        mt.contains("failed:  task 0 (long seed 1): interrupted") && mt.contains("--array=0\n"),
        "{mt}"
    );
}
