//! The real viewer (issue 11): a short log with json data channels, opened
//! with the shipped layout `viewer/bedload-mpt.json` in Lichtblick 1.10.8
//! (the open-source Foxglove Studio fork) in headless Chromium by
//! `../shared/viewer/look --strict`. Asserts that the viewer decodes every
//! data topic (its Data Source Info panel lists each with its schema and
//! message count), lists no problem, and that a plotted value (the legend of
//! `/mpt/state.y[2]` at t = 5 s) is the log's own value, bit for bit.
//!
//! `look` installs Debian's chromium and npm's puppeteer-core on first use
//! (1-2 minutes); if that fails, or `look` is missing, this test fails and
//! says why. It never passes without having run the viewer. A plain clone
//! has no `../shared`: the test is `#[ignore]`d in `cargo test`, and
//! `tests/run.sh` runs it when `look` is there, else names it as not run.

use std::path::PathBuf;
use std::process::Command;

use serde_json::Value;
use tempfile::TempDir;

use super::common::{record_to_bytes, repo_file};

/// `look`, beside the repository in `shared/viewer/`.
fn look() -> PathBuf {
    repo_file("../shared/viewer/look")
}

/// The value the viewer's Plot legend shows for `path`: the line after it.
fn legend_value(panel: &str, path: &str) -> Option<f64> {
    let mut lines = panel.lines().map(str::trim);
    lines.find(|l| *l == path)?;
    lines.next()?.parse().ok()
}

#[test]
#[ignore = "needs ../shared/viewer/look: tests/run.sh runs it when present"]
fn lichtblick_decodes_and_plots_a_json_log_with_the_shipped_layout() {
    let look = look();
    assert!(
        look.is_file(),
        "the viewer tool {} is missing: this test needs the shared/ folder beside the repository \
         (as CI has it)",
        look.display()
    );
    let cfg = bedload::config::Config::build(
        "paper",
        None,
        &[
            "spt.duration=2".into(),
            "mpt.duration=6".into(),
            "log.encoding=json".into(),
        ],
    )
    .unwrap();
    let (_, bytes) = record_to_bytes(&cfg);
    let dir = TempDir::new().unwrap();
    let log = dir.path().join("viewer.mcap");
    std::fs::write(&log, &bytes).unwrap();
    let out_dir = dir.path().join("look");
    let layout = repo_file("viewer/bedload-mpt.json");
    let out = Command::new(&look)
        .arg(&log)
        .arg("--layout")
        .arg(&layout)
        .args(["--at", "5", "--strict", "--out"])
        .arg(&out_dir)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", look.display()));
    let text = format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.status.success(),
        "look --strict failed (a chromium or puppeteer-core install that failed says so here; \
         problems listed by the viewer also fail it):\n{text}"
    );
    let report: Value = serde_json::from_str(
        &std::fs::read_to_string(out_dir.join("report.json"))
            .unwrap_or_else(|e| panic!("look wrote no report.json ({e}):\n{text}")),
    )
    .unwrap();

    // 1. every data topic decoded: listed with its schema and message count
    let summary = mcap::Summary::read(&bytes).unwrap().expect("summary");
    let counts = &summary.stats.as_ref().unwrap().channel_message_counts;
    let listed: Vec<(String, String, u64)> = report["topics"]
        .as_array()
        .expect("topics in report.json")
        .iter()
        .map(|t| {
            let count = t[2].as_str().unwrap().replace(',', "").parse().unwrap();
            (
                t[0].as_str().unwrap().to_string(),
                t[1].as_str().unwrap().to_string(),
                count,
            )
        })
        .collect();
    let mut data_topics = 0;
    for ch in summary.channels.values() {
        let schema = ch.schema.as_ref().map(|s| s.name.clone()).unwrap();
        let n = counts[&ch.id];
        assert!(
            listed.contains(&(ch.topic.clone(), schema.clone(), n)),
            "the viewer did not decode {} ({schema}, {n} messages): it lists {listed:?}",
            ch.topic
        );
        data_topics += usize::from(!ch.topic.contains("/scene/"));
    }
    assert_eq!(data_topics, 7, "state, bed and pickup per stage, collision");

    // 2. no problem listed
    assert_eq!(report["problems"], Value::Array(Vec::new()), "{text}");

    // 3. the plotted value at 5 s is the log's: the last state at or before it
    let mut want = None;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic == "/mpt/state" && m.log_time <= 5_000_000_000 {
            let s: bedload::log::messages::State = serde_json::from_slice(&m.data).unwrap();
            want = Some(s.y[2]);
        }
    }
    let want = want.expect("an MPT state before 5 s");
    let panel = report["panels"]["Plot!heights"]
        .as_str()
        .expect("the heights plot panel");
    let shown = legend_value(panel, "/mpt/state.y[2]")
        .unwrap_or_else(|| panic!("no value for /mpt/state.y[2] in the plot: {panel:?}"));
    assert_eq!(
        shown.to_bits(),
        want.to_bits(),
        "shown {shown}, logged {want}"
    );
}

/// The two shipped layouts: the same panels, each on its own stage's topics.
#[test]
fn shipped_layouts_cover_one_stage_each() {
    let read = |stage: &str| -> Value {
        let p = repo_file(&format!("viewer/bedload-{stage}.json"));
        serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap()
    };
    let ids = |v: &Value| -> Vec<String> {
        v["configById"]
            .as_object()
            .unwrap()
            .keys()
            .cloned()
            .collect()
    };
    let (mpt, spt) = (read("mpt"), read("spt"));
    assert_eq!(ids(&mpt), ids(&spt));
    for (v, stage, other) in [(&mpt, "/mpt/", "/spt/"), (&spt, "/spt/", "/mpt/")] {
        let text = v.to_string();
        assert!(text.contains(&format!("{stage}state.y[0]")), "{stage}");
        assert!(!text.contains(other), "{stage} layout names {other} topics");
        for id in ["3D!scene", "Plot!heights", "Plot!events", "Table!state"] {
            assert!(text.contains(&format!("\"{id}\"")), "{stage}: {id}");
        }
    }
}
