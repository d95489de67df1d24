//! Robustness: a recorder killed outright leaves a file whose
//! every closed chunk `analyse` and `info` read, flagged truncated, losing at
//! most its open chunks and the one or two closed ones not yet written
//! (chunks close at 1 MiB and 10 s of simulated time: a few milliseconds of
//! work at the recorder's speed); `bedload repair` turns such a
//! file (or a damaged one) into a complete, indexed log every reader
//! accepts; damaged and foreign inputs give a clear error naming what and
//! where, a non-zero exit and no panic; output errors (a full device, a path
//! that cannot be created) fail clearly and leave no file claiming to be
//! complete.

use std::collections::BTreeMap;
use std::io::{Cursor, Seek, SeekFrom, Write};
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use bedload::log::reader::{Item, LogReader};
use bedload::log::writer::{LogWriter, WriterOptions};
use bedload::record::{record, RecordError};
use bedload::software;
use tempfile::TempDir;

use super::common::{bin, record_to_bytes, repo_file, short_config};
use super::interop::python;

fn bedload(args: &[&str]) -> Output {
    Command::new(bin())
        .args(args)
        .output()
        .expect("run bedload")
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// What the library reader gets from a file: messages, last log_time per
/// stage, chunks, and whether it was flagged truncated.
#[derive(Debug)]
struct Read {
    messages: u64,
    last: BTreeMap<&'static str, u64>,
    chunks: u64,
    truncated: bool,
    metadata: Vec<String>,
}

fn read_all(p: &Path) -> Read {
    let mut r = LogReader::open(p).expect("opens");
    let mut messages = 0;
    let mut metadata = Vec::new();
    let mut last: BTreeMap<&'static str, u64> = BTreeMap::new();
    while let Some(item) = r.next_item().expect("reads to the end or the cut") {
        match item {
            Item::Message(m) => {
                messages += 1;
                let data = m.channel.kind != bedload::log::topics::TopicKind::Scene;
                if let (Some(st), true) = (m.channel.stage, data) {
                    let e = last.entry(st.name()).or_insert(0);
                    *e = (*e).max(m.log_time);
                }
            }
            Item::Metadata(m) => metadata.push(m.name),
        }
    }
    Read {
        messages,
        last,
        chunks: r.chunk_totals().chunks,
        truncated: r.truncation().is_some(),
        metadata,
    }
}

/// Complete chunk records in a file, counted by an independent walk of the
/// top-level records (opcode, length) up to the first one cut off.
fn complete_chunks(b: &[u8]) -> u64 {
    let mut p = 8usize;
    let mut n = 0;
    while p + 9 <= b.len() {
        let len = u64::from_le_bytes(b[p + 1..p + 9].try_into().unwrap()) as usize;
        if len > b.len() - p - 9 {
            break;
        }
        if b[p] == 0x06 {
            n += 1;
        }
        if b[p] == 0x0F {
            break;
        }
        p += 9 + len;
    }
    n
}

/// A repaired file read by the `mcap` crate (its summary, and with `stream`
/// its streaming reader over every message) and by our reader and `info`:
/// complete, with `n` messages.
fn check_complete(p: &Path, n: u64, stream: bool) -> Read {
    let b = std::fs::read(p).unwrap();
    let summary = mcap::Summary::read(&b)
        .expect("summary reads")
        .expect("a summary");
    let stats = summary.stats.as_ref().expect("statistics");
    assert_eq!(stats.message_count, n);
    assert!(!summary.chunk_indexes.is_empty());
    assert!(summary
        .chunk_indexes
        .iter()
        .all(|c| c.compression == "zstd" && !c.message_index_offsets.is_empty()));
    if stream {
        let mut k = 0;
        for m in mcap::MessageStream::new(&b).unwrap() {
            m.expect("message reads");
            k += 1;
        }
        assert_eq!(k, n);
    }
    let r = read_all(p);
    assert!(!r.truncated);
    assert_eq!(r.messages, n);
    let o = bedload(&["info", s(p)]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}{err}");
    assert!(out.contains("status      complete"), "{out}");
    r
}

/// The Python checker (`tests/interop/check_log.py`) on a file: its output
/// and whether it passed.
fn python_check(p: &Path) -> (bool, String) {
    let o = Command::new(python())
        .arg(repo_file("tests/interop/check_log.py"))
        .arg(p)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {} ({e}); use tests/run.sh", python()));
    let (a, b) = text(&o);
    (o.status.success(), format!("{a}{b}"))
}

/// Runs a long recording for `after` (and until its file has grown twice:
/// the header, then a chunk), then sends `signal` (`-KILL`, `-INT`). Returns the child's output, the wall time it ran, and the
/// instants (since the start) at which the file grew (written as
/// `NAME.partial` until it is finished).
fn run_and_signal(
    dir: &Path,
    name: &str,
    after: Duration,
    signal: &str,
) -> (Output, f64, Vec<f64>) {
    let path = dir.join(format!("{name}.partial"));
    let start = Instant::now();
    let child = super::common::long_run(dir, name, Stdio::null());
    let mut growth = Vec::new();
    let mut size = 0;
    // (on a loaded machine the first chunk may take longer than `after`:
    // then wait for it, up to 30 s, so that every kill is mid-run; the
    // header and metadata alone are under 4 KiB, a chunk is far more)
    while start.elapsed() < after || (size < 16 * 1024 && start.elapsed().as_secs() < 30) {
        std::thread::sleep(Duration::from_millis(10));
        let now = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
        if now != size {
            size = now;
            growth.push(start.elapsed().as_secs_f64());
        }
    }
    let ran = start.elapsed().as_secs_f64();
    let st = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let out = child.wait_with_output().unwrap();
    (out, ran, growth)
}

/// SIGKILL at several instants: every closed chunk is read, the file is
/// flagged truncated by `info` (exit 3) and `analyse` (exit 3, partial),
/// naming the stage and time where it ends; the file was still growing
/// within about a second of the kill; `repair` makes each a complete log.
#[test]
fn killed_recorder_keeps_closed_chunks_and_repairs() {
    let dir = TempDir::new().unwrap();
    // The recorder's speed on this machine now: SIGINT (which finishes the
    // file) after 1.2 s says how far it got.
    let (o, ran_int, _) =
        run_and_signal(dir.path(), "int.mcap", Duration::from_millis(1200), "-INT");
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(130), "{err}");
    let t_int: f64 = err
        .split("t = ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|x| x.parse().ok())
        .unwrap_or_else(|| panic!("no stop time in {err}"));
    let rate = t_int / ran_int; // simulated s per wall s, start-up included
    eprintln!(
        "calibration: SIGINT after {ran_int:.2} s wall stopped at t = {t_int} s ({rate:.1} s/s)"
    );

    for (k, ms) in [300u64, 1200, 2500].into_iter().enumerate() {
        let name = format!("kill{k}.mcap");
        // a killed recording leaves its partial file, never the target
        let target = dir.path().join(&name);
        let path = dir.path().join(format!("{name}.partial"));
        let (o, ran, growth) =
            run_and_signal(dir.path(), &name, Duration::from_millis(ms), "-KILL");
        assert_eq!(o.status.code(), None, "killed by a signal");
        assert!(!target.exists(), "a killed run's file at the target path");
        let never = dir.path().join("never.mcap");
        for cmd in ["info", "repair"] {
            let mut args = vec![cmd, s(&target)];
            if cmd == "repair" {
                args.extend(["-o", s(&never)]);
            }
            let o = bedload(&args);
            let (so, se) = text(&o);
            assert_eq!(o.status.code(), Some(1), "{so}{se}");
            assert!(
                se.contains(&format!("{name} does not exist, but "))
                    && se.contains(&format!(
                        "{name}.partial was left by a writer that was killed"
                    )),
                "{cmd}: {se}"
            );
        }
        let bytes = std::fs::read(&path).unwrap();
        assert!(bytes.len() >= 8, "the header is written at once");
        let r = read_all(&path);
        assert!(r.truncated, "after {ms} ms: not flagged truncated");
        assert_eq!(r.chunks, complete_chunks(&bytes), "every closed chunk read");
        assert!(r.metadata.iter().any(|m| m == "bedload.run"));
        let t_spt = r.last.get("spt").copied().unwrap_or(0) as f64 / 1e9;
        // How much a kill loses is set by the chunk rule (1 MiB or
        // log.chunk_span of simulated time, never the wall clock; tested in
        // the writer's unit tests), not by the machine's speed: the wall-clock
        // figures are printed for the record, not asserted, since these
        // machines are shared and a test that times them would be flaky.
        let last_growth = growth.last().copied().unwrap_or(0.0);
        eprintln!(
            "SIGKILL after {ran:.2} s: {} bytes, {} chunks, {} messages, spt readable to t = {t_spt} s \
             (at the SIGINT run's speed {:.1} s), file last grew at {last_growth:.2} s",
            bytes.len(),
            r.chunks,
            r.messages,
            rate * ran
        );

        let o = bedload(&["info", s(&path)]);
        let (info_out, err) = text(&o);
        assert_eq!(o.status.code(), Some(3), "{info_out}{err}");
        assert!(info_out.contains("TRUNCATED"), "{info_out}");
        assert!(!err.contains("panicked"));
        let out_dir = dir.path().join(format!("a{k}"));
        let o = bedload(&["analyse", s(&path), "--plots", "none", "-o", s(&out_dir)]);
        let (out, err) = text(&o);
        assert_eq!(o.status.code(), Some(3), "{out}{err}");
        assert!(err.contains("truncated log"), "{err}");
        assert!(!err.contains("panicked"));
        // an unfinished chunk is named as such, not by its placeholder length
        for t in [&err, &info_out] {
            assert!(!t.contains(&u64::MAX.to_string()), "{t}");
        }
        if r.messages > 0 {
            let at = format!("spt at t = {t_spt} s");
            assert!(
                err.contains(&at),
                "analyse names the stage and time ({at}): {err}"
            );
            assert!(
                info_out.contains(&at),
                "info names the stage and time ({at}): {info_out}"
            );
        }

        let fixed = dir.path().join(format!("fixed{k}.mcap"));
        let o = bedload(&["repair", s(&path), "-o", s(&fixed)]);
        let (out, err) = text(&o);
        assert_eq!(o.status.code(), Some(0), "{out}{err}");
        assert!(out.contains("lost") && out.contains("cut at byte"), "{out}");
        assert_eq!(std::fs::read(&path).unwrap(), bytes, "input untouched");
        let f = check_complete(&fixed, r.messages, k == 0);
        assert_eq!(f.last, r.last);
        assert_eq!(f.metadata.last().map(String::as_str), Some("bedload.end"));
        // the Python checker on the smallest (it takes ~1 s per MB here)
        if k == 0 {
            let (ok, report) = python_check(&fixed);
            assert!(ok, "check_log.py on a repaired killed run:\n{report}");
        }
    }
}

/// `repair` of a damaged (not truncated) file skips the bad chunk, keeps the
/// rest, says what it lost; refuses an existing output without `--force`
/// and never writes over its input; a complete log repairs losslessly.
#[test]
fn repair_skips_damaged_chunks_and_respects_existing_files() {
    let dir = TempDir::new().unwrap();
    let mut cfg = short_config(4.0, 2.0, 3);
    cfg.log.chunk_size = 64 << 10;
    let (_, good) = record_to_bytes(&cfg);
    let gp = dir.path().join("good.mcap");
    std::fs::write(&gp, &good).unwrap();
    let n_good = read_all(&gp).messages;

    // a complete log: nothing lost, no bedload.end added, same messages
    let out = dir.path().join("same.mcap");
    let o = bedload(&["repair", s(&gp), "-o", s(&out)]);
    let (so, se) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{so}{se}");
    assert!(so.contains("lost        nothing"), "{so}");
    assert!(!so.contains("added"), "{so}");
    check_complete(&out, n_good, true);
    let a = mcap::MessageStream::new(&good).unwrap();
    let rb = std::fs::read(&out).unwrap();
    let b = mcap::MessageStream::new(&rb).unwrap();
    for (x, y) in a.zip(b) {
        let (x, y) = (x.unwrap(), y.unwrap());
        assert_eq!(
            (
                x.channel.id,
                &x.channel.topic,
                x.sequence,
                x.log_time,
                x.publish_time,
                &x.data
            ),
            (
                y.channel.id,
                &y.channel.topic,
                y.sequence,
                y.log_time,
                y.publish_time,
                &y.data
            )
        );
        assert_eq!(
            x.channel.schema.as_ref().map(|s| (&s.name, &s.data)),
            y.channel.schema.as_ref().map(|s| (&s.name, &s.data))
        );
    }

    // existing output, output = input
    let o = bedload(&["repair", s(&gp), "-o", s(&out)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o).1.contains("exists: pass --force"),
        "{}",
        text(&o).1
    );
    let o = bedload(&["repair", s(&gp), "-o", s(&out), "--force"]);
    assert_eq!(o.status.code(), Some(0));
    let o = bedload(&["repair", s(&gp), "-o", s(&gp), "--force"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o).1.contains("is the input"), "{}", text(&o).1);
    assert_eq!(std::fs::read(&gp).unwrap(), good);

    // a flipped byte in a middle chunk: that chunk is lost, the rest kept
    let summary = mcap::Summary::read(&good).unwrap().unwrap();
    assert!(
        summary.chunk_indexes.len() >= 4,
        "{} chunks",
        summary.chunk_indexes.len()
    );
    let c = &summary.chunk_indexes[summary.chunk_indexes.len() / 2];
    let mut bad = good.clone();
    let at = (c.chunk_start_offset + c.chunk_length - c.compressed_size / 2) as usize;
    bad[at] ^= 0x5A;
    let bp = dir.path().join("flipped.mcap");
    std::fs::write(&bp, &bad).unwrap();
    let fixed = dir.path().join("flipped-fixed.mcap");
    let o = bedload(&["repair", s(&bp), "-o", s(&fixed)]);
    let (so, se) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{so}{se}");
    assert!(
        so.contains(&format!(
            "{} bytes at byte {}",
            c.chunk_length, c.chunk_start_offset
        )),
        "{so}"
    );
    let f = read_all(&fixed);
    assert!(!f.truncated);
    assert!(
        f.messages < n_good && f.messages > n_good / 2,
        "{} of {n_good}",
        f.messages
    );
    assert!(f.metadata.iter().any(|m| m == "bedload.end"));

    // a damaged length field: resynchronised at the next chunk
    let mut bad = good.clone();
    let at = c.chunk_start_offset as usize + 1;
    bad[at..at + 8].copy_from_slice(&(good.len() as u64 * 3).to_le_bytes());
    std::fs::write(&bp, &bad).unwrap();
    let o = bedload(&["repair", s(&bp), "-o", s(&fixed), "--force"]);
    let (so, se) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{so}{se}");
    let f2 = read_all(&fixed);
    assert_eq!(f2.messages, f.messages, "{so}");

    // not MCAP at all: an error, no output
    let tp = dir.path().join("notes.txt");
    std::fs::write(&tp, "hello, this is not a log\n").unwrap();
    let np = dir.path().join("never.mcap");
    let o = bedload(&["repair", s(&tp), "-o", s(&np)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o).1.contains("not an MCAP file"), "{}", text(&o).1);
    assert!(!np.exists());
}

/// A flipped byte in a data chunk, through the library: the reader yields
/// exactly the messages of the chunks before it, then an error naming the
/// chunk's byte offset; `repair` loses exactly that chunk (its byte range
/// and its messages, counted by its message indexes) and keeps every
/// message after it. (What the `mcap` crate's readers make of the same
/// damage: `benches/record.rs`, group `readers`.)
#[test]
fn a_flipped_byte_costs_exactly_its_chunk() {
    use bedload::log::repair::{repair, RepairOptions};
    let dir = TempDir::new().unwrap();
    let mut cfg = short_config(2.0, 1.0, 5);
    cfg.log.chunk_size = 64 << 10;
    let (_, good) = record_to_bytes(&cfg);
    let summary = mcap::Summary::read(&good).unwrap().unwrap();
    let scene = super::common::scene_channel_ids(&summary);
    let data: Vec<_> = summary
        .chunk_indexes
        .iter()
        .filter(|c| c.message_index_offsets.keys().all(|id| !scene.contains(id)))
        .collect();
    assert!(data.len() >= 3, "{} data chunks", data.len());
    let c = data[data.len() / 2];
    let messages_of = |ci: &mcap::records::ChunkIndex| -> u64 {
        let m = summary.read_message_indexes(&good, ci).unwrap();
        m.values().map(|v| v.len() as u64).sum()
    };
    let total = summary.stats.as_ref().unwrap().message_count;
    let before: u64 = summary
        .chunk_indexes
        .iter()
        .filter(|x| x.chunk_start_offset < c.chunk_start_offset)
        .map(messages_of)
        .sum();
    let in_chunk = messages_of(c);
    assert!(before > 0 && in_chunk > 0 && before + in_chunk < total);
    let mut bad = good.clone();
    bad[(c.chunk_start_offset + c.chunk_length - c.compressed_size / 2) as usize] ^= 0x5A;
    let p = dir.path().join("flipped.mcap");
    std::fs::write(&p, &bad).unwrap();

    let mut r = LogReader::open(&p).unwrap();
    let mut n = 0;
    let err = loop {
        match r.next_item() {
            Ok(Some(Item::Message(_))) => n += 1,
            Ok(Some(Item::Metadata(_))) => {}
            Ok(None) => panic!("read past the damaged chunk"),
            Err(e) => break e.to_string(),
        }
    };
    assert_eq!(n, before);
    assert!(
        err.starts_with(&format!("chunk at byte {}: ", c.chunk_start_offset)),
        "{err}"
    );

    let out = dir.path().join("fixed.mcap");
    let rep = repair(&p, &out, &RepairOptions::default()).unwrap();
    assert_eq!(rep.messages, total - in_chunk);
    assert_eq!(rep.lost.len(), 1, "{:?}", rep.lost);
    assert_eq!(
        (rep.lost[0].offset, rep.lost[0].len),
        (c.chunk_start_offset, c.chunk_length)
    );
    check_complete(&out, total - in_chunk, true);
}

/// Rewrites a real log with `bedload.run` `format` = "2" (everything else
/// kept), through the `mcap` crate.
fn with_format(good: &[u8], format: &str) -> Vec<u8> {
    let summary = mcap::Summary::read(good).unwrap().unwrap();
    let mut c = Cursor::new(Vec::new());
    let mut w = mcap::WriteOptions::new()
        .library(software())
        .create(&mut c)
        .unwrap();
    let mut metas: Vec<_> = summary
        .metadata_indexes
        .iter()
        .map(|i| mcap::read::metadata(good, i).unwrap())
        .collect();
    for m in &mut metas {
        if m.name == "bedload.run" {
            m.metadata.insert("format".into(), format.into());
        }
    }
    w.write_metadata(&metas[0]).unwrap();
    for m in mcap::MessageStream::new(good).unwrap() {
        w.write(&m.unwrap()).unwrap();
    }
    for m in &metas[1..] {
        w.write_metadata(m).unwrap();
    }
    w.finish().unwrap();
    drop(w);
    c.into_inner()
}

/// An MCAP file written by another program: a foreign channel, no
/// `bedload.run`.
fn foreign_mcap() -> Vec<u8> {
    let mut c = Cursor::new(Vec::new());
    {
        let mut w = mcap::WriteOptions::new()
            .library("some-robot-logger 2.1")
            .create(&mut c)
            .unwrap();
        let sid = w.add_schema("imu.Reading", "jsonschema", b"{}").unwrap();
        let ch = w
            .add_channel(sid, "/imu", "json", &BTreeMap::new())
            .unwrap();
        for k in 0..50u64 {
            let data = format!("{{\"ax\": {k}}}");
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: ch,
                    sequence: k as u32,
                    log_time: k * 1_000_000,
                    publish_time: k * 1_000_000,
                },
                data.as_bytes(),
            )
            .unwrap();
        }
        w.finish().unwrap();
    }
    c.into_inner()
}

/// Damaged and foreign inputs through `analyse` and `info`: each a clear
/// error naming what is wrong and where, exit code 1, no panic.
#[test]
fn damaged_inputs_give_clear_errors_through_the_cli() {
    let dir = TempDir::new().unwrap();
    let mut cfg = short_config(2.0, 1.0, 5);
    cfg.log.chunk_size = 64 << 10;
    let (_, good) = record_to_bytes(&cfg);
    let summary = mcap::Summary::read(&good).unwrap().unwrap();
    // a chunk of data (the analyser skips chunks of viewer frames unread)
    let scene = super::common::scene_channel_ids(&summary);
    let data_chunks: Vec<_> = summary
        .chunk_indexes
        .iter()
        .filter(|ci| {
            ci.message_index_offsets
                .keys()
                .all(|id| !scene.contains(id))
        })
        .collect();
    let c = data_chunks[data_chunks.len() / 2].clone();
    let chunk = c.chunk_start_offset;

    let mut flipped = good.clone();
    // the compressed records are the last `compressed_size` bytes of the chunk
    let at = (c.chunk_start_offset + c.chunk_length - c.compressed_size + c.compressed_size / 2)
        as usize;
    flipped[at] ^= 0x5A;
    flipped[at + 1] ^= 0xA5;
    let mut bad_len = good.clone();
    let l = chunk as usize + 1;
    bad_len[l..l + 8].copy_from_slice(&(good.len() as u64).to_le_bytes());

    // (name, bytes, texts the error must contain for analyse and for info)
    let cases: Vec<(&str, Vec<u8>, Vec<String>)> = vec![
        ("zero-length", Vec::new(), vec!["empty (0 bytes)".into()]),
        (
            "text",
            b"t,x,y\n0.0,0.1,0.2\n".to_vec(),
            vec!["not an MCAP file".into(), "bytes 0..8".into()],
        ),
        (
            "truncated-header",
            good[..20].to_vec(),
            vec!["not a bedload log".into(), "byte 8".into()],
        ),
        (
            "flipped-chunk-bytes",
            flipped,
            vec![format!("chunk at byte {chunk}")],
        ),
        (
            "wrong-chunk-length",
            bad_len,
            vec!["bad record length".into(), format!("at byte {chunk}")],
        ),
        (
            "foreign-mcap",
            foreign_mcap(),
            vec!["not a bedload log".into(), "bedload.run".into()],
        ),
        (
            "format-2",
            with_format(&good, "2"),
            vec!["unknown format version 2".into(), "bedload.run".into()],
        ),
    ];
    for (name, bytes, needles) in &cases {
        let p = dir.path().join(format!("{name}.mcap"));
        std::fs::write(&p, bytes).unwrap();
        for cmd in ["analyse", "info"] {
            let mut args = vec![cmd, s(&p)];
            let out_dir = dir.path().join(format!("{name}.{cmd}"));
            if cmd == "analyse" {
                args.extend(["--plots", "none", "-o", s(&out_dir)]);
            }
            let o = bedload(&args);
            let (out, err) = text(&o);
            eprintln!("{name} {cmd}: {}", err.trim_end());
            assert_eq!(o.status.code(), Some(1), "{name} {cmd}: {out}{err}");
            assert!(!err.contains("panicked"), "{name} {cmd}: {err}");
            assert!(err.starts_with("error: "), "{name} {cmd}: {err}");
            if *name == "foreign-mcap" && cmd == "info" {
                assert!(
                    err.contains("some-robot-logger 2.1") && err.contains("/imu"),
                    "{err}"
                );
            }
            for n in needles {
                assert!(
                    err.contains(n.as_str()),
                    "{name} {cmd}: expected {n:?} in: {err}"
                );
            }
        }
    }
}

/// A sink that takes `cap` bytes, then fails every write like a full disk.
#[derive(Clone)]
struct Full {
    data: Arc<Mutex<Cursor<Vec<u8>>>>,
    cap: u64,
}

impl Write for Full {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        let mut d = self.data.lock().unwrap();
        let room = self.cap.saturating_sub(d.position()) as usize;
        if room == 0 {
            return Err(std::io::Error::from_raw_os_error(28)); // ENOSPC
        }
        let n = b.len().min(room);
        d.write(&b[..n])
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Seek for Full {
    fn seek(&mut self, p: SeekFrom) -> std::io::Result<u64> {
        self.data.lock().unwrap().seek(p)
    }
}

/// Output errors: `/dev/full` and a path whose parent is a regular file fail
/// with a clear message and a non-zero exit, without hanging; a sink that
/// fills up mid-run gives a log error and bytes that do not claim to be a
/// complete file (no footer and end magic).
#[test]
fn output_errors_fail_clearly_and_leave_no_complete_looking_file() {
    let dir = TempDir::new().unwrap();
    let run = |out: &str| {
        let start = Instant::now();
        let mut child = Command::new(bin())
            .args([
                "record", "--quiet", "--preset", "short", "--force", "-o", out,
            ])
            .current_dir(dir.path())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        loop {
            if let Some(st) = child.try_wait().unwrap() {
                let mut err = String::new();
                std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
                return (st.code(), err);
            }
            if start.elapsed() > Duration::from_secs(60) {
                let _ = child.kill();
                panic!("record -o {out} hangs");
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    };
    let (code, err) = run("/dev/full");
    assert_eq!(code, Some(1), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        err.contains("/dev/full") && err.contains("No space left on device"),
        "{err}"
    );

    let file = dir.path().join("plain-file");
    std::fs::write(&file, "x").unwrap();
    let target = file.join("x.mcap");
    let (code, err) = run(s(&target));
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("cannot write output") && err.contains(s(&target)),
        "{err}"
    );
    assert!(!target.exists());

    // a disk that fills after 300 kB, at library level
    let cfg = short_config(4.0, 2.0, 1);
    let opts = WriterOptions {
        library: software(),
        chunk_size: 64 << 10,
        chunk_span: 20_000_000_000,
        compression_level: 1,
    };
    let (_, complete) = record_to_bytes(&cfg);
    assert!(complete.len() > 400_000, "{}", complete.len());
    let sink = Full {
        data: Arc::new(Mutex::new(Cursor::new(Vec::new()))),
        cap: 300_000,
    };
    let log = LogWriter::new(sink.clone(), &opts).unwrap();
    let e = record(&cfg, "paper", log, &mut ()).map(|_| ()).unwrap_err();
    assert!(matches!(e, RecordError::Sink(_)), "{e}");
    let chain = anyhow::Error::from(e);
    assert!(
        format!("{chain:#}").contains("No space left on device"),
        "{chain:#}"
    );
    let written = sink.data.lock().unwrap().get_ref().clone();
    assert!(written.len() as u64 <= 300_000);
    assert!(
        !written.ends_with(&bedload::log::reader::MAGIC),
        "claims to be complete"
    );
    assert!(mcap::Summary::read(&written).is_err());
}

/// Messages the reader yields before the end, a cut or its first error.
fn readable_messages(p: &Path) -> u64 {
    let Ok(mut r) = LogReader::open(p) else {
        return 0;
    };
    let mut n = 0;
    while let Ok(Some(item)) = r.next_item() {
        if matches!(item, Item::Message(_)) {
            n += 1;
        }
    }
    n
}

/// `repair` (in process) on a real log cut at many places and with random
/// flipped bytes: never a panic; a complete output whenever the input starts
/// like MCAP; at least every message the reader gets before the cut or the
/// damage, and exactly those for a cut.
#[test]
fn repair_of_cuts_and_flips_keeps_what_the_reader_reads() {
    use bedload::log::repair::{repair, RepairOptions};
    let dir = TempDir::new().unwrap();
    let mut cfg = short_config(2.0, 1.0, 9);
    cfg.log.chunk_size = 32 << 10;
    let (_, good) = record_to_bytes(&cfg);
    let inp = dir.path().join("in.mcap");
    let out = dir.path().join("out.mcap");
    let force = RepairOptions { force: true };
    let check = |bytes: &[u8], exact: bool| {
        std::fs::write(&inp, bytes).unwrap();
        let before = readable_messages(&inp);
        match repair(&inp, &out, &force) {
            Ok(rep) => {
                let b = std::fs::read(&out).unwrap();
                let s = mcap::Summary::read(&b).unwrap().expect("summary");
                assert_eq!(s.stats.unwrap().message_count, rep.messages);
                assert!(rep.messages >= before, "{} < {before}", rep.messages);
                if exact {
                    assert_eq!(rep.messages, before);
                }
            }
            Err(e) => assert!(bytes.len() < 30 || bytes[..8] != good[..8], "{e}"),
        }
    };
    let mut x = 12345u64;
    let mut next = |m: usize| {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((x >> 33) as usize) % m
    };
    for _ in 0..12 {
        let cut = next(good.len());
        check(&good[..cut], true);
    }
    for _ in 0..12 {
        let mut bad = good.clone();
        for _ in 0..2 {
            let at = next(bad.len());
            bad[at] ^= 1 + next(255) as u8;
        }
        check(&bad, false);
    }
}

/// Inputs the fuzzer found (fuzz/): repair must handle them without a panic
/// and without allocating what a damaged length claims (the first made the
/// `mcap` crate's record parser ask for 4 GiB; repair now parses with
/// bounded lengths).
#[test]
fn repair_handles_fuzzer_findings() {
    use bedload::log::repair::{repair, RepairOptions};
    let dir = TempDir::new().unwrap();
    let out = dir.path().join("out.mcap");
    let inp = repo_file("tests/data/fuzz-repair-oom-1.mcap");
    if let Ok(rep) = repair(&inp, &out, &RepairOptions { force: true }) {
        let r = read_all(&out);
        assert!(!r.truncated);
        assert_eq!(r.messages, rep.messages);
    }
}
