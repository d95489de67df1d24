//! The paths a user hits on the second try: repairing or converting a
//! killed run onto its own name, rerunning with `--force` and stopping it,
//! analysing a manifest from another directory, a damaged log in a sweep,
//! a plan listing one run twice, a stopped or repaired run analysed, limits
//! no run could meet, and `-o` naming a directory. Each keeps every file it
//! was given and says what it did.

use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use tempfile::TempDir;

use super::common::{bin, run_in};

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "{}", text(o));
    text(o)
}

/// A recording of `args` in `dir`, stdout and stderr piped.
fn spawn(dir: &Path, args: &[&str]) -> Child {
    Command::new(bin())
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Wait until `path` holds at least `bytes` (at most 60 s), then send
/// `signal` to `child` and collect it.
fn signal_when(child: Child, path: &Path, bytes: u64, signal: &str) -> Output {
    let start = Instant::now();
    while std::fs::metadata(path).map_or(0, |m| m.len()) < bytes {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "{path:?} never grew"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let st = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    child.wait_with_output().unwrap()
}

/// A recorder killed outright mid-run: `r.mcap.partial` in `dir`.
fn killed_run(dir: &Path) -> Vec<u8> {
    let c = spawn(
        dir,
        &[
            "record",
            "--quiet",
            "--set",
            "spt.duration=100000",
            "-o",
            "r.mcap",
        ],
    );
    signal_when(c, &dir.join("r.mcap.partial"), 2 << 20, "-KILL");
    std::fs::read(dir.join("r.mcap.partial")).unwrap()
}

fn summary_json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// 1. `repair r.mcap.partial -o r.mcap --force` (whose temporary would be
///    the input's name), an output that is the input, and one that is a
///    symlink to it: the input is never touched.
#[test]
fn repair_and_convert_never_destroy_their_input() {
    let dir = TempDir::new().unwrap();
    let d = dir.path();
    let input = killed_run(d);
    let partial = d.join("r.mcap.partial");
    // the temporary is then another name: works, with or without --force
    for force in [false, true] {
        let mut args = vec!["repair", "r.mcap.partial", "-o", "r.mcap"];
        if force {
            args.push("--force");
        }
        ok(&run_in(d, &args));
        assert_eq!(std::fs::read(&partial).unwrap(), input, "force {force}");
        assert!(d.join("r.mcap").is_file());
    }
    std::os::unix::fs::symlink("r.mcap.partial", d.join("link.mcap")).unwrap();
    std::fs::hard_link(&partial, d.join("hard.mcap")).unwrap();
    for cmd in ["repair", "convert"] {
        for out in ["r.mcap.partial", "link.mcap", "hard.mcap"] {
            let o = run_in(d, &[cmd, "r.mcap.partial", "-o", out, "--force"]);
            let t = text(&o);
            assert_eq!(o.status.code(), Some(1), "{cmd} -o {out}: {t}");
            assert!(
                t.contains("is the input") && t.contains("choose another path"),
                "{cmd} -o {out}: {t}"
            );
            assert!(!t.contains("pass --force"), "{t}");
            assert_eq!(std::fs::read(&partial).unwrap(), input, "{cmd} -o {out}");
        }
    }
    // convert of the repaired log onto a link to it: refused, kept
    let repaired = std::fs::read(d.join("r.mcap")).unwrap();
    std::os::unix::fs::symlink("r.mcap", d.join("to-r.mcap")).unwrap();
    let o = run_in(d, &["convert", "r.mcap", "-o", "to-r.mcap", "--force"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert_eq!(std::fs::read(d.join("r.mcap")).unwrap(), repaired);
}

/// 2. Over a complete log, a `--force` rerun stopped by SIGTERM keeps the
///    complete log byte for byte, and its own finished file under the name
///    that `info` shows.
#[test]
fn a_stopped_force_rerun_keeps_the_complete_log() {
    let dir = TempDir::new().unwrap();
    let d = dir.path();
    let short = ["--set", "spt.duration=2", "--set", "mpt.duration=1"];
    let mut args = vec!["record", "--quiet", "-o", "r.mcap"];
    args.extend_from_slice(&short);
    ok(&run_in(d, &args));
    let complete = std::fs::read(d.join("r.mcap")).unwrap();
    let c = spawn(
        d,
        &[
            "record",
            "--quiet",
            "--force",
            "--set",
            "spt.duration=100000",
            "-o",
            "r.mcap",
        ],
    );
    let o = signal_when(c, &d.join("r.mcap.partial"), 1 << 20, "-TERM");
    let t = text(&o);
    assert_eq!(o.status.code(), Some(143), "{t}");
    assert!(
        t.contains("r.mcap holds a complete run and was kept"),
        "{t}"
    );
    assert_eq!(std::fs::read(d.join("r.mcap")).unwrap(), complete);
    let stopped = d.join("r.stopped.mcap");
    assert!(stopped.is_file(), "{t}");
    let info = ok(&run_in(d, &["info", "r.mcap"]));
    assert!(
        info.contains("r.stopped.mcap holds a later run of this output that ended early"),
        "{info}"
    );
    let info = ok(&run_in(d, &["info", "r.stopped.mcap"]));
    assert!(
        info.contains("stopped at t = ") && info.contains(" of 100000 s"),
        "{info}"
    );
    // a rerun that completes replaces the complete log, as --force says
    let mut args = vec![
        "record", "--quiet", "--force", "-o", "r.mcap", "--set", "seed=9",
    ];
    args.extend_from_slice(&short);
    ok(&run_in(d, &args));
    assert_ne!(std::fs::read(d.join("r.mcap")).unwrap(), complete);
}

/// 2, sweep task: a `--force` rerun of a task stopped by SIGTERM keeps
/// the complete log; the task's row describes that log and names the
/// stopped one, and the merge agrees.
#[test]
fn a_stopped_force_rerun_of_a_task_keeps_the_complete_log() {
    let dir = TempDir::new().unwrap();
    let d = dir.path();
    std::fs::write(
        d.join("plan.toml"),
        "preset = \"short\"\nseeds = [1]\n[[cases]]\nname = \"base\"\n\
         overrides = [\"spt.duration=400\", \"mpt.duration=1\"]\n",
    )
    .unwrap();
    let task = [
        "sweep",
        "plan.toml",
        "--out",
        "sw",
        "--quiet",
        "--task",
        "0",
    ];
    ok(&run_in(d, &task));
    let log = d.join("sw/base-seed1.mcap");
    let complete = std::fs::read(&log).unwrap();
    let mut args = task.to_vec();
    args.push("--force");
    let c = spawn(d, &args);
    let o = signal_when(c, &d.join("sw/base-seed1.mcap.partial"), 1 << 20, "-TERM");
    let t = text(&o);
    assert_eq!(o.status.code(), Some(143), "{t}");
    assert!(t.contains("was kept, the stopped rerun's log is"), "{t}");
    assert_eq!(std::fs::read(&log).unwrap(), complete);
    assert!(d.join("sw/base-seed1.stopped.mcap").is_file());
    let row = std::fs::read_to_string(d.join("sw/manifest-task-0.csv")).unwrap();
    assert!(row.contains(",ok,"), "{row}");
    assert!(row.contains("base-seed1.stopped.mcap"), "{row}");
    let m = run_in(d, &["sweep", "plan.toml", "--out", "sw", "--merge"]);
    let mt = text(&m);
    assert!(m.status.success(), "{mt}");
    assert!(
        mt.contains("base-seed1.stopped.mcap holds a later run"),
        "{mt}"
    );
}

const PLAN: &str = "preset = \"short\"\nseeds = [1, 2]\n[[cases]]\nname = \"base\"\n\
                    overrides = [\"spt.duration=2\", \"mpt.duration=1\"]\n";

/// 3. A manifest analysed from another directory that holds logs of the
///    same names analyses its own logs, and `summary.json` says which
///    (absolute path, size, time, row); a log that is not its row's is an
///    error naming both.
#[test]
fn a_manifest_means_its_own_files() {
    let dir = TempDir::new().unwrap();
    let d = dir.path();
    for (run, spt) in [("run1", "2"), ("run2", "3")] {
        std::fs::create_dir(d.join(run)).unwrap();
        std::fs::write(
            d.join(run).join("plan.toml"),
            PLAN.replace("spt.duration=2", &format!("spt.duration={spt}")),
        )
        .unwrap();
        ok(&run_in(
            &d.join(run),
            &[
                "sweep",
                "plan.toml",
                "--out",
                "sw",
                "--quiet",
                "--jobs",
                "1",
            ],
        ));
    }
    let run2 = d.join("run2");
    let o = run_in(
        &run2,
        &[
            "analyse",
            "../run1/sw/manifest.csv",
            "--plots",
            "none",
            "-o",
            "x",
        ],
    );
    ok(&o);
    let s = summary_json(&run2.join("x/summary.json"));
    let run1 = d.join("run1/sw").canonicalize().unwrap();
    for (k, l) in s["logs"].as_array().unwrap().iter().enumerate() {
        let abs = l["absolute_path"].as_str().unwrap();
        assert!(abs.starts_with(run1.to_str().unwrap()), "{abs}");
        let len = std::fs::metadata(abs).unwrap().len();
        assert_eq!(l["file_bytes"].as_u64(), Some(len));
        assert!(l["modified_unix_s"].as_f64().unwrap() > 1e9);
        assert_eq!(l["manifest"]["row"].as_u64(), Some(k as u64 + 1));
        // run1's SPT is 2 s, run2's 3 s
        assert_eq!(l["stages"]["spt"]["t_last_s"].as_f64(), Some(2.0), "{l}");
    }
    // a log replaced by another run's: refused, naming the row and the file
    std::fs::copy(
        d.join("run2/sw/base-seed2.mcap"),
        d.join("run1/sw/base-seed1.mcap"),
    )
    .unwrap();
    let o = run_in(
        &run2,
        &[
            "analyse",
            "../run1/sw/manifest.csv",
            "--plots",
            "none",
            "-o",
            "y",
        ],
    );
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "{t}");
    assert!(
        t.contains("row 1 (task 0, case base, seed 1)")
            && t.contains("base-seed1.mcap")
            && t.contains("not this row's log")
            && t.contains("seed 2"),
        "{t}"
    );
}

/// The offset of a byte in the middle of a data chunk of the log at `p`.
fn data_chunk_byte(p: &Path) -> usize {
    let b = std::fs::read(p).unwrap();
    let s = mcap::Summary::read(&b).unwrap().unwrap();
    let scene = super::common::scene_channel_ids(&s);
    let data: Vec<_> = s
        .chunk_indexes
        .iter()
        .filter(|c| c.message_index_offsets.keys().all(|id| !scene.contains(id)))
        .collect();
    let c = data[data.len() / 2];
    (c.chunk_start_offset + c.chunk_length - c.compressed_size / 2) as usize
}

fn flip(p: &Path) {
    let at = data_chunk_byte(p);
    let mut b = std::fs::read(p).unwrap();
    b[at] ^= 0x5A;
    std::fs::write(p, b).unwrap();
}

/// 4. A damaged log is `failed` in the merge (with the command that
///    records it again), recorded again by a task and by a local sweep,
///    and `analyse --by case` analyses the other logs, names it and exits
///    with the partial-result code.
#[test]
fn a_damaged_log_is_failed_everywhere() {
    let dir = TempDir::new().unwrap();
    let d = dir.path();
    std::fs::write(d.join("plan.toml"), PLAN).unwrap();
    // local sweep, then a flipped byte
    ok(&run_in(
        d,
        &[
            "sweep",
            "plan.toml",
            "--out",
            "all",
            "--quiet",
            "--jobs",
            "1",
        ],
    ));
    flip(&d.join("all/base-seed1.mcap"));
    let o = run_in(
        d,
        &[
            "analyse",
            "all/manifest.csv",
            "--by",
            "case",
            "--plots",
            "none",
            "-o",
            "res",
        ],
    );
    let t = text(&o);
    assert_eq!(o.status.code(), Some(3), "{t}");
    assert!(
        t.contains("left out: row 1") && t.contains("--task 0"),
        "{t}"
    );
    let s = summary_json(&d.join("res/base/summary.json"));
    assert_eq!(s["partial"], true);
    assert_eq!(s["logs"].as_array().unwrap().len(), 1);
    let again = ok(&run_in(
        d,
        &[
            "sweep",
            "plan.toml",
            "--out",
            "all",
            "--jobs",
            "1",
            "--quiet",
        ],
    ));
    assert!(
        again.contains("base-seed1.mcap: recorded again: it is damaged"),
        "{again}"
    );
    // tasks, merged
    for k in ["0", "1"] {
        ok(&run_in(
            d,
            &["sweep", "plan.toml", "--out", "t", "--quiet", "--task", k],
        ));
    }
    flip(&d.join("t/base-seed1.mcap"));
    let m = run_in(d, &["sweep", "plan.toml", "--out", "t", "--merge"]);
    let mt = text(&m);
    assert_eq!(m.status.code(), Some(3), "{mt}");
    assert!(
        mt.contains("failed:  task 0 (base seed 1)")
            && mt.contains("damaged")
            && mt.contains("bedload sweep plan.toml --out t --task 0"),
        "{mt}"
    );
    let manifest = std::fs::read_to_string(d.join("t/manifest.csv")).unwrap();
    assert!(manifest.contains(",t/base-seed1.mcap,error,"), "{manifest}");
    // the merged manifest's analysis names the row it leaves out
    let o = run_in(
        d,
        &["analyse", "t/manifest.csv", "--plots", "none", "-o", "r2"],
    );
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(
        text(&o).contains("left out: row 1 of t/manifest.csv"),
        "{}",
        text(&o)
    );
    let again = ok(&run_in(
        d,
        &["sweep", "plan.toml", "--out", "t", "--task", "0"],
    ));
    assert!(again.contains("recorded again: it is damaged"), "{again}");
}

/// 5. A plan with one run twice (a seed listed twice; two cases whose
///    overrides, however ordered or spelled, resolve to one config) is
///    refused naming both, and nothing is recorded.
#[test]
fn plans_with_duplicate_entries_are_refused_naming_both() {
    let dir = TempDir::new().unwrap();
    let d = dir.path();
    let plans = [
        (
            PLAN.replace("[1, 2]", "[1, 1]"),
            "seeds[1] = 1 repeats seeds[0]",
        ),
        (
            "preset = \"short\"\nseeds = [1]\n[[cases]]\nname = \"a\"\n\
             overrides = [\"spt.duration=2\", \"mpt.duration=1\"]\n[[cases]]\nname = \"b\"\n\
             overrides = [\"mpt.duration=1.0\", \"spt.duration=2\"]\n"
                .to_string(),
            "entry 0 (case \"a\" seed 1) and entry 1 (case \"b\" seed 1) are the same run",
        ),
    ];
    for (plan, says) in plans {
        std::fs::write(d.join("plan.toml"), &plan).unwrap();
        for mode in [
            &["--quiet"][..],
            &["--task", "0"],
            &["--merge"],
            &["--count"],
        ] {
            let mut args = vec!["sweep", "plan.toml", "--out", "o"];
            args.extend_from_slice(mode);
            let o = run_in(d, &args);
            let t = text(&o);
            assert_eq!(o.status.code(), Some(1), "{mode:?}: {t}");
            assert!(t.contains(says), "{mode:?}: {t}");
        }
        assert!(!d.join("o").join("a-seed1.mcap").exists());
        assert!(!d.join("o").join("base-seed1.mcap").exists());
    }
}

/// 6. A complete file of a stopped run, and a repaired one: `info` says
///    "stopped at t = … of …", `analyse` marks the result partial in
///    `summary.json` and on stderr with both times and exits 3.
#[test]
fn stopped_and_repaired_runs_say_so() {
    let dir = TempDir::new().unwrap();
    let d = dir.path();
    let c = spawn(
        d,
        &[
            "record",
            "--quiet",
            "--set",
            "spt.duration=100000",
            "-o",
            "s.mcap",
        ],
    );
    let o = signal_when(c, &d.join("s.mcap.partial"), 1 << 20, "-TERM");
    assert_eq!(o.status.code(), Some(143), "{}", text(&o));
    killed_run(d);
    ok(&run_in(d, &["repair", "r.mcap.partial", "-o", "r.mcap"]));
    for log in ["s.mcap", "r.mcap"] {
        let info = ok(&run_in(d, &["info", log]));
        assert!(
            info.contains("complete file, incomplete run: stopped at t = ")
                && info.contains(" of 100000 s in the SPT stage"),
            "{log}: {info}"
        );
        let out = format!("a-{log}");
        let o = run_in(d, &["analyse", log, "--plots", "none", "-o", &out]);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(3), "{log}: {t}");
        assert!(
            t.contains("a complete file of a run that ended early: stopped at t = ")
                && t.contains(" of 100000 s"),
            "{log}: {t}"
        );
        let s = summary_json(&d.join(&out).join("summary.json"));
        assert_eq!(s["partial"], true);
        let e = &s["logs"][0]["run_ended_early"];
        assert_eq!(e["configured_s"].as_f64(), Some(100000.0), "{e}");
        let reached = e["reached_s"].as_f64().unwrap();
        assert!(reached > 0.0 && reached < 100000.0, "{e}");
    }
}

/// 7. Limits no run could meet are refused up front, naming the field,
///    with nothing written.
#[test]
fn limits_refuse_up_front_naming_the_field() {
    let dir = TempDir::new().unwrap();
    let d = dir.path();
    for (set, field) in [
        (vec!["time.dt=1e-8"], "`time.dt`"),
        (vec!["time.dt=1e-300"], "`time.dt`"),
        (vec!["mpt.duration=1e300"], "`mpt.duration`"),
        (vec!["spt.duration=1e12"], "`spt.duration`"),
        (vec!["exchange.max_particles=1"], "`exchange.max_particles`"),
    ] {
        let mut args = vec!["record", "--quiet", "-o", "x.mcap"];
        for s in &set {
            args.extend(["--set", s]);
        }
        let start = Instant::now();
        let o = run_in(d, &args);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(1), "{set:?}: {t}");
        assert!(t.contains(field), "{set:?}: {t}");
        assert!(start.elapsed() < Duration::from_secs(10), "{set:?}");
        assert!(!d.join("x.mcap").exists() && !d.join("x.mcap.partial").exists());
    }
    let o = run_in(
        d,
        &[
            "record",
            "--preset",
            "scaled",
            "--set",
            "scaled.shields=1e5",
            "-o",
            "x.mcap",
        ],
    );
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "{t}");
    assert!(
        t.contains("`scaled.shields`") && t.contains("per step"),
        "{t}"
    );
    assert!(!d.join("x.mcap.partial").exists());
}

/// 7. A flow far too fast for its step, set past the config's checks (the
///    library, not the CLI), ends the run with an error within a step
///    rather than a contact search that does not finish.
#[test]
fn a_step_that_cannot_finish_is_an_error() {
    let mut cfg = super::common::short_config(1.0, 1.0, 1);
    cfg.flow.shear_velocity *= 1e6;
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let opts = cfg.log.writer_options();
        let log =
            bedload::log::writer::LogWriter::new(std::io::Cursor::new(Vec::new()), &opts).unwrap();
        let r = bedload::record::record(&cfg, "paper", log, &mut ());
        let _ = tx.send(r.map(|_| ()).map_err(|e| e.to_string()));
    });
    let r = rx
        .recv_timeout(Duration::from_secs(120))
        .expect("the run ends");
    let e = r.unwrap_err();
    assert!(
        e.contains("in one step") && e.contains("too long for this flow"),
        "{e}"
    );
}

/// 8. `-o` naming a directory is refused before the run, with or without
///    `--force`, and the directory is left as it was.
#[test]
fn an_output_directory_is_refused_before_the_run() {
    let dir = TempDir::new().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("out")).unwrap();
    std::fs::write(d.join("out/keep"), b"x").unwrap();
    for force in [false, true] {
        let mut args = vec![
            "record",
            "--quiet",
            "--set",
            "spt.duration=100000",
            "-o",
            "out",
        ];
        if force {
            args.push("--force");
        }
        let start = Instant::now();
        let o = run_in(d, &args);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(1), "{t}");
        assert!(t.contains("output out is a directory"), "{t}");
        assert!(!t.contains("pass --force"), "{t}");
        assert!(start.elapsed() < Duration::from_secs(10));
        assert!(!d.join("out.partial").exists());
        assert_eq!(std::fs::read(d.join("out/keep")).unwrap(), b"x");
    }
    std::fs::write(d.join("in.mcap"), b"not a log").unwrap();
    for cmd in ["repair", "convert"] {
        let o = run_in(d, &[cmd, "in.mcap", "-o", "out", "--force"]);
        assert!(text(&o).contains("is a directory"), "{cmd}: {}", text(&o));
    }
}

/// A merge over a local sweep (which writes no task manifests) keeps every
/// complete run in `manifest.csv`, its row rebuilt from the log, and still
/// reports an entry whose log is gone as missing.
#[test]
fn a_merge_over_a_local_sweep_keeps_its_complete_runs() {
    let dir = TempDir::new().unwrap();
    let d = dir.path();
    std::fs::write(
        d.join("plan.toml"),
        "preset = \"short\"\nseeds = [1, 2]\n[[cases]]\nname = \"a\"\noverrides = [\"spt.duration=2\", \"mpt.duration=1\"]\n",
    )
    .unwrap();
    ok(&run_in(
        d,
        &["sweep", "plan.toml", "--out", "sweep", "--quiet"],
    ));
    let rows = |d: &Path| {
        std::fs::read_to_string(d.join("sweep/manifest.csv"))
            .unwrap()
            .lines()
            .skip(1)
            .filter(|l| l.contains(",ok,"))
            .count()
    };
    assert_eq!(rows(d), 2);
    let merged = ok(&run_in(
        d,
        &["sweep", "plan.toml", "--out", "sweep", "--merge"],
    ));
    assert!(merged.contains("2 complete"), "{merged}");
    assert!(merged.contains("rebuilt from the complete log"), "{merged}");
    assert_eq!(rows(d), 2, "{merged}");
    std::fs::remove_file(d.join("sweep/a-seed2.mcap")).unwrap();
    let o = run_in(d, &["sweep", "plan.toml", "--out", "sweep", "--merge"]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(text(&o).contains("missing: task 1"), "{}", text(&o));
    assert_eq!(rows(d), 1);
}
