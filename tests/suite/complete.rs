//! Nothing claims complete that is not. One reading of
//! "complete" shared by `info`, `analyse`, `sweep --merge` and a task's
//! reuse of its log; logs written beside their target and renamed into
//! place, one writer at a time; merge rows that tell the truth; changed
//! entries; running markers; skips that cannot lose data.

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use tempfile::TempDir;

use super::common::{bin, long_run, record_to_bytes, run_in, scene_channel_ids, short_config};

const PLAN: &str = r#"
preset = "short"
seeds = [1]
[[cases]]
name = "base"
overrides = ["spt.duration=2", "mpt.duration=2"]
"#;

fn text(o: &Output) -> String {
    format!(
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn task(d: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["sweep", "plan.toml", "--out", "s", "--quiet", "--task", "0"];
    args.extend_from_slice(extra);
    run_in(d, &args)
}

fn merge(d: &Path) -> Output {
    run_in(d, &["sweep", "plan.toml", "--out", "s", "--merge"])
}

/// Two copies of one task wrote one file (each
/// opening it with truncation). The second copy, stopped early, finished
/// its file first; the first wrote on at its own offset, leaving zeros
/// between. `info`, `analyse`, the merge and the task's reuse must all call
/// it not complete.
#[test]
fn a_file_of_two_writers_is_complete_for_no_reader() {
    let dir = TempDir::new().unwrap();
    let d = dir.path();
    std::fs::write(d.join("plan.toml"), PLAN).unwrap();
    let o = task(d, &[]);
    assert!(o.status.success(), "{}", text(&o));
    let log = d.join("s/base-seed1.mcap");
    let first = std::fs::read(&log).unwrap();
    // the second copy: the same run, finished early (the first 0.5 s)
    let o = run_in(
        d,
        &[
            "convert",
            "s/base-seed1.mcap",
            "--encoding",
            "msgpack",
            "--to",
            "0.5",
            "-o",
            "second.mcap",
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    let second = std::fs::read(d.join("second.mcap")).unwrap();
    let zeros = 4096;
    assert!(
        second.len() + zeros < first.len(),
        "{} {}",
        second.len(),
        first.len()
    );
    let mut bad = second.clone();
    bad.resize(second.len() + zeros, 0);
    bad.extend_from_slice(&first[bad.len()..]);
    assert_eq!(bad.len(), first.len());
    std::fs::write(&log, &bad).unwrap();

    // info: not complete, exit 3, saying what follows the footer
    let o = run_in(d, &["info", "s/base-seed1.mcap"]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(3), "{t}");
    assert!(t.contains("status      NOT COMPLETE"), "{t}");
    assert!(
        t.contains(&format!(
            "goes on for {} bytes after its footer",
            first.len() - second.len()
        )),
        "{t}"
    );
    // analyse: partial, exit 3
    let o = run_in(
        d,
        &[
            "analyse",
            "s/base-seed1.mcap",
            "--plots",
            "none",
            "-o",
            "an",
        ],
    );
    let t = text(&o);
    assert_eq!(o.status.code(), Some(3), "{t}");
    assert!(t.contains("not a complete log"), "{t}");
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("an/summary.json")).unwrap()).unwrap();
    assert_eq!(s["partial"], true, "{s}");
    // the merge: the row `ok` of the task manifest is not merged as ok
    let o = merge(d);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(3), "{t}");
    assert!(
        t.contains("failed:  task 0 (base seed 1): its log") && t.contains("after its footer"),
        "{t}"
    );
    let rows = bedload::sweep::manifest::read(&d.join("s/manifest.csv")).unwrap();
    assert_eq!(rows[0].status, bedload::sweep::Status::Error, "{rows:?}");
    assert!(rows[0].note.contains("after its footer"), "{rows:?}");
    // the task: recorded again (not reused), the same bytes as before
    let o = task(d, &[]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("recorded again: it is not a complete log"),
        "{t}"
    );
    assert_eq!(std::fs::read(&log).unwrap(), first);
    assert_eq!(merge(d).status.code(), Some(0));
}

/// The one reading of "complete", at library level, on cuts, appended
/// bytes, a second header and a summary that does not match the data.
#[test]
fn completeness_is_decided_in_one_place() {
    use bedload::log::complete::{check, Completeness, Problem};
    let dir = TempDir::new().unwrap();
    let (_, good) = record_to_bytes(&short_config(2.0, 1.0, 1));
    let p = dir.path().join("x.mcap");
    let verdict = |bytes: &[u8]| {
        std::fs::write(&p, bytes).unwrap();
        check(&p).unwrap()
    };
    assert!(verdict(&good).is_complete());
    let problem = |bytes: &[u8]| match verdict(bytes) {
        Completeness::Incomplete { problem, why, .. } => (problem, why),
        Completeness::Complete(_) => panic!("called complete"),
    };
    let (k, why) = problem(b"hello");
    assert_eq!(k, Problem::NotMcap, "{why}");
    for n in [9, 100, good.len() / 2, good.len() - 1] {
        assert_eq!(problem(&good[..n]).0, Problem::Cut, "cut at {n}");
    }
    let mut appended = good.clone();
    appended.extend_from_slice(&good);
    let (k, why) = problem(&appended);
    assert_eq!(k, Problem::Damaged);
    assert!(why.contains("after its footer"), "{why}");
    // a second header where the data section goes on
    let s = mcap::Summary::read(&good).unwrap().unwrap();
    let chunk = s.chunk_indexes[0].chunk_start_offset as usize;
    let mut twice = good[..chunk].to_vec();
    twice.extend_from_slice(&good[8..]);
    let (k, why) = problem(&twice);
    assert_eq!(k, Problem::Damaged);
    assert!(why.contains("a second header record"), "{why}");
    // a summary that does not match its data: one byte of a chunk-index
    // record's chunk length (CRC-protected: the summary's CRC fails)
    let mut wrong = good.clone();
    let footer = good.len() - 37;
    let summary_start = u64::from_le_bytes(good[footer + 9..footer + 17].try_into().unwrap());
    let ci = find(
        &good,
        &s.chunk_indexes[0].chunk_start_offset.to_le_bytes(),
        summary_start as usize,
    );
    wrong[ci + 8] ^= 1;
    let (k, why) = problem(&wrong);
    assert_eq!(k, Problem::Damaged);
    assert!(why.contains("fails its CRC"), "{why}");
}

fn find(hay: &[u8], needle: &[u8], from: usize) -> usize {
    from + hay[from..]
        .windows(needle.len())
        .position(|w| w == needle)
        .expect("found")
}

/// Another silent loss: the channel ids of the
/// message-index records after a data chunk rewritten to a scene
/// channel's (they carry no CRC), so a reader that skips viewer chunks by
/// them would drop the chunk. `analyse` and `info` say the file is not
/// complete, naming the chunk, with exit 3.
#[test]
fn a_data_chunk_relabelled_as_viewer_only_is_caught() {
    let dir = TempDir::new().unwrap();
    let mut cfg = short_config(2.0, 2.0, 4);
    cfg.log.chunk_size = 64 << 10;
    let (_, mut bytes) = record_to_bytes(&cfg);
    let s = mcap::Summary::read(&bytes).unwrap().unwrap();
    let scene = scene_channel_ids(&s);
    let scene_id = scene[0];
    let data_chunk = s
        .chunk_indexes
        .iter()
        .find(|c| c.message_index_offsets.keys().all(|id| !scene.contains(id)))
        .expect("a data chunk");
    for off in data_chunk.message_index_offsets.values() {
        let at = *off as usize + 9;
        bytes[at..at + 2].copy_from_slice(&scene_id.to_le_bytes());
    }
    let p = dir.path().join("relabelled.mcap");
    std::fs::write(&p, &bytes).unwrap();
    let at = format!(
        "message-index records after the chunk at byte {}",
        data_chunk.chunk_start_offset
    );
    let o = run_in(dir.path(), &["info", "relabelled.mcap"]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(3), "{t}");
    assert!(t.contains("NOT COMPLETE") && t.contains(&at), "{t}");
    let o = run_in(
        dir.path(),
        &["analyse", "relabelled.mcap", "--plots", "none", "-o", "an"],
    );
    let t = text(&o);
    assert_eq!(o.status.code(), Some(3), "{t}");
    assert!(t.contains(&at) && t.contains("partial"), "{t}");
}

fn wait_for(what: &str, mut ok: impl FnMut() -> bool) {
    let start = Instant::now();
    while !ok() {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A second writer of the same output is refused while the first runs,
/// naming it; the first's file is renamed into place when it finishes.
#[test]
fn a_second_writer_of_one_log_is_refused_naming_the_first() {
    let dir = TempDir::new().unwrap();
    let d = dir.path();
    let mut first = long_run(d, "one.mcap", Stdio::null());
    let partial = d.join("one.mcap.partial");
    wait_for("the first writer", || {
        std::fs::metadata(&partial).is_ok_and(|m| m.len() > 0)
    });
    let o = run_in(
        d,
        &[
            "record", "--quiet", "--preset", "short", "--force", "-o", "one.mcap",
        ],
    );
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "{t}");
    assert!(
        t.contains("one.mcap is being written by another process (pid ")
            && t.contains(&first.id().to_string())
            && t.contains("record"),
        "{t}"
    );
    let o = run_in(d, &["info", "one.mcap"]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "{t}");
    assert!(t.contains("is being written by pid "), "{t}");
    let st = Command::new("kill")
        .args(["-TERM", &first.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    assert_eq!(first.wait().unwrap().code(), Some(143));
    assert!(!partial.exists());
    let o = run_in(d, &["info", "one.mcap"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
}

/// Merge rows tell the truth, and a merge while a task runs names it. A
/// task resubmitted with `--force` over a complete entry and killed leaves
/// the complete log in place (its new file stays under the partial name):
/// the entry is still complete, and the merge says what the killed run
/// left. A row `ok` whose log is cut is written `error`.
#[test]
fn merge_rows_are_true_and_running_tasks_are_named() {
    let dir = TempDir::new().unwrap();
    let d = dir.path();
    let plan = "preset = \"short\"\nseeds = [1]\n[[cases]]\nname = \"long\"\noverrides = [\"spt.duration=2\", \"mpt.duration=1\"]\n";
    std::fs::write(d.join("plan.toml"), plan).unwrap();
    let o = task(d, &[]);
    assert!(o.status.success(), "{}", text(&o));
    let log = d.join("s/long-seed1.mcap");
    let good = std::fs::read(&log).unwrap();
    // the same entry, made long, run with --force and killed mid-run: a
    // changed plan makes it a different entry, so run the task by hand
    let long_plan = plan.replace("mpt.duration=1", "mpt.duration=100000");
    std::fs::write(d.join("long.toml"), &long_plan).unwrap();
    let mut child = Command::new(bin())
        .args([
            "sweep",
            "long.toml",
            "--out",
            "s",
            "--quiet",
            "--task",
            "0",
            "--force",
        ])
        .current_dir(d)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let partial = d.join("s/long-seed1.mcap.partial");
    let marker = d.join("s/manifest-task-0.running");
    wait_for("the forced task to start", || {
        marker.exists() && std::fs::metadata(&partial).is_ok_and(|m| m.len() > 0)
    });
    // while it runs: the merge of the long plan names it running
    let o = run_in(d, &["sweep", "long.toml", "--out", "s", "--merge"]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(3), "{t}");
    assert!(
        t.contains("changed: task 0") || t.contains("running: "),
        "{t}"
    );
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert_eq!(
        std::fs::read(&log).unwrap(),
        good,
        "the complete log is kept"
    );
    let o = merge(d);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(0), "{t}");
    assert!(
        t.contains("note:    task 0 (long seed 1): complete; a later run of it: its run died")
            && t.contains("long-seed1.mcap.partial was left by a writer that was killed"),
        "{t}"
    );
    let rows = bedload::sweep::manifest::read(&d.join("s/manifest.csv")).unwrap();
    assert_eq!(rows[0].status, bedload::sweep::Status::Ok);
    // the task of the plan as it is: the complete log is reused
    let o = task(d, &[]);
    assert!(text(&o).contains("reused"), "{}", text(&o));

    // a row `ok` whose log is cut: failed, and written as error
    std::fs::write(&log, &good[..good.len() / 2]).unwrap();
    let o = merge(d);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(3), "{t}");
    assert!(t.contains("failed:  task 0 (long seed 1): its log"), "{t}");
    let rows = bedload::sweep::manifest::read(&d.join("s/manifest.csv")).unwrap();
    assert_eq!(rows[0].status, bedload::sweep::Status::Error, "{rows:?}");
}

/// A case whose overrides changed under the same
/// name is reported by the merge as changed, with the command that records
/// it again, and that command works.
#[test]
fn a_changed_entry_is_named_with_a_command_that_works() {
    let dir = TempDir::new().unwrap();
    let d = dir.path();
    std::fs::write(d.join("plan.toml"), PLAN).unwrap();
    let o = task(d, &[]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(merge(d).status.code(), Some(0));
    std::fs::write(
        d.join("plan.toml"),
        PLAN.replace("\"mpt.duration=2\"", "\"mpt.duration=1\""),
    )
    .unwrap();
    // the task refuses to replace the log of the old overrides...
    let o = task(d, &[]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "{t}");
    assert!(t.contains("pass --force"), "{t}");
    // ...and the merge says changed, with the command
    let o = merge(d);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(3), "{t}");
    assert!(t.contains("changed: task 0 (base seed 1)"), "{t}");
    assert!(
        t.contains(
            "--array=0 with `bedload sweep plan.toml --out s --task $SLURM_ARRAY_TASK_ID --force`"
        ),
        "{t}"
    );
    let o = task(d, &["--force"]);
    assert!(o.status.success(), "{}", text(&o));
    let o = merge(d);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
}

/// A non-MCAP file at a log path is named as such, and kept.
#[test]
fn a_text_file_at_a_log_path_is_named_not_mcap() {
    let dir = TempDir::new().unwrap();
    let d = dir.path();
    std::fs::write(d.join("plan.toml"), PLAN).unwrap();
    std::fs::create_dir(d.join("s")).unwrap();
    std::fs::write(d.join("s/base-seed1.mcap"), "hello").unwrap();
    let o = task(d, &[]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "{t}");
    assert!(t.contains("not a bedload log: the file has 5 bytes"), "{t}");
    assert!(!t.contains("cut"), "{t}");
    assert_eq!(
        std::fs::read(d.join("s/base-seed1.mcap")).unwrap(),
        b"hello"
    );
}
