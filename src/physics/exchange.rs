//! Entrainment and deposition (MODEL.md §15): with `bed.exchange = "rate"`
//! the bed sets the number of grains of the MPT stage. A grain whose bed
//! contact ends in a stop is deposited at the contact instant (the stepper,
//! `Stepper::deposit_stops`); at the end of every step the deposited grains
//! leave and grains are entrained from the bed at Nakagawa & Tsujimoto's
//! pick-up rate (`formulas::PickupRate`).

use rand::{Rng, RngExt};

use super::boundary::minimum_image;
use super::grain::Kinematics;
use super::observer::{ExchangeStep, Observer, PickupEvent};
use super::params::Params;
use super::system::{Grain, System};
use super::turbulence::Langevin;
use crate::formulas::PickupRate;

/// The option's settings (`[exchange]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExchangePlan {
    /// The pick-up rate's coefficients.
    pub rate: PickupRate,
    /// The cap on `N` (`exchange.max_particles`; `None`: `4·n_b`).
    pub max_particles: Option<u32>,
    /// Hiding of a graded bed's per-class pick-up (`sediment.hiding =
    /// "egiazaroff"`, MODEL.md §18c); without a graded bed, no effect.
    pub hiding: bool,
}

/// The cap is below the number of grains the stage starts with.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("exchange.max_particles = {cap} is below the {n} grains the MPT stage starts with: raise it (default 4·n_b = {default})")]
pub struct CapError {
    /// The cap.
    pub cap: u32,
    /// Initial `N`.
    pub n: usize,
    /// `4·n_b`.
    pub default: u32,
}

/// Totals of a stage.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ExchangeTotals {
    /// Grains deposited.
    pub deposited: u64,
    /// Grains entrained.
    pub entrained: u64,
    /// Candidates blocked.
    pub blocked: u64,
    /// Candidates capped.
    pub capped: u64,
    /// Steps in which a candidate was capped.
    pub cap_steps: u64,
}

/// The exchange of one MPT stage.
#[derive(Debug, Clone)]
pub struct Exchange {
    rate: PickupRate,
    /// The grains' parameters (diameter, `s`, `g`, the §7 velocity).
    params: Params,
    /// `N` may not exceed this.
    pub max_particles: u32,
    /// Bed spheres `n_b` of the control volume.
    pub n_bed: u32,
    /// The next unused id.
    next_id: u32,
    /// Totals so far.
    pub totals: ExchangeTotals,
    keep: Vec<bool>,
    /// The per-class pick-up of a graded bed (MODEL.md §18c).
    graded: Option<GradedExchange>,
}

/// What a graded bed's entrainment needs (MODEL.md §18c).
#[derive(Debug, Clone)]
struct GradedExchange {
    /// Class diameters `d_i`, m.
    diameters: Vec<f64>,
    /// Bed spheres `n_i` of each class.
    counts: Vec<u32>,
    /// `d_m'` with hiding, `None` without.
    hiding_mean: Option<f64>,
}

/// The count `K` of a Poisson distribution of mean `mu` by inversion of
/// the uniform `u` (MODEL.md §15): `p_0 = e^{−μ}`, `p_i = p_{i−1}·μ/i`,
/// summed in order; `K` is the least `i` whose running sum exceeds `u`.
pub fn poisson_by_inversion(mu: f64, u: f64) -> u32 {
    let mut p = (-mu).exp();
    let mut sum = p;
    let mut k = 0u32;
    // the running sum reaches 1 up to round-off; stop where it no longer grows
    while sum <= u {
        k += 1;
        p *= mu / f64::from(k);
        let next = sum + p;
        if next == sum {
            break;
        }
        sum = next;
    }
    k
}

/// A candidate's centre `(x, d)` is closer than `d` to a grain (Eq. 7,
/// minimum image; exactly `d` is not an overlap): the bed there is covered.
pub fn is_covered(grains: &[Grain], x: f64, length: f64, d: f64) -> bool {
    grains.iter().any(|g| {
        let dx = minimum_image(x - g.kin.x, length);
        let dy = d - g.kin.y;
        dx * dx + dy * dy < d * d
    })
}

impl Exchange {
    /// The exchange of a stage starting from `sys` (ids `0..N` in use).
    pub fn new(plan: &ExchangePlan, sys: &System, p: &Params) -> Result<Exchange, CapError> {
        let d = p.diameter();
        let graded = p.bed.row().map(|row| GradedExchange {
            diameters: p.classes.iter().map(|c| c.diameter).collect(),
            counts: row.class_counts(),
            hiding_mean: plan.hiding.then(|| row.realised_mean_diameter()),
        });
        let n_bed = match p.bed.row() {
            Some(row) => row.len() as u32,
            None => crate::formulas::bed_count(sys.length, d),
        };
        let default = 4 * n_bed;
        let cap = plan.max_particles.unwrap_or(default);
        if (cap as usize) < sys.grains.len() {
            return Err(CapError {
                cap,
                n: sys.grains.len(),
                default,
            });
        }
        Ok(Exchange {
            rate: plan.rate,
            params: p.clone(),
            max_particles: cap,
            n_bed,
            next_id: sys.grains.iter().map(|g| g.id + 1).max().unwrap_or(0),
            totals: ExchangeTotals::default(),
            keep: Vec::new(),
            graded,
        })
    }

    /// Each class's pick-up at the fluid Shields number `theta_f` of the
    /// parameters' reference class (MODEL.md §18c); empty on a uniform bed.
    pub fn class_rates(&self, theta_f: f64) -> Vec<crate::formulas::ClassPickup> {
        let Some(g) = &self.graded else {
            return Vec::new();
        };
        let p = &self.params;
        let tau_over_rho = theta_f * (p.density_ratio - 1.0) * p.gravity * p.diameter();
        self.rate.per_class(
            tau_over_rho,
            p.density_ratio,
            p.gravity,
            &g.diameters,
            &g.counts,
            g.hiding_mean,
        )
    }

    /// MODEL.md §18c's entrainment, step (3) of the end of a step on a
    /// graded bed: per class in increasing diameter one uniform for `K_i`,
    /// then class by class `K_i` uniforms for the candidates' `x`; each
    /// candidate at its owner's crest height, capped, blocked or made.
    fn entrain_graded<R: Rng + ?Sized, O: Observer>(
        &mut self,
        sys: &mut System,
        theta_f: f64,
        rng: &mut R,
        obs: &mut O,
        out: &mut ExchangeStep,
        mut turbulence: Option<&mut Langevin>,
    ) -> Result<(), O::Error> {
        let rates = self.class_rates(theta_f);
        let counts: Vec<u32> = rates
            .iter()
            .map(|c| poisson_by_inversion(c.rate * sys.dt, rng.random::<f64>()))
            .collect();
        let p = &self.params;
        let row = p.bed.row().expect("a graded exchange has a bed row");
        let t = sys.time();
        for (class, &count) in counts.iter().enumerate() {
            let d_i = p.class(class as u8).diameter;
            for _ in 0..count {
                let x = sys.length * rng.random::<f64>();
                if sys.grains.len() >= self.max_particles as usize {
                    out.capped += 1;
                    out.capped_by_class[class] += 1;
                    continue;
                }
                let y = row.candidate_height(x, d_i);
                let covered = sys.grains.iter().any(|g| {
                    let r = super::grain::contact_distance(d_i, p.class(g.class).diameter);
                    let dx = minimum_image(x - g.kin.x, sys.length);
                    let dy = y - g.kin.y;
                    dx * dx + dy * dy < r * r
                });
                if covered {
                    out.blocked += 1;
                    out.blocked_by_class[class] += 1;
                    continue;
                }
                let mut g = Grain::new(
                    self.next_id,
                    Kinematics {
                        x,
                        y,
                        u: p.pickup_u,
                        v: p.pickup_v,
                    },
                );
                g.class = class as u8;
                self.next_id += 1;
                sys.grains.push(g);
                out.entrained += 1;
                obs.pickup(&PickupEvent {
                    t,
                    step: sys.step,
                    id: g.id,
                    x,
                    xu: x,
                    y,
                    u: g.kin.u,
                    v: g.kin.v,
                    entrainment: true,
                    class: g.class,
                })?;
                if let Some(t) = turbulence.as_deref_mut() {
                    t.add_grain(y);
                }
            }
        }
        Ok(())
    }

    /// Pick-ups per surface grain per second, and entrainments per second
    /// from the domain's bed, at the fluid Shields number `theta_f`
    /// (MODEL.md §15).
    pub fn rates(&self, theta_f: f64) -> (f64, f64) {
        let p = &self.params;
        let p_s = self
            .rate
            .per_grain(theta_f, p.density_ratio, p.gravity, p.diameter());
        (p_s, self.rate.domain_rate(p_s, self.n_bed))
    }

    /// The end of an MPT step (MODEL.md §15, steps 2–4): the grains at the
    /// indices `deposited` (ascending) leave; then entrainment at the rate
    /// of `theta_f`: one uniform for the count, one per candidate for `x`;
    /// each candidate capped, blocked (closer than `d` to a grain of the
    /// end-of-step state, minimum image) or made, with the next unused id,
    /// at `(x, d)` with the §7 velocity, reported as a pick-up; with
    /// turbulence, each new grain's stationary draw, in id order.
    pub fn end_of_step<R: Rng + ?Sized, O: Observer>(
        &mut self,
        sys: &mut System,
        theta_f: f64,
        deposited: &[u32],
        rng: &mut R,
        obs: &mut O,
        mut turbulence: Option<&mut Langevin>,
    ) -> Result<ExchangeStep, O::Error> {
        let mut out = ExchangeStep {
            theta_f,
            deposited: deposited.len() as u32,
            ..ExchangeStep::default()
        };
        // (2) the deposited grains leave
        if !deposited.is_empty() {
            self.keep.clear();
            self.keep.resize(sys.grains.len(), true);
            for &i in deposited {
                self.keep[i as usize] = false;
            }
            let mut k = self.keep.iter();
            sys.grains.retain(|_| *k.next().unwrap_or(&true));
            if let Some(t) = turbulence.as_deref_mut() {
                t.retain(&self.keep);
            }
        }
        if self.graded.is_some() {
            self.entrain_graded(sys, theta_f, rng, obs, &mut out, turbulence)?;
            self.add_totals(&out);
            return Ok(out);
        }
        // (3) entrainment: the count, drawn every step
        let (_, lambda) = self.rates(theta_f);
        let p = &self.params;
        let count = poisson_by_inversion(lambda * sys.dt, rng.random::<f64>());
        let d = p.diameter();
        let t = sys.time();
        for _ in 0..count {
            let x = sys.length * rng.random::<f64>();
            if sys.grains.len() >= self.max_particles as usize {
                out.capped += 1;
                continue;
            }
            if is_covered(&sys.grains, x, sys.length, d) {
                out.blocked += 1;
                continue;
            }
            let g = Grain::new(
                self.next_id,
                Kinematics {
                    x,
                    y: d,
                    u: p.pickup_u,
                    v: p.pickup_v,
                },
            );
            self.next_id += 1;
            sys.grains.push(g);
            out.entrained += 1;
            obs.pickup(&PickupEvent {
                t,
                step: sys.step,
                id: g.id,
                x,
                xu: x,
                y: d,
                u: g.kin.u,
                v: g.kin.v,
                entrainment: true,
                class: g.class,
            })?;
            // (4) its turbulence: the stationary draw of a new grain
            if let Some(t) = turbulence.as_deref_mut() {
                t.add_grain(d);
            }
        }
        self.add_totals(&out);
        Ok(out)
    }

    /// Add a step's counts to the totals.
    fn add_totals(&mut self, out: &ExchangeStep) {
        let tot = &mut self.totals;
        tot.deposited += u64::from(out.deposited);
        tot.entrained += u64::from(out.entrained);
        tot.blocked += u64::from(out.blocked);
        tot.capped += u64::from(out.capped);
        tot.cap_steps += u64::from(out.capped > 0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::observer::Recorded;
    use crate::plan::Plan;
    use rand::SeedableRng;

    const D: f64 = 0.004;

    fn params() -> Params {
        crate::config::Config::paper().params()
    }

    fn plan(cap: Option<u32>) -> ExchangePlan {
        ExchangePlan {
            rate: PickupRate {
                f0: 0.03,
                k_p: 0.7,
                theta_c: 0.05,
                m: 3.0,
            },
            max_particles: cap,
            hiding: false,
        }
    }

    fn grain(id: u32, x: f64, y: f64) -> Grain {
        Grain {
            id,
            kin: Kinematics {
                x,
                y,
                u: 0.5,
                v: 0.0,
            },
            xu: x,
            class: 0,
        }
    }

    fn system(grains: Vec<Grain>) -> System {
        System {
            step: 10,
            dt: 0.002,
            length: 47.0 * D,
            grains,
        }
    }

    #[test]
    fn poisson_inversion_follows_its_distribution() {
        // the cumulative sums of e^{−μ}μ^i/i! at μ = 0.5: 0.6065, 0.9098, 0.9856
        let mu = 0.5;
        assert_eq!(poisson_by_inversion(mu, 0.0), 0);
        assert_eq!(poisson_by_inversion(mu, 0.6065), 0);
        assert_eq!(poisson_by_inversion(mu, 0.6066), 1);
        assert_eq!(poisson_by_inversion(mu, 0.9097), 1);
        assert_eq!(poisson_by_inversion(mu, 0.9099), 2);
        assert_eq!(poisson_by_inversion(mu, 0.9857), 3);
        assert_eq!(poisson_by_inversion(0.0, 0.999_999), 0);
        // many uniforms: the sample mean and variance are μ (here 3.2)
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        let n = 200_000;
        let ks: Vec<f64> = (0..n)
            .map(|_| f64::from(poisson_by_inversion(3.2, rng.random())))
            .collect();
        let mean = ks.iter().sum::<f64>() / n as f64;
        let var = ks.iter().map(|k| (k - mean) * (k - mean)).sum::<f64>() / n as f64;
        // the mean's sd is sqrt(3.2/n) = 0.004
        assert!((mean - 3.2).abs() < 0.02, "{mean}");
        assert!((var - 3.2).abs() < 0.06, "{var}");
        // a uniform at the top of the range ends (the sum stops growing)
        assert!(poisson_by_inversion(3.2, 1.0 - 1e-17) < 40);
    }

    #[test]
    fn the_rates_at_the_paper_case() {
        let p = params();
        let sys = system(vec![grain(0, 0.01, 2.0 * D)]);
        let ex = Exchange::new(&plan(None), &sys, &p).unwrap();
        assert_eq!((ex.n_bed, ex.max_particles), (47, 188));
        let theta = crate::formulas::shields_number(0.116, 2.6, 9.81, D);
        let (p_s, lambda) = ex.rates(theta);
        assert!((p_s - 0.2359).abs() < 5e-5, "{p_s}");
        assert!((lambda - 14.12).abs() < 5e-3, "{lambda}");
        assert_eq!(ex.rates(0.034).0, 0.0);
    }

    #[test]
    fn deposited_grains_leave_and_entrained_ones_get_new_ids() {
        let p = params();
        let mut sys = system(vec![
            grain(0, 0.01, 2.0 * D),
            grain(3, 0.05, 2.0 * D),
            grain(7, 0.09, 2.0 * D),
        ]);
        let mut ex = Exchange::new(&plan(None), &sys, &p).unwrap();
        // θ so high that λ·Δt is large: many candidates
        let mut rng = rand_pcg::Pcg64::seed_from_u64(1);
        let mut obs = Recorded::default();
        let out = ex
            .end_of_step(&mut sys, 5.0, &[1], &mut rng, &mut obs, None)
            .unwrap();
        assert_eq!(out.deposited, 1);
        let ids: Vec<u32> = sys.grains.iter().map(|g| g.id).collect();
        assert_eq!(&ids[..2], &[0, 7], "grain 3 deposited, the order kept");
        // the new ids follow the largest in use, are never reused, and every
        // made candidate is a pick-up at t = kΔt, step k, at (x, d)
        assert!(out.entrained > 0, "{out:?}");
        assert_eq!(obs.pickups.len() as u32, out.entrained);
        for (k, e) in obs.pickups.iter().enumerate() {
            assert_eq!(e.id, 8 + k as u32);
            assert!(e.entrainment);
            assert_eq!((e.step, e.y, e.t), (10, D, sys.time()));
            assert_eq!((e.u, e.v), (p.pickup_u, p.pickup_v));
        }
        // no two grains closer than d, periodic boundary included
        for (a, g) in sys.grains.iter().enumerate() {
            for h in &sys.grains[a + 1..] {
                let dx = minimum_image(g.kin.x - h.kin.x, sys.length);
                let dy = g.kin.y - h.kin.y;
                assert!(dx * dx + dy * dy >= D * D, "{} and {} overlap", g.id, h.id);
            }
        }
        let next = sys.grains.last().unwrap().id + 1;
        let mut obs = Recorded::default();
        ex.end_of_step(&mut sys, 5.0, &[0], &mut rng, &mut obs, None)
            .unwrap();
        assert!(obs.pickups.iter().all(|e| e.id >= next));
        assert_eq!(
            ex.totals.entrained,
            u64::from(out.entrained) + obs.pickups.len() as u64
        );
    }

    /// A generator that returns the given uniforms (exactly: 53-bit values).
    struct Scripted(std::vec::IntoIter<f64>);

    impl rand::TryRng for Scripted {
        type Error = std::convert::Infallible;
        fn try_next_u32(&mut self) -> Result<u32, Self::Error> {
            Ok((self.try_next_u64()? >> 32) as u32)
        }
        fn try_next_u64(&mut self) -> Result<u64, Self::Error> {
            let u = self.0.next().expect("a scripted uniform");
            // rand's f64: (next_u64 >> 11)·2^-53
            Ok(((u * (1u64 << 53) as f64) as u64) << 11)
        }
        fn try_fill_bytes(&mut self, _: &mut [u8]) -> Result<(), Self::Error> {
            unimplemented!("not used")
        }
    }

    #[test]
    fn a_candidate_closer_than_d_is_blocked_and_one_d_away_is_made() {
        let (l, d) = (47.0 * D, D);
        let at = |x: f64| vec![grain(0, x, d)];
        // exactly d away is not an overlap (Eq. 7); closer is
        assert!(!is_covered(&at(0.02), 0.02 + d, l, d));
        assert!(is_covered(&at(0.02), 0.02 + 0.999 * d, l, d));
        // across the periodic boundary (minimum image)
        assert!(is_covered(&at(l - 0.4 * d), 0.5 * d, l, d));
        assert!(!is_covered(&at(l - 0.5 * d), 0.5 * d, l, d));
        // a grain high above does not cover the bed
        assert!(!is_covered(&[grain(0, 0.02, 2.0 * d + 1e-12)], 0.02, l, d));

        // in one step, a candidate next to a grain entrained before it in
        // the same step is blocked: the count uniform gives K = 2 and both
        // x uniforms put the candidates 0.5 d apart
        let p = params();
        let theta = 0.5;
        let mut sys = system(vec![grain(0, 0.1, 3.0 * d)]);
        let mut ex = Exchange::new(&plan(None), &sys, &p).unwrap();
        let mu = ex.rates(theta).1 * sys.dt;
        let p0 = (-mu).exp();
        let (p1, p2) = (p0 * mu, p0 * mu * mu / 2.0);
        let u_count = p0 + p1 + 0.5 * p2; // K = 2
        let (x1, x2) = (0.5, 0.5 + 0.5 * d / l);
        let mut rng = Scripted(vec![u_count, x1, x2].into_iter());
        let mut obs = Recorded::default();
        let out = ex
            .end_of_step(&mut sys, theta, &[], &mut rng, &mut obs, None)
            .unwrap();
        assert_eq!((out.entrained, out.blocked, out.capped), (1, 1, 0));
        assert_eq!(obs.pickups[0].id, 1);
        assert!((obs.pickups[0].x - x1 * l).abs() < 1e-15);
        // the same two candidates d apart are both made
        let mut sys = system(vec![grain(0, 0.1, 3.0 * d)]);
        let x2 = x1 + d / l;
        let mut rng = Scripted(vec![u_count, x1, x2].into_iter());
        let out = ex
            .end_of_step(
                &mut sys,
                theta,
                &[],
                &mut rng,
                &mut Recorded::default(),
                None,
            )
            .unwrap();
        assert_eq!((out.entrained, out.blocked), (2, 0));
    }

    #[test]
    fn the_cap_counts_candidates_and_n_may_fall_to_zero() {
        let p = params();
        let mut sys = system(vec![grain(0, 0.01, 2.0 * D), grain(1, 0.1, 2.0 * D)]);
        let mut ex = Exchange::new(&plan(Some(2)), &sys, &p).unwrap();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        // at the cap: every candidate is capped whatever its x
        let out = ex
            .end_of_step(&mut sys, 5.0, &[], &mut rng, &mut Recorded::default(), None)
            .unwrap();
        assert!(
            out.capped > 0 && out.entrained == 0 && out.blocked == 0,
            "{out:?}"
        );
        assert_eq!(ex.totals.cap_steps, 1);
        // both deposited, below the threshold: N = 0, and the run goes on
        let out = ex
            .end_of_step(
                &mut sys,
                0.0,
                &[0, 1],
                &mut rng,
                &mut Recorded::default(),
                None,
            )
            .unwrap();
        assert_eq!((out.deposited, sys.grains.len()), (2, 0));
        // it recovers: entrainment into an empty domain
        let out = ex
            .end_of_step(&mut sys, 5.0, &[], &mut rng, &mut Recorded::default(), None)
            .unwrap();
        assert!(out.entrained > 0 && !sys.grains.is_empty(), "{out:?}");
        // a cap below the initial N is refused, naming the field
        let e = Exchange::new(&plan(Some(1)), &system(vec![grain(0, 0.0, D); 2]), &p).unwrap_err();
        assert!(e.to_string().contains("exchange.max_particles = 1"), "{e}");
    }
}
