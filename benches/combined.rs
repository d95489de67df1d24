//! The cost of the combined model (MODEL.md §12–§13) and of the near-bed
//! options (§17).
//!
//! First, paired rounds of the whole run, physics alone (no log), in the
//! variants `paper`, `coupled`, `turbulent`, `combined` and the paper case
//! with §17's options, `lift` (`flow.lift = "wiberg-smith"`), `roughness`
//! (`flow.roughness = "transitional"`) and `lift+rough` (both), at two sizes:
//! the paper's sized N = 7, and N = 1,000 (`--particles 1000`, so the
//! sizing gives the length at the paper's density; MPT 10 s instead of
//! 100 s to keep a round short). Each variant's least time against the
//! paper's least time at the same size, and the median ratio within a
//! round (`BEDLOAD_BENCH_ROUNDS`: 60 at N = 7, 30 at N = 1,000, about
//! four minutes in all with the criterion part: with fewer, a shared host's changes of speed
//! within the rounds move the ratios by tenths;
//! `BEDLOAD_BENCH_SIZES="7"` runs one size; `BEDLOAD_BENCH_ONLY=coupled`
//! runs that variant alone, for a profiler, and its ratios are then
//! meaningless; `BEDLOAD_BENCH_SET="flow.fluid_every=25"` sets config keys
//! of the three model variants). Then criterion: one column update (the
//! tridiagonal solve of §12) at 302, 3,020 and 30,200 cells (20, 200 and
//! 2,000 cells per d), to show it is O(cells).
//!
//! `cargo bench --bench combined`

use bedload::plan::Plan;
use std::time::{Duration, Instant};

use criterion::{criterion_group, Criterion, Throughput};

use bedload::config::Config;
use bedload::physics::column::Column;
use bedload::physics::sequence::run_sequence;

fn paired(particles: u32) {
    let default_rounds = if particles == 7 { 60 } else { 30 };
    let rounds: usize = std::env::var("BEDLOAD_BENCH_ROUNDS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(default_rounds);
    // (name, preset, §17's options set on it)
    let variants: [(&str, &str, &[&str]); 7] = [
        ("paper", "paper", &[]),
        ("coupled", "coupled", &[]),
        ("turbulent", "turbulent", &[]),
        ("combined", "combined", &[]),
        ("lift", "paper", &["flow.lift=wiberg-smith"]),
        ("roughness", "paper", &["flow.roughness=transitional"]),
        (
            "lift+rough",
            "paper",
            &["flow.lift=wiberg-smith", "flow.roughness=transitional"],
        ),
    ];
    let names: Vec<&str> = variants.iter().map(|v| v.0).collect();
    let n_var = variants.len();
    // BEDLOAD_BENCH_ONLY=coupled runs that variant alone (for a profiler)
    let only = std::env::var("BEDLOAD_BENCH_ONLY").ok();
    // BEDLOAD_BENCH_SET="flow.fluid_every=25 flow.cells_per_d=10" applies
    // `--set` overrides to the three model variants (not to the paper run),
    // to price other choices of MODEL.md §12's update
    let set: Vec<String> = std::env::var("BEDLOAD_BENCH_SET")
        .map(|s| s.split_whitespace().map(str::to_string).collect())
        .unwrap_or_default();
    if !set.is_empty() {
        eprintln!("model variants with {}", set.join(" "));
    }
    // the paper's own sizing gives N = 7; other sizes as `--particles N`
    let size: Vec<String> = if particles == 7 {
        Vec::new()
    } else {
        vec![
            format!("sizing.n_particles={particles}"),
            "mpt.duration=10".to_string(),
        ]
    };
    let cfgs: Vec<Config> = variants
        .iter()
        .map(|(n, preset, options)| {
            let mut extra = size.clone();
            extra.extend(options.iter().map(|o| o.to_string()));
            if *n != "paper" {
                extra.extend(set.iter().cloned());
            }
            Config::build(preset, None, &extra).unwrap()
        })
        .collect();
    let mut least = vec![f64::MAX; n_var];
    let mut ratios: Vec<Vec<f64>> = vec![Vec::new(); n_var];
    for round in 0..=rounds {
        let mut t = vec![0.0; n_var];
        for (k, c) in cfgs.iter().enumerate() {
            if only.as_deref().is_some_and(|o| o != names[k]) {
                continue;
            }
            let start = Instant::now();
            // the run sequence users run, with the null sink
            std::hint::black_box(run_sequence(&c.run_plan(), &mut ()).unwrap());
            t[k] = start.elapsed().as_secs_f64();
        }
        if round == 0 {
            continue; // warm-up
        }
        for k in 0..n_var {
            least[k] = least[k].min(t[k]);
            ratios[k].push(t[k] / t[0]);
        }
    }
    for k in 0..n_var {
        ratios[k].sort_by(f64::total_cmp);
        eprintln!(
            "physics alone, N = {particles}, {:10}: least {:.1} ms = {:.2}x the paper's least; per round median {:.2}x ({rounds} rounds)",
            names[k],
            least[k] * 1e3,
            least[k] / least[0],
            ratios[k][ratios[k].len() / 2]
        );
    }
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("column_update");
    for cells_per_d in [20.0, 200.0, 2000.0] {
        let mut cfg = Config::preset("coupled").unwrap();
        cfg.flow.cells_per_d = cells_per_d;
        let grid = cfg.column_grid();
        let mut col = Column::new(grid);
        // a source like the grains' near the bed
        let source: Vec<f64> = (0..grid.n)
            .map(|j| if grid.centre(j) < 0.02 { 0.05 } else { 0.0 })
            .collect();
        g.throughput(Throughput::Elements(grid.n as u64));
        g.bench_function(format!("cells={}", grid.n), |b| {
            b.iter(|| std::hint::black_box(col.update(&source, 0.01)))
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(Duration::from_secs(3));
    targets = bench
}

fn main() {
    if !std::env::args().any(|a| a == "--list")
        && std::env::var_os("BEDLOAD_BENCH_NO_PAIRED").is_none()
    {
        let sizes = std::env::var("BEDLOAD_BENCH_SIZES").unwrap_or_else(|_| "7 1000".into());
        for n in sizes.split_whitespace() {
            paired(
                n.parse()
                    .expect("BEDLOAD_BENCH_SIZES: whole numbers of grains"),
            );
        }
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
