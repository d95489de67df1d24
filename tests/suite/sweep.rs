//! `bedload sweep`: a grid of cases × seeds, one log each, a manifest; the
//! same grid run one task at a time (as Slurm array tasks) and merged gives
//! the same logs and rows.

use tempfile::TempDir;

use super::common::run_in;

const PLAN: &str = r#"
preset = "short"
seeds = [1, 2]
[[cases]]
name = "base"
overrides = ["spt.duration=2", "mpt.duration=1"]
[[cases]]
name = "geometric"
overrides = ["spt.duration=2", "mpt.duration=1", "bed.rebound=geometric"]
"#;

fn rows(text: &str) -> Vec<Vec<String>> {
    text.lines()
        .skip(1)
        .map(|l| l.split(',').map(String::from).collect())
        .collect()
}

#[test]
fn sweep_runs_the_grid_and_tasks_merge_to_the_same_manifest() {
    let dir = TempDir::new().unwrap();
    std::fs::write(dir.path().join("plan.toml"), PLAN).unwrap();
    let out = run_in(
        dir.path(),
        &[
            "sweep",
            "plan.toml",
            "--out",
            "all",
            "--quiet",
            "--jobs",
            "2",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let all = rows(&std::fs::read_to_string(dir.path().join("all/manifest.csv")).unwrap());
    assert_eq!(all.len(), 4);
    for r in &all {
        assert_eq!(r[4], "ok", "{r:?}");
        assert!(dir.path().join(&r[3]).exists());
    }
    let count = run_in(
        dir.path(),
        &["sweep", "plan.toml", "--out", "tasks", "--count"],
    );
    assert_eq!(String::from_utf8_lossy(&count.stdout).trim(), "4");
    for k in ["3", "1", "0", "2"] {
        let t = run_in(
            dir.path(),
            &[
                "sweep",
                "plan.toml",
                "--out",
                "tasks",
                "--quiet",
                "--task",
                k,
            ],
        );
        assert!(t.status.success(), "{}", String::from_utf8_lossy(&t.stderr));
    }
    let m = run_in(
        dir.path(),
        &["sweep", "plan.toml", "--out", "tasks", "--merge"],
    );
    assert!(m.status.success());
    let merged = rows(&std::fs::read_to_string(dir.path().join("tasks/manifest.csv")).unwrap());
    assert_eq!(merged.len(), 4);
    for (a, b) in all.iter().zip(&merged) {
        // same task, case, seed, status and results; wall time and directory differ
        assert_eq!((&a[0], &a[1], &a[2], &a[4]), (&b[0], &b[1], &b[2], &b[4]));
        assert_eq!(a[6..], b[6..]);
        let (la, lb) = (dir.path().join(&a[3]), dir.path().join(&b[3]));
        assert!(
            std::fs::read(la).unwrap() == std::fs::read(lb).unwrap(),
            "same log bytes for {a:?}"
        );
    }
}

#[test]
fn bad_plans_are_rejected_naming_the_case() {
    let dir = TempDir::new().unwrap();
    let bad = "seeds = [1]\n[[cases]]\nname = \"x\"\noverrides = [\"time.dt=-1\"]\n";
    std::fs::write(dir.path().join("bad.toml"), bad).unwrap();
    let out = run_in(dir.path(), &["sweep", "bad.toml", "--out", "o", "--quiet"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1));
    assert!(err.contains("cases[0]") && err.contains("time.dt"), "{err}");
    assert!(!dir.path().join("o").exists(), "nothing run");
}

fn ok(o: &std::process::Output) -> String {
    format!(
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn task(dir: &std::path::Path, k: &str, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["sweep", "plan.toml", "--out", "s", "--quiet", "--task", k];
    args.extend_from_slice(extra);
    run_in(dir, &args)
}

fn merge(dir: &std::path::Path, plan: &str) -> std::process::Output {
    run_in(dir, &["sweep", plan, "--out", "s", "--merge"])
}

/// Tasks are idempotent (a complete log of the entry's config is
/// reused and said so, a cut one is redone without --force, a good task
/// manifest is never replaced by an error row, whose error goes to stderr),
/// and the merge checks the task manifests against the plan (missing ones
/// named with the `--array` list to run again, exit 3; those of entries no
/// longer in the plan ignored and named).
#[test]
fn tasks_are_idempotent_and_the_merge_checks_the_plan() {
    let dir = TempDir::new().unwrap();
    let d = dir.path();
    std::fs::write(d.join("plan.toml"), PLAN).unwrap();
    for k in ["0", "1", "2", "3"] {
        let o = task(d, k, &[]);
        assert!(o.status.success(), "{}", ok(&o));
    }
    let m = merge(d, "plan.toml");
    assert_eq!(m.status.code(), Some(0), "{}", ok(&m));
    let read = |p: &str| std::fs::read(d.join("s").join(p)).unwrap();
    let (log1, man1) = (read("base-seed2.mcap"), read("manifest-task-1.csv"));

    // the whole array again: reused, nothing rewritten
    let o = task(d, "1", &[]);
    assert!(o.status.success(), "{}", ok(&o));
    assert!(ok(&o).contains("reused"), "{}", ok(&o));
    assert_eq!(read("base-seed2.mcap"), log1);
    assert_eq!(read("manifest-task-1.csv"), man1);

    // a log cut as a killed task leaves it, its manifest lost: the merge
    // names it and exits 3; the task redoes it without --force, same bytes
    let log2 = read("geometric-seed1.mcap");
    std::fs::write(d.join("s/geometric-seed1.mcap"), &log2[..log2.len() / 2]).unwrap();
    std::fs::remove_file(d.join("s/manifest-task-2.csv")).unwrap();
    let m = merge(d, "plan.toml");
    let t = ok(&m);
    assert_eq!(m.status.code(), Some(3), "{t}");
    assert!(t.contains("missing: task 2 (geometric seed 1)"), "{t}");
    assert!(t.contains("run again: --array=2\n"), "{t}");
    let manifest = bedload::sweep::manifest::read(&d.join("s/manifest.csv")).unwrap();
    assert_eq!(
        manifest.iter().map(|r| r.task).collect::<Vec<_>>(),
        [0, 1, 3]
    );
    let o = task(d, "2", &[]);
    assert!(o.status.success(), "{}", ok(&o));
    assert!(ok(&o).contains("recorded again: it was cut"), "{}", ok(&o));
    assert_eq!(read("geometric-seed1.mcap"), log2);

    // a failing rerun (the log path is now a directory): the error goes to
    // stderr, the good task manifest stays
    let man3 = read("manifest-task-3.csv");
    std::fs::remove_file(d.join("s/geometric-seed2.mcap")).unwrap();
    std::fs::create_dir(d.join("s/geometric-seed2.mcap")).unwrap();
    let o = task(d, "3", &[]);
    let t = ok(&o);
    assert_eq!(o.status.code(), Some(1), "{t}");
    assert!(t.contains("error: task 3 (geometric seed 2)"), "{t}");
    assert!(t.contains("kept as it was"), "{t}");
    assert_eq!(read("manifest-task-3.csv"), man3);
    // ... and the merge, which checks the logs of rows `ok`, names it failed
    let m = merge(d, "plan.toml");
    let t = ok(&m);
    assert_eq!(m.status.code(), Some(3), "{t}");
    assert!(
        t.contains("failed:  task 3") && t.contains("--array=3\n"),
        "{t}"
    );
    std::fs::remove_dir(d.join("s/geometric-seed2.mcap")).unwrap();
    assert!(task(d, "3", &[]).status.success());

    // a plan shrunk to one case: the other case's task manifests are
    // ignored and named, not merged
    let shrunk = PLAN
        .split("[[cases]]\nname = \"geometric\"")
        .next()
        .unwrap();
    std::fs::write(d.join("small.toml"), shrunk).unwrap();
    let m = merge(d, "small.toml");
    let t = ok(&m);
    assert_eq!(m.status.code(), Some(0), "{t}");
    assert!(
        t.contains("ignored:") && t.contains("manifest-task-3.csv"),
        "{t}"
    );
    assert!(t.contains("entry 2 is not in the plan"), "{t}");
    let manifest = bedload::sweep::manifest::read(&d.join("s/manifest.csv")).unwrap();
    assert_eq!(manifest.len(), 2);

    // a plan that does not exist
    let m = merge(d, "nope.toml");
    assert_eq!(m.status.code(), Some(1), "{}", ok(&m));

    // analyse per case: one folder per case, each pooling its own logs
    assert_eq!(merge(d, "plan.toml").status.code(), Some(0));
    let a = run_in(
        d,
        &[
            "analyse",
            "s/manifest.csv",
            "--by",
            "case",
            "--plots",
            "none",
            "-o",
            "an",
        ],
    );
    assert_eq!(a.status.code(), Some(0), "{}", ok(&a));
    for case in ["base", "geometric"] {
        let s: serde_json::Value = serde_json::from_slice(
            &std::fs::read(d.join(format!("an/{case}/summary.json"))).unwrap(),
        )
        .unwrap();
        assert_eq!(s["logs"].as_array().map(Vec::len), Some(2), "{case}");
    }
}

/// A task stopped by SIGTERM (what `scancel` and a time limit
/// send) finishes its log, writes its task manifest (status interrupted,
/// with the simulated time reached), says so on stderr and exits 143.
#[test]
fn a_task_stopped_by_sigterm_writes_its_manifest() {
    let dir = TempDir::new().unwrap();
    let d = dir.path();
    let plan = "preset = \"short\"\nseeds = [1]\n[[cases]]\nname = \"long\"\noverrides = [\"spt.duration=100000\"]\n";
    std::fs::write(d.join("plan.toml"), plan).unwrap();
    let child = std::process::Command::new(super::common::bin())
        .args(["sweep", "plan.toml", "--out", "s", "--quiet", "--task", "0"])
        .current_dir(d)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let log = d.join("s/long-seed1.mcap");
    // (written as LOG.partial, renamed into place when finished)
    let partial = d.join("s/long-seed1.mcap.partial");
    let start = std::time::Instant::now();
    while !std::fs::metadata(&partial).is_ok_and(|m| m.len() > 100_000) {
        assert!(start.elapsed().as_secs() < 120, "the task never started");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let st = std::process::Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let o = child.wait_with_output().unwrap();
    let t = ok(&o);
    assert_eq!(o.status.code(), Some(143), "{t}");
    assert!(
        t.contains(
            "error: task 0 (long seed 1): interrupted: stopped by SIGTERM in the spt stage at t = "
        ),
        "{t}"
    );
    let rows = bedload::sweep::manifest::read(&d.join("s/manifest-task-0.csv")).unwrap();
    assert_eq!(rows[0].status, bedload::sweep::Status::Interrupted);
    let md = bedload::log::summary::finished_metadata(&log)
        .unwrap()
        .expect("a finished log");
    assert_eq!(md["bedload.end"]["completed"], "false");
    let m = merge(d, "plan.toml");
    assert_eq!(m.status.code(), Some(3), "{}", ok(&m));
    assert!(
        ok(&m).contains("failed:  task 0 (long seed 1): interrupted: stopped by SIGTERM"),
        "{}",
        ok(&m)
    );
}
