//! The whole paper run (SPT 200 s + MPT 100 s, ~150,000 steps): physics
//! alone, and recorded with and without the scene channels, into memory and
//! into a file (as `bedload record` does), to see what the log costs. Steps
//! per second and MB of log per second.
//!
//! First, paired rounds (physics alone, then each way of recording, in
//! turn) print the ratio of each recording to the physics of its round:
//! on a shared machine the load changes between criterion's groups, but
//! hardly within a round. `BEDLOAD_BENCH_ROUNDS` (15) sets the rounds,
//! `BEDLOAD_BENCH_DIR` the directory of the file (the system's temporary
//! directory; e.g. `/dev/shm` to leave the disk out). The rounds record to
//! a file in both data encodings (`log.encoding` msgpack and json).
//! `BEDLOAD_BENCH_SET` (comma-separated `--set` overrides of the paper
//! preset, e.g. `sizing.n_particles=10000,mpt.duration=5`) changes the run
//! of the paired rounds; `BEDLOAD_BENCH_PAIRED_ONLY=1` skips criterion,
//! `BEDLOAD_BENCH_ROUNDS=0` the paired rounds.
//!
//! The group `writers` keeps the hand-written writer honest: the paper
//! run's messages, ready-encoded, written into memory by our `LogWriter`
//! (hand-framed chunks, each compressed whole on its writer thread) and by
//! the `mcap` crate's `Writer` (single-threaded, `compression_threads(0)`),
//! both at zstd level 1 (the crate takes no negative level), and ours at
//! the recorder's default level -3.
//!
//! `cargo bench --bench record` (`-- writers` for that group alone)

use std::io::Cursor;
use std::path::Path;
use std::time::{Duration, Instant};

use criterion::{criterion_group, BatchSize, Criterion, Throughput};

use bedload::config::Config;
use bedload::log::schemas;
use bedload::log::writer::{LogWriter, WriterOptions};
use bedload::physics::sequence::run_sequence;
use bedload::record::record;

/// SPT, sizing and MPT with no observer (the run sequence users run, with
/// the null sink): the simulation alone. Returns the steps.
fn simulate(cfg: &Config) -> u64 {
    run_sequence(&cfg.run_plan(), &mut ()).unwrap().steps()
}

fn record_bytes(cfg: &Config) -> usize {
    let opts = cfg.log.writer_options();
    let log = LogWriter::new(Cursor::new(Vec::with_capacity(64 << 20)), &opts).unwrap();
    record(cfg, "paper", log, &mut ())
        .unwrap()
        .1
        .into_inner()
        .len()
}

/// Record into a new file at `path` (a buffered file, as the CLI writes).
fn record_file(cfg: &Config, path: &Path) -> u64 {
    let log = LogWriter::create(path, &cfg.log.writer_options()).unwrap();
    record(cfg, "paper", log, &mut ()).unwrap();
    std::fs::metadata(path).unwrap().len()
}

/// The paper run's messages as recorded, ready-encoded, in file order.
struct Messages {
    /// (topic, schema name, message encoding) of each channel.
    channels: Vec<(String, &'static str, String)>,
    /// (channel index, log time, data).
    messages: Vec<(usize, u64, Vec<u8>)>,
}

fn paper_messages() -> Messages {
    let bytes = {
        let cfg = Config::paper();
        let log = LogWriter::new(Cursor::new(Vec::new()), &cfg.log.writer_options()).unwrap();
        record(&cfg, "paper", log, &mut ()).unwrap().1.into_inner()
    };
    let mut m = Messages {
        channels: Vec::new(),
        messages: Vec::new(),
    };
    let mut index = std::collections::HashMap::new();
    for msg in mcap::MessageStream::new(&bytes).unwrap() {
        let msg = msg.unwrap();
        let c = &msg.channel;
        let k = *index.entry(c.id).or_insert_with(|| {
            let name = c
                .schema
                .as_ref()
                .map(|s| s.name.clone())
                .unwrap_or_default();
            // the writer names schemas of schemas/ by 'static name
            let name: &'static str = Box::leak(name.into_boxed_str());
            m.channels
                .push((c.topic.clone(), name, c.message_encoding.clone()));
            m.channels.len() - 1
        });
        m.messages.push((k, msg.log_time, msg.data.into_owned()));
    }
    m
}

/// The messages through our writer at zstd `level`; the file's length.
fn write_ours(m: &Messages, level: i32) -> usize {
    let opts = WriterOptions {
        compression_level: level,
        ..Config::paper().log.writer_options()
    };
    let mut w = LogWriter::new(Cursor::new(Vec::with_capacity(64 << 20)), &opts).unwrap();
    let channels: Vec<_> = m
        .channels
        .iter()
        .map(|(topic, schema, _)| w.add_channel(topic, schema).unwrap())
        .collect();
    for (k, t, data) in &m.messages {
        w.write_encoded_at(channels[*k], *t, |out| out.extend_from_slice(data))
            .unwrap();
    }
    w.finish().unwrap().into_inner().len()
}

/// The messages through the `mcap` crate's writer (zstd level 1, 1 MiB
/// chunks, one thread); the file's length.
fn write_crate(m: &Messages) -> usize {
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_level(1)
        .compression_threads(0)
        .chunk_size(Some(1 << 20))
        .create(Cursor::new(Vec::with_capacity(64 << 20)))
        .unwrap();
    let mut ids = Vec::new();
    for (topic, schema, enc) in &m.channels {
        let data = schemas::by_name(schema).unwrap();
        let s = w.add_schema(schema, "jsonschema", data).unwrap();
        ids.push(w.add_channel(s, topic, enc, &Default::default()).unwrap());
    }
    let mut seq = vec![0u32; ids.len()];
    for (k, t, data) in &m.messages {
        seq[*k] += 1;
        let header = mcap::records::MessageHeader {
            channel_id: ids[*k],
            sequence: seq[*k],
            log_time: *t,
            publish_time: *t,
        };
        w.write_to_known_channel(&header, data).unwrap();
    }
    w.finish().unwrap();
    w.into_inner().into_inner().len()
}

fn writers(c: &mut Criterion) {
    let m = paper_messages();
    let bytes: usize = m.messages.iter().map(|x| x.2.len()).sum();
    eprintln!(
        "paper run: {} messages, {bytes} bytes of message data; files: ours {} B (level 1), {} B (level -3), crate {} B",
        m.messages.len(),
        write_ours(&m, 1),
        write_ours(&m, -3),
        write_crate(&m)
    );
    let mut g = c.benchmark_group("writers");
    g.throughput(Throughput::Bytes(bytes as u64));
    g.bench_function("ours_level_1", |b| b.iter(|| write_ours(&m, 1)));
    g.bench_function("ours_level_-3", |b| b.iter(|| write_ours(&m, -3)));
    g.bench_function("mcap_crate_level_1", |b| b.iter(|| write_crate(&m)));
    g.finish();
}

fn bench(c: &mut Criterion) {
    let with_scene = Config::paper();
    let mut no_scene = Config::paper();
    no_scene.log.scene = false;
    let steps = simulate(&with_scene);
    let bytes_scene = record_bytes(&with_scene) as u64;
    let bytes_plain = record_bytes(&no_scene) as u64;
    eprintln!("paper log: {bytes_scene} bytes with scene channels, {bytes_plain} without");

    let mut g = c.benchmark_group("paper_run_steps");
    g.throughput(Throughput::Elements(steps));
    g.bench_function("simulate_only", |b| b.iter(|| simulate(&with_scene)));
    g.bench_function("record_no_scene", |b| b.iter(|| record_bytes(&no_scene)));
    g.bench_function("record_with_scene", |b| {
        b.iter(|| record_bytes(&with_scene))
    });
    // the file is removed between runs, outside the timing
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let fresh = || {
        let _ = std::fs::remove_file(&path);
    };
    g.bench_function("record_no_scene_to_file", |b| {
        b.iter_batched(
            fresh,
            |()| record_file(&no_scene, &path),
            BatchSize::PerIteration,
        )
    });
    g.bench_function("record_with_scene_to_file", |b| {
        b.iter_batched(
            fresh,
            |()| record_file(&with_scene, &path),
            BatchSize::PerIteration,
        )
    });
    g.finish();

    let mut g = c.benchmark_group("paper_run_bytes");
    g.throughput(Throughput::Bytes(bytes_plain));
    g.bench_function("record_no_scene_to_file", |b| {
        b.iter_batched(
            fresh,
            |()| record_file(&no_scene, &path),
            BatchSize::PerIteration,
        )
    });
    g.throughput(Throughput::Bytes(bytes_scene));
    g.bench_function("record_with_scene_to_file", |b| {
        b.iter_batched(
            fresh,
            |()| record_file(&with_scene, &path),
            BatchSize::PerIteration,
        )
    });
    g.finish();
}

/// The log's cost, paired: each round runs the physics alone and then each
/// recording variant, so that all of a round see the same load on a shared
/// machine. Prints, for each, its least time against the physics' least
/// (the two least disturbed by other work) and the median, least and
/// greatest ratio within a round.
fn paired() {
    let rounds: usize = std::env::var("BEDLOAD_BENCH_ROUNDS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(15);
    let sets: Vec<String> = std::env::var("BEDLOAD_BENCH_SET")
        .map(|s| s.split(',').map(str::to_string).collect())
        .unwrap_or_default();
    let with_scene = Config::build("paper", None, &sets).unwrap();
    let mut no_scene = with_scene.clone();
    no_scene.log.scene = false;
    let json = |c: &Config| {
        let mut c = c.clone();
        c.log.encoding = bedload::log::encoding::Encoding::Json;
        c
    };
    let (json_scene, json_plain) = (json(&with_scene), json(&no_scene));
    let dir = match std::env::var_os("BEDLOAD_BENCH_DIR") {
        Some(d) => tempfile::tempdir_in(d),
        None => tempfile::tempdir(),
    }
    .unwrap();
    let path = dir.path().join("run.mcap");
    let time = |f: &mut dyn FnMut()| {
        let t = Instant::now();
        f();
        t.elapsed().as_secs_f64()
    };
    type Variant<'a> = (&'a str, Box<dyn Fn() + 'a>);
    let variants: [Variant; 6] = [
        (
            "in memory, no scene",
            Box::new(|| {
                std::hint::black_box(record_bytes(&no_scene));
            }),
        ),
        (
            "in memory, with scene",
            Box::new(|| {
                std::hint::black_box(record_bytes(&with_scene));
            }),
        ),
        (
            "to a file, no scene",
            Box::new(|| {
                std::hint::black_box(record_file(&no_scene, &path));
            }),
        ),
        (
            "to a file, with scene",
            Box::new(|| {
                std::hint::black_box(record_file(&with_scene, &path));
            }),
        ),
        (
            "json, file, no scene",
            Box::new(|| {
                std::hint::black_box(record_file(&json_plain, &path));
            }),
        ),
        (
            "json, file, with scene",
            Box::new(|| {
                std::hint::black_box(record_file(&json_scene, &path));
            }),
        ),
    ];
    let mut sim = Vec::new();
    let mut ratios = vec![Vec::new(); variants.len()];
    let mut least = vec![f64::MAX; variants.len()];
    for round in 0..=rounds {
        let s = time(&mut || {
            std::hint::black_box(simulate(&with_scene));
        });
        for (k, (_, run)) in variants.iter().enumerate() {
            let _ = std::fs::remove_file(&path);
            let r = time(&mut || run());
            // round 0 warms up
            if round > 0 {
                ratios[k].push(r / s);
                least[k] = least[k].min(r);
            }
        }
        if round > 0 {
            sim.push(s);
        }
    }
    sim.sort_by(f64::total_cmp);
    eprintln!(
        "paired rounds: {rounds}; physics alone: median {:.1} ms, least {:.1} ms",
        sim[sim.len() / 2] * 1e3,
        sim[0] * 1e3
    );
    for (((name, _), mut r), least) in variants.iter().zip(ratios).zip(least) {
        r.sort_by(f64::total_cmp);
        eprintln!(
            "recorded {name:22}: least {:.1} ms = {:.2}x the least physics; per round, median {:.2}x \
             (least {:.2}x, greatest {:.2}x)",
            least * 1e3,
            least / sim[0],
            r[r.len() / 2],
            r[0],
            r[r.len() - 1]
        );
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).measurement_time(Duration::from_secs(8));
    targets = bench, writers
}

fn main() {
    let rounds = std::env::var("BEDLOAD_BENCH_ROUNDS").ok();
    if !std::env::args().any(|a| a == "--list") && rounds.as_deref() != Some("0") {
        paired();
    }
    if std::env::var_os("BEDLOAD_BENCH_PAIRED_ONLY").is_some() {
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
