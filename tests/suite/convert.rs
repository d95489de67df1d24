//! Data encodings (`log.encoding`) and `bedload convert`: the same
//! run in msgpack and in json analyses to the same statistics; convert writes
//! a valid log whose messages are what the recorder writes in that encoding,
//! and whose analysis over the kept range is the original's; bad input is
//! refused with a clear message.

use std::collections::BTreeMap;
use std::path::Path;

use bedload::analysis::{analyse_log, summary, LogResult, Options};
use bedload::config::Config;
use serde_json::Value;
use tempfile::TempDir;

use super::common::{bin, record_to_bytes, run_in, short_config};
use super::pin::physics_digest;

/// `cfg`'s durations and seed with more `--set` overrides.
fn with(cfg: &Config, sets: &[&str]) -> Config {
    let mut all = vec![
        format!("spt.duration={}", cfg.spt.duration),
        format!("mpt.duration={}", cfg.mpt.duration),
        format!("seed={}", cfg.seed),
    ];
    all.extend(sets.iter().map(|s| s.to_string()));
    Config::build("paper", None, &all).unwrap()
}

fn opts(skip: f64) -> Options {
    Options {
        skip,
        ..Options::default()
    }
}

/// Every statistic of each stage, as JSON (the stage summaries).
fn stats(r: &LogResult, o: &Options) -> BTreeMap<&'static str, Value> {
    r.stages
        .iter()
        .map(|s| {
            let sm = summary::stage_summary(s, o, r.sizing_q_b(), None);
            (s.stage.name(), serde_json::to_value(sm).unwrap())
        })
        .collect()
}

/// Two JSON trees equal, numbers to `tol` relative.
fn assert_close(a: &Value, b: &Value, tol: f64, path: &str) {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let kx: Vec<_> = x.keys().collect();
            let ky: Vec<_> = y.keys().collect();
            assert_eq!(kx, ky, "{path}: keys");
            for (k, v) in x {
                assert_close(v, &y[k], tol, &format!("{path}/{k}"));
            }
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{path}: length");
            for (i, (p, q)) in x.iter().zip(y).enumerate() {
                assert_close(p, q, tol, &format!("{path}[{i}]"));
            }
        }
        (Value::Number(p), Value::Number(q)) => {
            let (p, q) = (p.as_f64().unwrap(), q.as_f64().unwrap());
            assert!(
                (p - q).abs() <= tol * p.abs().max(q.abs()).max(1e-300),
                "{path}: {p} vs {q}"
            );
        }
        _ => assert_eq!(a, b, "{path}"),
    }
}

fn analyse(path: &Path, o: &Options) -> LogResult {
    analyse_log(path, 0, o, false).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Messages per topic: (log_time, data), scene channels left out.
fn data_messages(bytes: &[u8]) -> BTreeMap<String, Vec<(u64, Vec<u8>)>> {
    let mut m: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    for msg in mcap::MessageStream::new(bytes).unwrap() {
        let msg = msg.unwrap();
        m.entry(msg.channel.topic.clone())
            .or_default()
            .push((msg.log_time, msg.data.to_vec()));
    }
    m
}

fn encodings(bytes: &[u8]) -> BTreeMap<String, String> {
    let s = mcap::Summary::read(bytes).unwrap().expect("summary");
    s.channels
        .values()
        .map(|c| (c.topic.clone(), c.message_encoding.clone()))
        .collect()
}

#[test]
fn msgpack_and_json_logs_of_one_run_analyse_alike() {
    let base = short_config(10.0, 10.0, 3);
    let (_, mp) = record_to_bytes(&base);
    let (_, js) = record_to_bytes(&with(&base, &["log.encoding=json"]));
    for (topic, enc) in encodings(&js) {
        assert_eq!(enc, "json", "{topic}");
    }
    assert_eq!(encodings(&mp)["/mpt/state"], "msgpack");
    // the decoded values are the same, message for message
    assert_eq!(physics_digest(&mp), physics_digest(&js));
    let dir = TempDir::new().unwrap();
    let (a, b) = (dir.path().join("m.mcap"), dir.path().join("j.mcap"));
    std::fs::write(&a, &mp).unwrap();
    std::fs::write(&b, &js).unwrap();
    for skip in [0.0, 2.0] {
        let o = opts(skip);
        let (ra, rb) = (analyse(&a, &o), analyse(&b, &o));
        let (sa, sb) = (stats(&ra, &o), stats(&rb, &o));
        assert_eq!(sa.len(), 2);
        assert!(ra.stages.iter().all(|s| s.steps > 1000));
        for (stage, v) in &sa {
            assert_close(v, &sb[stage], 1e-12, stage);
        }
        assert_eq!(rb.run.config_json()["log"]["encoding"], "json");
    }
}

/// A coupled run with turbulence (`/mpt/flow`, `uf` and `vf` in State):
/// json and msgpack analyse alike, and convert turns one into the other.
#[test]
fn coupled_turbulent_runs_in_both_encodings() {
    let base = with(
        &short_config(4.0, 4.0, 4),
        &["flow.coupling=two-way", "flow.turbulence=langevin"],
    );
    let (_, mp) = record_to_bytes(&base);
    let (_, js) = record_to_bytes(&with(
        &base,
        &[
            "flow.coupling=two-way",
            "flow.turbulence=langevin",
            "log.encoding=json",
        ],
    ));
    assert_eq!(encodings(&js)["/mpt/flow"], "json");
    let states = &data_messages(&js)["/mpt/state"];
    assert!(String::from_utf8_lossy(&states[1].1).contains("\"uf\":["));
    let dir = TempDir::new().unwrap();
    let (a, b) = (dir.path().join("m.mcap"), dir.path().join("j.mcap"));
    std::fs::write(&a, &mp).unwrap();
    std::fs::write(&b, &js).unwrap();
    let o = opts(1.0);
    let (sa, sb) = (stats(&analyse(&a, &o), &o), stats(&analyse(&b, &o), &o));
    for (stage, v) in &sa {
        assert_close(v, &sb[stage], 1e-12, stage);
    }
    convert_ok(dir.path(), &["m.mcap", "-o", "c.mcap"]);
    let conv = std::fs::read(dir.path().join("c.mcap")).unwrap();
    assert!(data_messages(&conv) == data_messages(&js));
}

fn convert_ok(dir: &Path, args: &[&str]) -> String {
    let mut all = vec!["convert"];
    all.extend_from_slice(args);
    let out = run_in(dir, &all);
    assert!(
        out.status.success(),
        "convert {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn converted_log_holds_what_the_recorder_writes_in_that_encoding() {
    let base = short_config(6.0, 6.0, 5);
    let (_, mp) = record_to_bytes(&base);
    let (_, js) = record_to_bytes(&with(&base, &["log.encoding=json"]));
    let dir = TempDir::new().unwrap();
    std::fs::write(dir.path().join("m.mcap"), &mp).unwrap();
    convert_ok(dir.path(), &["m.mcap", "-o", "j.mcap"]);
    let conv = std::fs::read(dir.path().join("j.mcap")).unwrap();
    // every message, data and scene, byte for byte the recorder's JSON log
    assert!(data_messages(&conv) == data_messages(&js));
    assert_eq!(encodings(&conv), encodings(&js));
    // metadata kept, in order, plus the convert record after bedload.run
    let names = |b: &[u8]| -> Vec<String> {
        let s = mcap::Summary::read(b).unwrap().unwrap();
        s.metadata_indexes.iter().map(|m| m.name.clone()).collect()
    };
    let mut want = names(&js);
    want.insert(1, "bedload.convert".into());
    assert_eq!(names(&conv), want);
    let s = mcap::Summary::read(&conv).unwrap().unwrap();
    let idx = s
        .metadata_indexes
        .iter()
        .find(|m| m.name == "bedload.convert")
        .unwrap();
    let md = mcap::read::metadata(&conv, idx).unwrap().metadata;
    assert_eq!(md["source"], "m.mcap");
    assert_eq!(md["encoding"], "json");
    let run = s
        .metadata_indexes
        .iter()
        .find(|m| m.name == "bedload.run")
        .unwrap();
    assert_eq!(
        mcap::read::metadata(&conv, run).unwrap().metadata["encoding"],
        "json"
    );
    // and back: the msgpack messages again
    convert_ok(
        dir.path(),
        &["j.mcap", "--encoding", "msgpack", "-o", "m2.mcap"],
    );
    let back = std::fs::read(dir.path().join("m2.mcap")).unwrap();
    assert!(data_messages(&back) == data_messages(&mp));
}

#[test]
fn converted_ranges_analyse_as_the_original_over_that_range() {
    let base = short_config(6.0, 8.0, 9);
    let (_, full) = record_to_bytes(&base);
    let (_, short) = record_to_bytes(&with(&base, &["mpt.duration=5"]));
    let dir = TempDir::new().unwrap();
    let p = |n: &str| dir.path().join(n);
    std::fs::write(p("full.mcap"), &full).unwrap();
    std::fs::write(p("short.mcap"), &short).unwrap();

    // --stage mpt --to 5: the MPT stage of a run of 5 s
    convert_ok(
        dir.path(),
        &[
            "full.mcap",
            "--stage",
            "mpt",
            "--to",
            "5",
            "-o",
            "mpt5.mcap",
        ],
    );
    let conv = std::fs::read(p("mpt5.mcap")).unwrap();
    let topics: Vec<String> = encodings(&conv).into_keys().collect();
    assert!(topics.iter().all(|t| t.starts_with("/mpt/")), "{topics:?}");
    let stats_of = |path: &Path, o: &Options| {
        let r = analyse(path, o);
        stats(&r, o).remove("mpt").expect("mpt stage")
    };
    let o = Options {
        stages: vec!["mpt"],
        ..opts(1.0)
    };
    assert_close(
        &stats_of(&p("mpt5.mcap"), &o),
        &stats_of(&p("short.mcap"), &o),
        1e-12,
        "mpt to 5 s",
    );
    let r = analyse(&p("mpt5.mcap"), &o);
    assert!(r.stage_meta.contains_key("mpt") && !r.stage_meta.contains_key("spt"));

    // --from 3: both stages from 3 s on, analysed with --skip 3
    convert_ok(
        dir.path(),
        &["full.mcap", "--from", "3", "-o", "from3.mcap"],
    );
    let o = opts(3.0);
    let (a, b) = (analyse(&p("from3.mcap"), &o), analyse(&p("full.mcap"), &o));
    let (sa, sb) = (stats(&a, &o), stats(&b, &o));
    assert_eq!(sa.len(), 2);
    for (stage, v) in &sa {
        assert_close(v, &sb[stage], 1e-12, stage);
    }
    let first = data_messages(&std::fs::read(p("from3.mcap")).unwrap());
    for (topic, msgs) in &first {
        assert!(
            msgs.iter().all(|m| m.0 >= 3_000_000_000),
            "{topic} before 3 s"
        );
    }
    assert_eq!(first["/mpt/scene/bed"].len(), 1, "the bed is kept");

    // --topics and --no-scene
    convert_ok(
        dir.path(),
        &[
            "full.mcap",
            "--topics",
            "/mpt/state,/mpt/bed,/mpt/scene/particles",
            "--no-scene",
            "-o",
            "few.mcap",
        ],
    );
    let few: Vec<String> = encodings(&std::fs::read(p("few.mcap")).unwrap())
        .into_keys()
        .collect();
    assert_eq!(few, ["/mpt/bed", "/mpt/state"]);
}

#[test]
fn convert_refuses_damaged_input_and_existing_output() {
    let (_, bytes) = record_to_bytes(&short_config(3.0, 3.0, 1));
    let dir = TempDir::new().unwrap();
    let p = |n: &str| dir.path().join(n);
    std::fs::write(p("in.mcap"), &bytes).unwrap();
    std::fs::write(p("taken.mcap"), b"keep me").unwrap();
    let err = |args: &[&str]| {
        let mut all = vec!["convert"];
        all.extend_from_slice(args);
        let o = run_in(dir.path(), &all);
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let e = err(&["in.mcap", "-o", "taken.mcap"]);
    assert!(e.contains("--force"), "{e}");
    assert_eq!(std::fs::read(p("taken.mcap")).unwrap(), b"keep me");
    convert_ok(dir.path(), &["in.mcap", "-o", "taken.mcap", "--force"]);
    assert!(
        mcap::Summary::read(&std::fs::read(p("taken.mcap")).unwrap())
            .unwrap()
            .is_some()
    );

    // a flipped byte inside a chunk: a CRC error naming the chunk's offset
    let s = mcap::Summary::read(&bytes).unwrap().unwrap();
    let c = &s.chunk_indexes[s.chunk_indexes.len() / 2];
    let mut bad = bytes.clone();
    bad[(c.chunk_start_offset + c.chunk_length / 2) as usize] ^= 0x55;
    std::fs::write(p("bad.mcap"), &bad).unwrap();
    let e = err(&["bad.mcap", "-o", "out.mcap"]);
    assert!(e.contains("bad.mcap") && e.contains("chunk at byte"), "{e}");
    // a cut file: says so and points to repair
    std::fs::write(p("cut.mcap"), &bytes[..bytes.len() / 2]).unwrap();
    let e = err(&["cut.mcap", "-o", "out.mcap"]);
    assert!(
        e.contains("truncated") && e.contains("bedload repair"),
        "{e}"
    );
    let e = err(&["in.mcap", "--from", "5", "--to", "2", "-o", "out.mcap"]);
    assert!(e.contains("--from"), "{e}");
    let e = err(&["in.mcap", "--topics", "/mpt/stat", "-o", "out.mcap"]);
    assert!(e.contains("/mpt/stat ") && e.contains("/mpt/state"), "{e}");
    // nothing left behind: no output, no temporary file
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.contains("out"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn info_and_repair_read_json_logs() {
    let cfg = with(&short_config(3.0, 3.0, 2), &["log.encoding=json"]);
    let (_, bytes) = record_to_bytes(&cfg);
    let dir = TempDir::new().unwrap();
    std::fs::write(dir.path().join("j.mcap"), &bytes).unwrap();
    let o = run_in(dir.path(), &["info", "j.mcap"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.lines()
            .any(|l| l.contains("/mpt/state") && l.contains("json")),
        "{text}"
    );
    // a killed recorder's file, repaired, analyses as far as it goes
    std::fs::write(dir.path().join("cut.mcap"), &bytes[..bytes.len() * 2 / 3]).unwrap();
    let o = run_in(dir.path(), &["repair", "cut.mcap", "-o", "fixed.mcap"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let fixed = std::fs::read(dir.path().join("fixed.mcap")).unwrap();
    assert!(encodings(&fixed).iter().all(|(_, e)| e == "json"));
    let r = analyse(&dir.path().join("fixed.mcap"), &opts(0.0));
    assert!(r.stages.iter().map(|s| s.steps).sum::<u64>() > 500);
}

/// The `viewer:` lines of `record`: a command that works pasted as printed
/// (quoted paths, here with a space and a quote in them), again after a
/// second `record --force`, and writes the MPT stage in json and a layout
/// for it; then what to open.
#[test]
fn record_names_the_command_that_opens_its_log_in_a_viewer() {
    let dir = TempDir::new().unwrap();
    let sub = dir.path().join("my runs' dir");
    std::fs::create_dir(&sub).unwrap();
    let bin_dir = bin().parent().unwrap().to_path_buf();
    let path = format!(
        "{}:{}",
        bin_dir.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    for enc in ["msgpack", "json", "msgpack"] {
        let o = run_in(
            &sub,
            &[
                "record",
                "--quiet",
                "--force",
                "--encoding",
                enc,
                "--set",
                "spt.duration=1",
                "--set",
                "mpt.duration=1",
                "-o",
                "a run.mcap",
            ],
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let out = String::from_utf8_lossy(&o.stdout);
        let mut lines = out.lines().skip_while(|l| !l.starts_with("viewer:  "));
        let cmd = lines.next().expect("a viewer: line")["viewer:  ".len()..].to_string();
        let then = lines.next().unwrap_or("").trim().to_string();
        assert!(
            cmd.starts_with("bedload convert 'a run.mcap' --stage mpt -o 'a run.mpt.json.mcap' --force && bedload layout mpt --log 'a run.mcap' -o 'a run.mpt.layout.json'"),
            "{enc}: {cmd}"
        );
        assert!(
            then.starts_with("then open a run.mpt.json.mcap in Foxglove or Lichtblick")
                && then.contains("import a run.mpt.layout.json"),
            "{then}"
        );
        // pasted into a shell, twice
        for _ in 0..2 {
            let sh = std::process::Command::new("sh")
                .arg("-c")
                .arg(&cmd)
                .current_dir(&sub)
                .env("PATH", &path)
                .output()
                .unwrap();
            assert!(
                sh.status.success(),
                "{cmd}: {}",
                String::from_utf8_lossy(&sh.stderr)
            );
        }
        let conv = std::fs::read(sub.join("a run.mpt.json.mcap")).unwrap();
        let enc_of = encodings(&conv);
        assert_eq!(enc_of["/mpt/state"], "json");
        assert!(enc_of.keys().all(|t| t.starts_with("/mpt/")), "{enc_of:?}");
        let layout: serde_json::Value =
            serde_json::from_slice(&std::fs::read(sub.join("a run.mpt.layout.json")).unwrap())
                .unwrap();
        assert!(layout["configById"]["Plot!heights"].is_object());
        let bytes = std::fs::read(sub.join("a run.mcap")).unwrap();
        assert_eq!(encodings(&bytes)["/mpt/state"], enc);
    }
    // the same line with a quote in the path: the shell reads it back
    let o = run_in(
        &sub,
        &[
            "record",
            "--quiet",
            "--set",
            "spt.duration=1",
            "--set",
            "mpt.duration=1",
            "-o",
            "it's.mcap",
        ],
    );
    let out = String::from_utf8_lossy(&o.stdout);
    let cmd = out
        .lines()
        .find_map(|l| l.strip_prefix("viewer:  "))
        .expect("a viewer: line");
    assert!(
        cmd.starts_with("bedload convert 'it'\\''s.mcap' --stage mpt"),
        "{cmd}"
    );
    let sh = std::process::Command::new("sh")
        .arg("-c")
        .arg(cmd)
        .current_dir(&sub)
        .env("PATH", &path)
        .output()
        .unwrap();
    assert!(
        sh.status.success(),
        "{cmd}: {}",
        String::from_utf8_lossy(&sh.stderr)
    );
    assert!(sub.join("it's.mpt.json.mcap").is_file() && sub.join("it's.mpt.layout.json").is_file());
}

/// Grain entity ids drawn after each frame of a grains' scene channel,
/// frames applied in order (deletions, then entities).
fn drawn_after_each_frame(bytes: &[u8], topic: &str) -> Vec<(u64, Vec<String>)> {
    let mut live = std::collections::BTreeSet::new();
    let mut out = Vec::new();
    for msg in mcap::MessageStream::new(bytes).unwrap() {
        let msg = msg.unwrap();
        if msg.channel.topic != topic {
            continue;
        }
        let v: Value = serde_json::from_slice(&msg.data).unwrap();
        for d in v["deletions"].as_array().unwrap() {
            live.remove(d["id"].as_str().unwrap());
        }
        for e in v["entities"].as_array().unwrap() {
            live.insert(e["id"].as_str().unwrap().to_string());
        }
        out.push((msg.log_time, live.iter().cloned().collect()));
    }
    out
}

fn convert_record(bytes: &[u8]) -> BTreeMap<String, String> {
    let s = mcap::Summary::read(bytes).unwrap().unwrap();
    let idx = s
        .metadata_indexes
        .iter()
        .find(|m| m.name == "bedload.convert")
        .unwrap();
    mcap::read::metadata(bytes, idx).unwrap().metadata
}

fn bed_note(bytes: &[u8]) -> String {
    let msg = mcap::MessageStream::new(bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .find(|m| m.channel.topic == "/mpt/scene/bed")
        .unwrap();
    let v: Value = serde_json::from_slice(&msg.data).unwrap();
    let note = v["entities"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["id"] == "note")
        .unwrap()
        .clone();
    note["texts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["text"].as_str().unwrap().to_string())
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn convert_every_thins_states_and_grain_frames_and_says_so() {
    let mut cfg = with(&short_config(2.0, 6.0, 4), &["log.encoding=json"]);
    cfg.bed.exchange = bedload::config::ExchangeMode::Rate;
    let (_, js) = record_to_bytes(&cfg);
    let dir = TempDir::new().unwrap();
    let p = |n: &str| dir.path().join(n);
    std::fs::write(p("in.mcap"), &js).unwrap();
    let out = convert_ok(dir.path(), &["in.mcap", "--every", "3", "-o", "t.mcap"]);
    let thin = std::fs::read(p("t.mcap")).unwrap();
    // a log this small is estimated by converting it: the estimate is its size
    let est = out
        .lines()
        .find_map(|l| l.strip_prefix("estimate "))
        .expect("an estimate line");
    let mb = format!("{:.1} MB", thin.len() as f64 / 1e6);
    assert!(est.starts_with(&mb), "{est} vs {mb}");
    let (a, b) = (data_messages(&js), data_messages(&thin));
    for (topic, msgs) in &a {
        let kept = &b[topic];
        if topic.ends_with("/scene/plots") {
            // the plotted values about as dense as the kept states: with a
            // frame every `scene_every` steps, every (3 / scene_every)-th
            let stride = (3 / u64::from(cfg.log.scene_every)).max(1) as usize;
            let want: Vec<_> = msgs.iter().step_by(stride).cloned().collect();
            assert!(*kept == want, "{topic}: every {stride}th message");
            assert!(msgs.len() > 6, "{topic}: {} messages", msgs.len());
            continue;
        }
        let framed = topic.ends_with("/scene/particles");
        if topic.ends_with("/state") || framed {
            let want: Vec<_> = msgs.iter().step_by(3).cloned().collect();
            if topic.ends_with("/state") {
                assert!(*kept == want, "{topic}: every third message");
            } else {
                let times = |m: &[(u64, Vec<u8>)]| m.iter().map(|m| m.0).collect::<Vec<_>>();
                assert_eq!(times(kept), times(&want), "{topic}");
            }
            assert!(msgs.len() > 6, "{topic}: {} messages", msgs.len());
        } else if !topic.ends_with("/scene/bed") {
            assert!(kept == msgs, "{topic}: kept whole");
        }
    }
    // the thinned grain frames draw, at each, the grains the full log draws
    for stage in ["spt", "mpt"] {
        let topic = format!("/{stage}/scene/particles");
        let full = drawn_after_each_frame(&js, &topic);
        let thinned = drawn_after_each_frame(&thin, &topic);
        let want: Vec<_> = full.into_iter().step_by(3).collect();
        assert_eq!(thinned, want, "{topic}");
    }
    assert!(
        js.windows(b"\"type\":0".len()).any(|w| w == b"\"type\":0"),
        "the exchange run deletes grains"
    );
    // the stride: in the metadata and in the note; a second thinning multiplies it
    assert_eq!(convert_record(&thin)["every"], "3");
    assert!(bed_note(&thin).contains("--every 3"), "{}", bed_note(&thin));
    assert!(!bed_note(&js).contains("Thinned"));
    convert_ok(dir.path(), &["t.mcap", "--every", "2", "-o", "t6.mcap"]);
    let t6 = std::fs::read(p("t6.mcap")).unwrap();
    assert!(bed_note(&t6).contains("--every 6"), "{}", bed_note(&t6));
    let n = |b: &[u8]| data_messages(b)["/mpt/state"].len();
    assert_eq!(n(&t6), n(&js).div_ceil(6));

    // --every 0 is refused, naming the option
    let o = run_in(
        dir.path(),
        &["convert", "in.mcap", "--every", "0", "-o", "z.mcap"],
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--every 0"));
    assert!(!p("z.mcap").exists());
}

#[test]
fn a_sampled_size_estimate_is_near_the_output() {
    let mut cfg = with(&short_config(2.0, 8.0, 4), &[]);
    cfg.sizing.n_particles = Some(60);
    let (_, mp) = record_to_bytes(&cfg);
    let dir = TempDir::new().unwrap();
    let p = |n: &str| dir.path().join(n);
    std::fs::write(p("in.mcap"), &mp).unwrap();
    let writer = Config::preset("paper").unwrap().log.writer_options();
    for (every, from) in [(1, None), (4, Some(3.0))] {
        let o = bedload::log::convert::ConvertOptions {
            encoding: bedload::log::encoding::Encoding::Json,
            stage: None,
            from,
            to: None,
            topics: None,
            scene: true,
            every,
            force: true,
            writer: writer.clone(),
        };
        let est =
            bedload::log::convert::estimate_from(&p("in.mcap"), &o, mp.len() as u64 / 2).unwrap();
        assert!(!est.exact);
        let rep = bedload::log::convert::convert(&p("in.mcap"), &p("out.mcap"), &o).unwrap();
        let ratio = est.bytes as f64 / rep.output_len as f64;
        assert!(
            (0.5..2.0).contains(&ratio),
            "every {every}, from {from:?}: estimate {} vs {} bytes",
            est.bytes,
            rep.output_len
        );
    }
}
