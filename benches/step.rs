//! The stepping kernel alone (no log): particle-steps per second at the
//! paper's N (7 grains in L = 0.188 m) and at 1,000, 10,000 and 100,000
//! grains in proportionally longer control volumes (the paper's density;
//! 100,000 grains span 2.7 km).
//!
//! `cargo bench --bench step`

use bedload::plan::Plan;
use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use rand::SeedableRng;
use rand_pcg::Pcg64;

use bedload::config::Config;
use bedload::physics::step::Stepper;
use bedload::physics::system::System;

/// An MPT system of `n` grains at the paper's density, spun up for 1 s.
fn spun_up(n: u32) -> (System, Pcg64) {
    let cfg = Config::paper();
    let (plan, flow) = (cfg.run_plan(), cfg.flow());
    let p = &plan.params;
    let mut rng = Pcg64::seed_from_u64(1);
    // paper: 7 grains in 47 d
    let n_bed = ((f64::from(n) * 47.0 / 7.0).round()).max(2.0);
    let length = n_bed * p.diameter();
    let mut sys = plan.placed_system(20.0, n, length, &mut rng).unwrap();
    let mut stepper = Stepper::new();
    for _ in 0..500 {
        stepper.step(&mut sys, p, &flow, &mut rng, &mut ()).unwrap();
    }
    (sys, rng)
}

fn kernel(c: &mut Criterion) {
    let cfg = Config::paper();
    let (p, flow) = (cfg.params(), cfg.flow());
    let mut group = c.benchmark_group("step");
    for (n, steps) in [(7u32, 20_000u64), (1_000, 200), (10_000, 20), (100_000, 2)] {
        let (sys, rng) = spun_up(n);
        group.throughput(Throughput::Elements(u64::from(n) * steps));
        group.bench_function(format!("particle_steps/N={n}"), |b| {
            b.iter_batched_ref(
                || (sys.clone(), rng.clone(), Stepper::new()),
                |(sys, rng, stepper)| {
                    for _ in 0..steps {
                        stepper.step(sys, &p, &flow, rng, &mut ()).unwrap();
                    }
                },
                BatchSize::LargeInput,
            );
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = kernel
}
criterion_main!(benches);
