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
//! The group `readers` weighs our record layer (`src/log/framing/parse.rs`,
//! through `LogReader`) against the `mcap` crate's readers on the recorded
//! paper log: every message, each reader decompressing every chunk and
//! checking its CRC (the crate with `prevalidate_chunk_crcs`, as ours
//! checks a chunk before yielding from it; its `MessageStream` checks as
//! each chunk ends), records bounded alike at `MAX_RECORD_BYTES`; then the
//! data channels alone (ours skips the chunks of viewer frames by the
//! message indexes after each chunk; the crate's `IndexedReader` skips by
//! the summary's chunk indexes, and checks no CRC). Before timing, it
//! prints what each reader makes of the log damaged three ways (a flipped
//! byte in a data chunk, that chunk's length field, a cut inside it) and
//! what `repair` recovers.
//!
//! The part `exchange` prices the bookkeeping of entrainment and deposition
//! (MODEL.md §15), physics only: in paired rounds, the MPT stage with
//! `bed.exchange = "rate"` against fixed-`N` runs of the same length and
//! MPT duration, with `N` the two whole numbers either side of the exchange
//! run's mean `N` (found by an untimed run), the fixed-`N` time taken
//! linearly between them at that mean. Clear water (`exchange` against
//! `paper`, started at `N = 22`) and coupled (`exchange-coupled` against
//! `coupled`, started at `N = 10`), `L = 0.188 m`; the SPT stage, the same
//! in both, is cut to 1 s. `BEDLOAD_BENCH_SET` applies here too (after
//! these settings). `BEDLOAD_BENCH_EXCHANGE_ONE` (`exchange`, or a fixed
//! `N`) runs only that one clear-water run, once, for an instruction count
//! (`valgrind --tool=callgrind`).
//!
//! The part `graded` prices graded sediment (MODEL.md §18), physics only:
//! in paired rounds, the `graded` preset's bimodal exchange run against the
//! one-class `exchange` run, both at `N ≈ 1,000`. An exchange run's `N` is
//! the bed's, proportional to its length, so each run's length is set from
//! its own grains per metre: an untimed calibration run (MPT 5 s from `N`
//! started at the rough density of the bimodal case, 270 per metre) gives
//! the mean `N` per metre, the length is `1,000` over it (one class: to a
//! whole number of bed spacings), and each run
//! starts at `N = 1,000` (`sizing.n_particles`; the graded run's length is
//! its bed row's target `L_t`); the length is then refined by the secant
//! rule on the mean `N` of untimed runs at the timed settings until that is
//! within 0.5 % of 1,000, so that both runs hold the same `N`. The MPT stage is 1 s, the SPT stage 1 s.
//! It prints each run's mean `N` (an untimed run at the timed settings),
//! the least times, their ratio and the ratio per grain-step. With
//! `BEDLOAD_BENCH_ONLY=graded BEDLOAD_BENCH_GRADED_ONE` (`graded` or
//! `one-class`) it runs that one
//! case once at its settings and prints them: the one-class case with
//! those settings (`BEDLOAD_BENCH_SET`) also runs on a build without
//! graded sediment (`BEDLOAD_BENCH_EXCHANGE_ONE=exchange`), so that two
//! builds can be timed on the same run.
//!
//! `BEDLOAD_BENCH_ONLY` (`paired`, `exchange`, `graded`, `paper_run`,
//! `writers` or `readers`) runs one part and skips the others' set-up.
//!
//! `cargo bench --bench record` (`-- writers` for that group alone);
//! `BEDLOAD_BENCH_ONLY=readers cargo bench --no-default-features --bench
//! record -- readers` (no analyser needed)

use bedload::plan::Plan;
use std::collections::{BTreeSet, HashSet};
use std::fs::File;
use std::hash::{DefaultHasher, Hash, Hasher};
use std::hint::black_box;
use std::io::{BufReader, Cursor, Read, Seek, SeekFrom};
use std::path::Path;
use std::time::{Duration, Instant};

use criterion::{criterion_group, BatchSize, Criterion, SamplingMode, Throughput};
use mcap::sans_io::indexed_reader::ReadOrder;
use mcap::sans_io::{
    IndexedReadEvent, IndexedReader, IndexedReaderOptions, LinearReadEvent, LinearReader,
    LinearReaderOptions, SummaryReadEvent, SummaryReader, SummaryReaderOptions,
};

use bedload::config::Config;
use bedload::log::reader::{Item, LogReader, MAX_RECORD_BYTES};
use bedload::log::repair::{repair, RepairOptions};
use bedload::log::schemas;
use bedload::log::topics::{classify, TopicKind};
use bedload::log::writer::{LogWriter, WriterOptions};
use bedload::physics::exchange::Exchange;
use bedload::physics::observer::Observer;
use bedload::physics::sequence::run_sequence;
use bedload::physics::sequence::{RunSink, StageSink};
use bedload::physics::stages::{Fluid, Sizing, StageOutcome};
use bedload::physics::system::System;
use bedload::record::record;
use bedload::stage::Stage;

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

/// Whether to run `group` (`paired`, or a criterion group): all of them
/// unless `BEDLOAD_BENCH_ONLY` names one (criterion's filter skips the
/// timing, not a group's set-up).
fn wanted(group: &str) -> bool {
    std::env::var("BEDLOAD_BENCH_ONLY").map_or(true, |g| g == group)
}

fn writers(c: &mut Criterion) {
    if !wanted("writers") {
        return;
    }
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
    if !wanted("paper_run") {
        return;
    }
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

/// Sums `N` over the MPT stage's steps (not its initial state): an untimed
/// run that finds an exchange run's mean `N`.
#[derive(Default)]
struct MeanN {
    sum: u64,
    steps: u64,
}

struct MeanNStage<'a> {
    acc: &'a mut MeanN,
    mpt: bool,
}

impl RunSink for MeanN {
    type Error = std::convert::Infallible;
    type Stage<'a> = MeanNStage<'a>;
    fn open_stage(
        &mut self,
        stage: Stage,
        _: &System,
        _: &Fluid,
        _: Option<&Exchange>,
        _: u64,
    ) -> Result<MeanNStage<'_>, Self::Error> {
        Ok(MeanNStage {
            acc: self,
            mpt: stage == Stage::Mpt,
        })
    }
    fn sized(&mut self, _: &Sizing) -> Result<(), Self::Error> {
        Ok(())
    }
}

impl Observer for MeanNStage<'_> {
    type Error = std::convert::Infallible;
    fn state(&mut self, sys: &System, _: u32) -> Result<(), Self::Error> {
        if self.mpt && sys.step > 0 {
            self.acc.sum += sys.grains.len() as u64;
            self.acc.steps += 1;
        }
        Ok(())
    }
}

impl StageSink for MeanNStage<'_> {
    fn finish(self, _: &StageOutcome, _: &System) -> Result<(), Self::Error> {
        Ok(())
    }
}

/// The exchange run's mean `N` over its MPT steps.
fn mean_n(cfg: &Config) -> f64 {
    let mut acc = MeanN::default();
    run_sequence(&cfg.run_plan(), &mut acc).unwrap();
    acc.sum as f64 / acc.steps as f64
}

/// What the bookkeeping of §15 costs, paired: each round runs the exchange
/// run and the two fixed-`N` runs around its mean `N` in turn; the
/// fixed-`N` time at the mean is the line between the two. Prints the
/// least times, their ratio, and the median and spread of the per-round
/// ratios.
fn exchange_cost() {
    let rounds: usize = std::env::var("BEDLOAD_BENCH_ROUNDS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(15);
    let user: Vec<String> = std::env::var("BEDLOAD_BENCH_SET")
        .map(|s| s.split(',').map(str::to_string).collect())
        .unwrap_or_default();
    let time = |cfg: &Config| {
        let t = Instant::now();
        black_box(simulate(cfg));
        t.elapsed().as_secs_f64()
    };
    // one run only, for an instruction count (callgrind): `exchange` (the
    // clear-water exchange run) or a fixed N
    if let Ok(one) = std::env::var("BEDLOAD_BENCH_EXCHANGE_ONE") {
        let mut s = vec!["spt.duration=1".to_string(), "sizing.length=0.188".into()];
        let preset = if one == "exchange" {
            s.push("sizing.n_particles=22".into());
            "exchange"
        } else {
            s.push(format!("sizing.n_particles={one}"));
            "paper"
        };
        s.extend(user.iter().cloned());
        let cfg = Config::build(preset, None, &s).unwrap();
        eprintln!("one run: {preset}, {s:?}: {:.1} ms", time(&cfg) * 1e3);
        return;
    }
    for (name, exchange, fixed, n0) in [
        ("clear water", "exchange", "paper", 22),
        ("coupled", "exchange-coupled", "coupled", 10),
    ] {
        let sets = |n: u32| {
            let mut s = vec![
                "spt.duration=1".to_string(),
                "sizing.length=0.188".into(),
                format!("sizing.n_particles={n}"),
            ];
            s.extend(user.iter().cloned());
            s
        };
        let ex = Config::build(exchange, None, &sets(n0)).unwrap();
        let m = mean_n(&ex);
        let lo = (m.floor() as u32).max(2);
        let w = m - f64::from(lo);
        let fix_lo = Config::build(fixed, None, &sets(lo)).unwrap();
        let fix_hi = Config::build(fixed, None, &sets(lo + 1)).unwrap();
        let (mut least, mut ratios) = ([f64::MAX; 3], Vec::new());
        for round in 0..=rounds {
            let t = [time(&ex), time(&fix_lo), time(&fix_hi)];
            // round 0 warms up
            if round > 0 {
                for (l, t) in least.iter_mut().zip(t) {
                    *l = l.min(t);
                }
                ratios.push(t[0] / (t[1] + w * (t[2] - t[1])));
            }
        }
        ratios.sort_by(f64::total_cmp);
        let at_mean = least[1] + w * (least[2] - least[1]);
        eprintln!(
            "exchange cost, {name}: {rounds} paired rounds, MPT {} s in L = {} m; mean N {m:.2}; \
             least: exchange {:.1} ms, fixed N = {lo} {:.1} ms, N = {} {:.1} ms, at the mean {:.1} ms; \
             exchange / fixed at the mean N: least {:.3}x, per round median {:.3}x (least {:.3}x, greatest {:.3}x)",
            ex.mpt.duration,
            ex.sizing.length.unwrap_or(f64::NAN),
            least[0] * 1e3,
            least[1] * 1e3,
            lo + 1,
            least[2] * 1e3,
            at_mean * 1e3,
            least[0] / at_mean,
            ratios[ratios.len() / 2],
            ratios[0],
            ratios[ratios.len() - 1]
        );
    }
}

/// The target number of grains of the graded cost's runs.
const GRADED_N: f64 = 1000.0;

/// The settings of one run of the graded cost: SPT 1 s, MPT `mpt` s, `N`
/// started at `n`, length `length` m, then the user's.
fn graded_sets(n: u32, length: f64, mpt: f64, user: &[String]) -> Vec<String> {
    let mut s = vec![
        "spt.duration=1".to_string(),
        format!("mpt.duration={mpt}"),
        format!("sizing.length={length}"),
        format!("sizing.n_particles={n}"),
    ];
    s.extend(user.iter().cloned());
    s
}

/// The length (m) at which `preset`'s exchange run holds about
/// [`GRADED_N`] grains: first from its mean `N` per metre in an untimed
/// 5-s run of few grains, then by the secant rule on the mean `N` of
/// untimed runs at the timed settings (an exchange run started at
/// `N = 1,000` relaxes towards the bed's own `N` within its first second,
/// so its mean is not proportional to the length), until it is within
/// 0.5 % of the target.
fn length_for_graded_n(preset: &str, user: &[String]) -> f64 {
    let probe = 0.5;
    let cfg = Config::build(preset, None, &graded_sets(135, probe, 5.0, user)).unwrap();
    let d = cfg.particle.diameter;
    let one_class = cfg.class_count() == 1;
    // one class: a whole number of bed spacings (the realised length of a
    // graded run is its bed row's, near the target)
    let spaced = |length: f64| {
        if one_class {
            (length / d).round() * d
        } else {
            length
        }
    };
    let timed_mean = |length: f64| {
        let sets = graded_sets(GRADED_N as u32, length, 1.0, user);
        mean_n(&Config::build(preset, None, &sets).unwrap())
    };
    let mut a = spaced(GRADED_N * probe / mean_n(&cfg));
    let mut n_a = timed_mean(a);
    let mut b = spaced(a * GRADED_N / n_a);
    for _ in 0..6 {
        let n_b = timed_mean(b);
        if (n_b - GRADED_N).abs() < 0.005 * GRADED_N || n_b == n_a {
            break;
        }
        let next = spaced(b + (GRADED_N - n_b) * (b - a) / (n_b - n_a));
        (a, n_a, b) = (b, n_b, next);
    }
    b
}

/// What graded sediment costs, paired: the bimodal exchange run against
/// the one-class exchange run, both at `N ≈ 1,000` (module doc).
fn graded_cost() {
    let rounds: usize = std::env::var("BEDLOAD_BENCH_ROUNDS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(15);
    let user: Vec<String> = std::env::var("BEDLOAD_BENCH_SET")
        .map(|s| s.split(',').map(str::to_string).collect())
        .unwrap_or_default();
    let time = |cfg: &Config| {
        let t = Instant::now();
        black_box(simulate(cfg));
        t.elapsed().as_secs_f64()
    };
    let n = GRADED_N as u32;
    let cases = [("graded", "graded"), ("one-class", "exchange")];
    let mut cfgs = Vec::new();
    for (name, preset) in cases {
        let length = length_for_graded_n(preset, &user);
        let sets = graded_sets(n, length, 1.0, &user);
        cfgs.push((name, preset, sets));
    }
    if let Ok(one) = std::env::var("BEDLOAD_BENCH_GRADED_ONE") {
        let Some((name, preset, sets)) = cfgs.iter().find(|c| c.0 == one) else {
            eprintln!("BEDLOAD_BENCH_GRADED_ONE: `graded` or `one-class`, not {one:?}");
            return;
        };
        let cfg = Config::build(preset, None, sets).unwrap();
        eprintln!(
            "one run: {name} (preset {preset}), --set {}: {:.1} ms",
            sets.join(" --set "),
            time(&cfg) * 1e3
        );
        return;
    }
    let built: Vec<Config> = cfgs
        .iter()
        .map(|(_, preset, sets)| Config::build(preset, None, sets).unwrap())
        .collect();
    let means: Vec<f64> = built.iter().map(mean_n).collect();
    let (mut least, mut ratios) = ([f64::MAX; 2], Vec::new());
    for round in 0..=rounds {
        let t = [time(&built[0]), time(&built[1])];
        // round 0 warms up
        if round > 0 {
            least[0] = least[0].min(t[0]);
            least[1] = least[1].min(t[1]);
            ratios.push(t[0] / t[1]);
        }
    }
    ratios.sort_by(f64::total_cmp);
    let per_grain = (least[0] / means[0]) / (least[1] / means[1]);
    eprintln!(
        "graded cost: {rounds} paired rounds, MPT {} s; graded (bimodal, L_t = {} m) mean N {:.1}, \
         one-class exchange (L = {} m) mean N {:.1}; least: graded {:.1} ms, one-class {:.1} ms; \
         graded / one-class: least {:.3}x, per grain-step {:.3}x, per round median {:.3}x \
         (least {:.3}x, greatest {:.3}x)",
        built[0].mpt.duration,
        built[0].sizing.length.unwrap_or(f64::NAN),
        means[0],
        built[1].sizing.length.unwrap_or(f64::NAN),
        means[1],
        least[0] * 1e3,
        least[1] * 1e3,
        least[0] / least[1],
        per_grain,
        ratios[ratios.len() / 2],
        ratios[0],
        ratios[ratios.len() - 1]
    );
}

/// The bound on every record and chunk, ours and the crate's alike.
const LIMIT: usize = MAX_RECORD_BYTES as usize;

/// How a reader ended: `Ok` with how, or `Err` with its error.
type Ended = Result<String, String>;

/// What a reader hands each message to: channel id, log time, data.
type OnMessage<'a> = dyn FnMut(u16, u64, &[u8]) + 'a;

/// One reader over a given file.
type Run<'a> = Box<dyn Fn(&mut OnMessage) -> Ended + 'a>;

/// Our reader: every message (`skip_scene`: but those of chunks of viewer
/// frames) to `f` (channel id, log time, data).
fn read_ours(path: &Path, skip_scene: bool, mut f: impl FnMut(u16, u64, &[u8])) -> Ended {
    let mut r = LogReader::open(path).map_err(|e| e.to_string())?;
    r.skip_scene_chunks(skip_scene);
    loop {
        match r.next_item() {
            Ok(Some(Item::Message(m))) => f(m.channel.id, m.log_time, m.data),
            Ok(Some(Item::Metadata(_))) => {}
            Ok(None) => break,
            Err(e) => return Err(e.to_string()),
        }
    }
    Ok(match r.truncation() {
        Some(t) => t.describe(),
        None => "end of the data section".into(),
    })
}

/// The crate's streaming message reader (`mcap::io::MessageReader`): each
/// chunk decompressed and CRC-checked before its messages are yielded.
fn read_crate_messages(path: &Path, mut f: impl FnMut(u16, u64, &[u8])) -> Ended {
    let file = BufReader::with_capacity(64 << 10, File::open(path).map_err(|e| e.to_string())?);
    let opts = LinearReaderOptions::default()
        .with_prevalidate_chunk_crcs(true)
        .with_record_length_limit(LIMIT);
    for m in mcap::io::MessageReader::new_with_options(file, opts) {
        let m = m.map_err(|e| e.to_string())?;
        f(m.channel.id, m.log_time, &m.data);
    }
    Ok("end".into())
}

/// The crate's sans-io `LinearReader`, records parsed by `mcap::parse_record`
/// (no channel bookkeeping, no copy of the message data).
fn read_crate_records(path: &Path, mut f: impl FnMut(u16, u64, &[u8])) -> Ended {
    let mut file = BufReader::with_capacity(64 << 10, File::open(path).map_err(|e| e.to_string())?);
    let mut r = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(LIMIT),
    );
    while let Some(ev) = r.next_event() {
        match ev.map_err(|e| e.to_string())? {
            LinearReadEvent::ReadRequest(n) => {
                let got = file.read(r.insert(n)).map_err(|e| e.to_string())?;
                r.notify_read(got);
            }
            LinearReadEvent::Record { opcode, data } => {
                if let mcap::records::Record::Message { header, data } =
                    mcap::parse_record(opcode, data).map_err(|e| e.to_string())?
                {
                    f(header.channel_id, header.log_time, &data);
                }
            }
        }
    }
    Ok("end".into())
}

/// The crate's in-memory `MessageStream` (what our tests use), the file
/// read whole first, chunk CRCs checked (as each chunk ends).
fn read_crate_stream(path: &Path, mut f: impl FnMut(u16, u64, &[u8])) -> Ended {
    let bytes = std::fs::read(path).map_err(|e| e.to_string())?;
    let stream = mcap::MessageStream::new_with_options(
        &bytes,
        mcap::read::Options::ValidateChunkCrcs.into(),
    )
    .map_err(|e| e.to_string())?;
    for m in stream {
        let m = m.map_err(|e| e.to_string())?;
        f(m.channel.id, m.log_time, &m.data);
    }
    Ok("end".into())
}

/// The crate's `IndexedReader` in file order over the summary's chunk
/// indexes, only the chunks that hold `topics` (all chunks if `None`);
/// it checks no chunk CRC (the chunk header is not read).
fn read_crate_indexed(
    path: &Path,
    topics: Option<&BTreeSet<String>>,
    mut f: impl FnMut(u16, u64, &[u8]),
) -> Ended {
    let s = |e: &dyn std::fmt::Display| e.to_string();
    let mut file = File::open(path).map_err(|e| s(&e))?;
    let len = file.metadata().map_err(|e| s(&e))?.len();
    let mut sr = SummaryReader::new_with_options(
        SummaryReaderOptions::default()
            .with_file_size(len)
            .with_record_length_limit(LIMIT),
    );
    while let Some(ev) = sr.next_event() {
        match ev.map_err(|e| s(&e))? {
            SummaryReadEvent::ReadRequest(n) => {
                let got = file.read(sr.insert(n)).map_err(|e| s(&e))?;
                sr.notify_read(got);
            }
            SummaryReadEvent::SeekRequest(to) => {
                sr.notify_seeked(file.seek(to).map_err(|e| s(&e))?)
            }
        }
    }
    let summary = sr.finish().ok_or("no summary")?;
    let mut o = IndexedReaderOptions::new()
        .with_order(ReadOrder::File)
        .with_record_length_limit(LIMIT);
    if let Some(t) = topics {
        o = o.include_topics(t.iter().cloned());
    }
    let mut r = IndexedReader::new_with_options(&summary, o).map_err(|e| s(&e))?;
    let mut buf = Vec::new();
    while let Some(ev) = r.next_event() {
        let (offset, length) = match ev.map_err(|e| s(&e))? {
            IndexedReadEvent::Message { header, data } => {
                f(header.channel_id, header.log_time, data);
                continue;
            }
            IndexedReadEvent::ReadChunkRequest { offset, length } => (offset, length),
        };
        file.seek(SeekFrom::Start(offset)).map_err(|e| s(&e))?;
        buf.resize(length, 0);
        file.read_exact(&mut buf).map_err(|e| s(&e))?;
        r.insert_chunk_record_data(offset, &buf)
            .map_err(|e| s(&e))?;
    }
    Ok("end".into())
}

fn message_key(ch: u16, t: u64, data: &[u8]) -> u64 {
    let mut h = DefaultHasher::new();
    (ch, t, data).hash(&mut h);
    h.finish()
}

/// What each reader makes of the paper log damaged three ways, and what
/// `repair` recovers; printed before the timings.
fn damage_report(path: &Path, dir: &Path) {
    let good = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&good).unwrap().unwrap();
    let mut originals = HashSet::new();
    read_ours(path, false, |c, t, d| {
        originals.insert(message_key(c, t, d));
    })
    .unwrap();
    let total = originals.len();
    let scene: BTreeSet<u16> = summary
        .channels
        .values()
        .filter(|c| classify(&c.topic).1 == TopicKind::Scene)
        .map(|c| c.id)
        .collect();
    let data_chunks: Vec<_> = summary
        .chunk_indexes
        .iter()
        .filter(|c| c.message_index_offsets.keys().all(|id| !scene.contains(id)))
        .collect();
    let c = data_chunks[data_chunks.len() / 2];
    let in_chunk: usize = summary
        .read_message_indexes(&good, c)
        .unwrap()
        .values()
        .map(Vec::len)
        .sum();
    eprintln!(
        "readers: paper log {} bytes, {} chunks ({} of data), {total} messages; damaged chunk at byte {} ({} bytes, {in_chunk} messages)",
        good.len(),
        summary.chunk_indexes.len(),
        data_chunks.len(),
        c.chunk_start_offset,
        c.chunk_length
    );
    let mut flipped = good.clone();
    let at = (c.chunk_start_offset + c.chunk_length - c.compressed_size / 2) as usize;
    flipped[at] ^= 0x5A;
    let mut bad_len = good.clone();
    let l = c.chunk_start_offset as usize + 1;
    bad_len[l..l + 8].copy_from_slice(&(3 * good.len() as u64).to_le_bytes());
    let cut = (c.chunk_start_offset + c.chunk_length / 2) as usize;
    let cases = [
        (format!("byte {at} flipped"), flipped),
        (
            format!("length field of the chunk set to {}", 3 * good.len()),
            bad_len,
        ),
        (format!("cut at byte {cut}"), good[..cut].to_vec()),
    ];
    let topics_all: Option<&BTreeSet<String>> = None;
    for (what, bytes) in &cases {
        let p = dir.join("damaged.mcap");
        std::fs::write(&p, bytes).unwrap();
        eprintln!("readers: damage: {what}");
        let p = p.as_path();
        let readers: [(&str, Run); 4] = [
            ("ours (LogReader)", Box::new(|f| read_ours(p, false, f))),
            (
                "crate io::MessageReader",
                Box::new(|f| read_crate_messages(p, f)),
            ),
            ("crate MessageStream", Box::new(|f| read_crate_stream(p, f))),
            (
                "crate IndexedReader",
                Box::new(|f| read_crate_indexed(p, topics_all, f)),
            ),
        ];
        for (name, read) in &readers {
            let (mut same, mut wrong) = (0u64, 0u64);
            let end = read(&mut |ch, t, d| {
                if originals.contains(&message_key(ch, t, d)) {
                    same += 1;
                } else {
                    wrong += 1;
                }
            });
            let end = match end {
                Ok(how) => format!("ends: {how}"),
                Err(e) => format!("error: {e}"),
            };
            eprintln!("readers:   {name}: {same} messages intact, {wrong} altered; {end}");
        }
        let out = dir.join("repaired.mcap");
        match repair(p, &out, &RepairOptions { force: true }) {
            Ok(rep) => {
                let lost: Vec<String> = rep
                    .lost
                    .iter()
                    .map(|l| format!("{} bytes at byte {} ({})", l.len, l.offset, l.why))
                    .collect();
                eprintln!(
                    "readers:   repair: {} of {total} messages recovered; lost {}",
                    rep.messages,
                    lost.join("; ")
                );
            }
            Err(e) => eprintln!("readers:   repair: error: {e}"),
        }
    }
}

fn readers(c: &mut Criterion) {
    if !wanted("readers") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("paper.mcap");
    record_file(&Config::paper(), &path);
    let path = path.as_path();
    damage_report(path, dir.path());

    // Everyone reads the same messages.
    let count = |r: &dyn Fn(&mut OnMessage) -> Ended| {
        let (mut n, mut bytes) = (0u64, 0u64);
        r(&mut |_, _, d| {
            n += 1;
            bytes += d.len() as u64;
        })
        .unwrap();
        (n, bytes)
    };
    let all = count(&|f| read_ours(path, false, f));
    assert_eq!(count(&|f| read_crate_messages(path, f)), all);
    assert_eq!(count(&|f| read_crate_records(path, f)), all);
    assert_eq!(count(&|f| read_crate_stream(path, f)), all);
    let topics: BTreeSet<String> = {
        let b = std::fs::read(path).unwrap();
        let s = mcap::Summary::read(&b).unwrap().unwrap();
        s.channels
            .values()
            .filter(|c| classify(&c.topic).1 != TopicKind::Scene)
            .map(|c| c.topic.clone())
            .collect()
    };
    let data = count(&|f| read_ours(path, true, f));
    assert_eq!(count(&|f| read_crate_indexed(path, Some(&topics), f)), data);
    eprintln!(
        "readers: all channels {} messages ({} bytes of data); data channels {} ({} bytes)",
        all.0, all.1, data.0, data.1
    );

    let mut g = c.benchmark_group("readers");
    g.sample_size(10)
        .sampling_mode(SamplingMode::Flat)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    let runs: [(u64, &str, Run); 6] = [
        (
            all.0,
            "all: ours (LogReader)",
            Box::new(|f| read_ours(path, false, f)),
        ),
        (
            all.0,
            "all: crate io::MessageReader",
            Box::new(|f| read_crate_messages(path, f)),
        ),
        (
            all.0,
            "all: crate sans_io LinearReader + parse_record",
            Box::new(|f| read_crate_records(path, f)),
        ),
        (
            all.0,
            "all: crate MessageStream (file read whole)",
            Box::new(|f| read_crate_stream(path, f)),
        ),
        (
            data.0,
            "data: ours (scene chunks skipped)",
            Box::new(|f| read_ours(path, true, f)),
        ),
        (
            data.0,
            "data: crate IndexedReader (data topics, no CRC)",
            Box::new(|f| read_crate_indexed(path, Some(&topics), f)),
        ),
    ];
    for (n, name, run) in &runs {
        g.throughput(Throughput::Elements(*n));
        g.bench_function(*name, |b| {
            b.iter(|| {
                let mut acc = 0u64;
                run(&mut |_, t, d| acc = acc.wrapping_add(t ^ d.len() as u64)).unwrap();
                black_box(acc)
            })
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).measurement_time(Duration::from_secs(8));
    targets = bench, writers, readers
}

fn main() {
    let rounds = std::env::var("BEDLOAD_BENCH_ROUNDS").ok();
    if !std::env::args().any(|a| a == "--list")
        && rounds.as_deref() != Some("0")
        && wanted("paired")
    {
        paired();
    }
    if !std::env::args().any(|a| a == "--list")
        && rounds.as_deref() != Some("0")
        && wanted("exchange")
    {
        exchange_cost();
    }
    if !std::env::args().any(|a| a == "--list")
        && rounds.as_deref() != Some("0")
        && wanted("graded")
    {
        graded_cost();
    }
    if std::env::var_os("BEDLOAD_BENCH_PAIRED_ONLY").is_some() {
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
