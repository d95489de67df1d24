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
//! of the paired rounds; `BEDLOAD_BENCH_PAIRED_ONLY=1` skips criterion.
//!
//! `cargo bench --bench record`

use std::io::Cursor;
use std::path::Path;
use std::time::{Duration, Instant};

use criterion::{criterion_group, BatchSize, Criterion, Throughput};

use bedload::config::Config;
use bedload::log::writer::LogWriter;
use bedload::record::{record, simulate_only};

/// SPT, sizing and MPT with no observer: the simulation alone.
fn simulate(cfg: &Config) -> u64 {
    simulate_only(cfg).unwrap()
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
    targets = bench
}

fn main() {
    if !std::env::args().any(|a| a == "--list") {
        paired();
    }
    if std::env::var_os("BEDLOAD_BENCH_PAIRED_ONLY").is_some() {
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
