//! Property tests over random states: particle collisions conserve momentum
//! to round-off, no two grains overlap by more than 1e-9 d after a step, and
//! no centre ever goes below the crest level d/2.

use bedload::plan::Plan;
use std::convert::Infallible;

use bedload::config::Config;
use bedload::physics::boundary::minimum_image;
use bedload::physics::grain::Kinematics;
use bedload::physics::observer::{Observer, ParticleContact};
use bedload::physics::step::Stepper;
use bedload::physics::system::{Grain, System};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_pcg::Pcg64;

const D: f64 = 0.004;

/// Keeps the collisions of a step.
#[derive(Default)]
struct Collisions(Vec<ParticleContact>);

impl Observer for Collisions {
    type Error = Infallible;
    fn particle_collision(&mut self, e: &ParticleContact) -> Result<(), Infallible> {
        self.0.push(*e);
        Ok(())
    }
}

/// Grains on a jittered grid of 1.2 d cells (so no initial overlap), 8
/// columns in a periodic length of 10 d, rows from 1.1 d up: crowded, so
/// that collisions, multiple events per step and pick-ups next to other
/// grains all happen.
fn system(cells: &[(f64, f64, f64, f64)]) -> System {
    crowd(cells, 0.0, 10.0 * D)
}

/// The crowd of [`system`] starting at `x = offset` in a periodic length
/// `length`.
fn crowd(cells: &[(f64, f64, f64, f64)], offset: f64, length: f64) -> System {
    let grains = cells
        .iter()
        .enumerate()
        .map(|(k, &(jx, jy, u, v))| {
            let (col, row) = ((k % 8) as f64, (k / 8) as f64);
            let x = offset + col * 1.25 * D + jx * D;
            Grain {
                id: k as u32,
                kin: Kinematics {
                    x,
                    y: 1.1 * D + row * 1.2 * D + jy * D,
                    u,
                    v,
                },
                xu: x,
                class: 0,
            }
        })
        .collect();
    System {
        step: 0,
        dt: 0.002,
        length,
        grains,
    }
}

fn cell() -> impl Strategy<Value = (f64, f64, f64, f64)> {
    (-0.09..0.09f64, -0.09..0.09f64, -1.0..2.0f64, -1.5..1.5f64)
}

fn check_after_step(sys: &System) -> Result<(), TestCaseError> {
    for (a, g) in sys.grains.iter().enumerate() {
        prop_assert!(
            g.kin.y >= 0.5 * D,
            "grain {} below the crests: y = {}",
            g.id,
            g.kin.y
        );
        prop_assert!(
            g.kin.x >= 0.0 && g.kin.x < sys.length,
            "x not wrapped: {}",
            g.kin.x
        );
        for h in &sys.grains[a + 1..] {
            let dx = minimum_image(g.kin.x - h.kin.x, sys.length);
            let dy = g.kin.y - h.kin.y;
            let dist = (dx * dx + dy * dy).sqrt();
            prop_assert!(
                dist >= D * (1.0 - 1e-9),
                "grains {} and {} overlap by {} d after step {}",
                g.id,
                h.id,
                1.0 - dist / D,
                sys.step
            );
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// A pair at contact, the upper grain tilted upstream and separating
    /// by `eps` along the normal, in the same flow: the faster flow higher
    /// up pushes it back in, so the straight segments close in although the
    /// velocities separate (a segment correction). Far downstream (500 m
    /// and 2 km: 100,000 grains at the paper's density reach 2.7 km) the
    /// closing left after a correction is below the round-off of a
    /// position difference there, and it was once corrected again forever
    /// until the event cap. No grain may reach the cap, and no overlap may
    /// be left.
    #[test]
    fn segment_correction_terminates_far_from_the_origin(
        offset in prop::sample::select(vec![0.05, 500.0, 2000.0]),
        tilt in 0.3..1.2f64,
        eps in 0.0..1e-4f64,
        u in 0.0..1.0f64,
        v in -0.2..0.2f64,
        height in 0.6..3.0f64,
        seed in any::<u64>(),
    ) {
        let cfg = Config::paper();
        let (p, flow) = (cfg.params(), cfg.flow());
        let (nx, ny) = (-tilt.sin(), tilt.cos());
        let (x0, y0) = (offset, height * D);
        let grain = |id, x, y, u, v| Grain { id, kin: Kinematics { x, y, u, v }, xu: x, class: 0 };
        let mut sys = System {
            step: 0,
            dt: cfg.time.dt,
            length: 700_000.0 * D,
            grains: vec![
                grain(0, x0, y0, u, v),
                grain(1, x0 + D * nx, y0 + D * ny, u + eps * nx, v + eps * ny),
            ],
        };
        let mut rng = Pcg64::seed_from_u64(seed);
        let report = Stepper::new()
            .step(&mut sys, &p, &flow, &mut rng, &mut ())
            .map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert!(!report.cap_hit, "event cap hit: {:?}", report);
        check_after_step(&sys)?;
    }

    #[test]
    fn collisions_conserve_momentum_and_leave_no_overlap(
        cells in prop::collection::vec(cell(), 2..24),
        seed in any::<u64>(),
    ) {
        let cfg = Config::paper();
        let (p, flow) = (cfg.params(), cfg.flow());
        let mut sys = system(&cells);
        let mut rng = Pcg64::seed_from_u64(seed);
        let mut stepper = Stepper::new();
        for _ in 0..20 {
            let mut obs = Collisions::default();
            stepper.step(&mut sys, &p, &flow, &mut rng, &mut obs).map_err(|e| TestCaseError::fail(e.to_string()))?;
            for c in &obs.0 {
                for k in 0..2 {
                    let before = c.vel_i_in[k] + c.vel_j_in[k];
                    let after = c.vel_i_out[k] + c.vel_j_out[k];
                    // round-off of a 2×2 product and two sums: a few ulps of
                    // the largest speed involved
                    let scale = [c.vel_i_in, c.vel_j_in, c.vel_i_out, c.vel_j_out]
                        .iter()
                        .map(|w| w[0].abs() + w[1].abs())
                        .sum::<f64>();
                    prop_assert!((before - after).abs() <= 8.0 * f64::EPSILON * scale,
                        "momentum component {} changed: {} -> {}", k, before, after);
                }
            }
            check_after_step(&sys)?;
        }
    }
}

/// MPT initial placement (MODEL.md §8.3): no overlap with another grain
/// (minimum image) or with the bed, for a small and a large N.
#[test]
fn initial_placement_has_no_overlaps() {
    use bedload::physics::bed::contact_envelope;
    use bedload::physics::stages::place_grains;
    let mut rng = Pcg64::seed_from_u64(9);
    // a pool of low, crowded states: heights 0.87 d to 3 d
    let pool: Vec<[f64; 3]> = (0..500)
        .map(|k| [0.87 * D + (k as f64 / 500.0) * 2.13 * D, 1.0, 0.0])
        .collect();
    for (n, spacings) in [(7u32, 47.0), (3000, 2000.0)] {
        let length = spacings * D;
        let grains = place_grains(n, length, D, &pool, &mut rng).unwrap();
        assert_eq!(grains.len(), n as usize);
        for (a, g) in grains.iter().enumerate() {
            assert!(
                g.kin.y >= contact_envelope(g.kin.x, D),
                "grain {a} inside the bed"
            );
            assert!(g.kin.x >= 0.0 && g.kin.x < length);
            for h in &grains[a + 1..] {
                let dx = minimum_image(g.kin.x - h.kin.x, length);
                let dy = g.kin.y - h.kin.y;
                assert!(
                    dx * dx + dy * dy >= D * D,
                    "grains {} and {} overlap",
                    g.id,
                    h.id
                );
            }
        }
    }
}
