//! Shared helpers of the integration tests.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use bedload::config::Config;
use bedload::log::writer::LogWriter;
use bedload::record::{record, RunSummary};

/// A short paper-physics config: SPT `spt` s, MPT `mpt` s.
pub fn short_config(spt: f64, mpt: f64, seed: u64) -> Config {
    Config::build(
        "paper",
        None,
        &[
            format!("spt.duration={spt}"),
            format!("mpt.duration={mpt}"),
            format!("seed={seed}"),
        ],
    )
    .expect("valid config")
}

/// Record `cfg` into memory and return the file bytes.
pub fn record_to_bytes(cfg: &Config) -> (RunSummary, Vec<u8>) {
    let opts = cfg.log.writer_options();
    let log = LogWriter::new(std::io::Cursor::new(Vec::new()), &opts).expect("writer");
    let (summary, cursor) = record(cfg, "paper", log, &mut ()).expect("record");
    (summary, cursor.into_inner())
}

/// Channel ids of the viewer (scene) channels of a log.
pub fn scene_channel_ids(s: &mcap::Summary) -> Vec<u16> {
    s.channels
        .values()
        .filter(|c| c.topic.contains("/scene/"))
        .map(|c| c.id)
        .collect()
}

/// A recording far longer than any test waits for (SPT 100,000 s), in
/// `dir`, to be interrupted or killed; stderr piped.
pub fn long_run(dir: &Path, name: &str, stdout: std::process::Stdio) -> std::process::Child {
    Command::new(bin())
        .args([
            "record",
            "--quiet",
            "--set",
            "spt.duration=100000",
            "-o",
            name,
        ])
        .current_dir(dir)
        .stdout(stdout)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

/// The built binary.
pub fn bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_bedload"))
}

/// Run the binary with `args` in `dir`.
pub fn run_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(bin())
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run bedload")
}

/// A file of the repository.
pub fn repo_file(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// Run `bedload record --quiet ARGS` in `dir` and panic with its stderr
/// unless it succeeds; its output.
pub fn record_ok(dir: &Path, args: &[&str]) -> Output {
    let mut all = vec!["record", "--quiet"];
    all.extend_from_slice(args);
    let out = run_in(dir, &all);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}
