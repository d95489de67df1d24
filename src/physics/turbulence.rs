//! Turbulent fluctuations seen by the grains (MODEL.md §13): a Langevin
//! (first-order autoregressive) process per grain with the open-channel
//! intensities of Nezu & Nakagawa (1993) and the Reynolds-stress
//! correlation, drawn from a generator of its own.

use rand::{Rng, RngExt, SeedableRng};
use rand_distr::StandardNormal;
use rand_pcg::Pcg64;

use crate::formulas::{TurbulenceModel, TurbulenceSteps};

/// Memory `a = exp(−Δt/T_L)` of one step, `0` where `T_L = 0` (MODEL §13).
#[inline]
pub fn memory(dt: f64, time_scale: f64) -> f64 {
    if time_scale > 0.0 {
        (-dt / time_scale).exp()
    } else {
        0.0
    }
}

/// Every grain's normalised fluctuation `(r_u, r_v)` and its `(u', v')` of
/// the current step, with the process's own generator.
#[derive(Debug, Clone)]
pub struct Langevin {
    /// The constants, in their per-step form.
    steps: TurbulenceSteps,
    rng: Pcg64,
    /// `(r_u, r_v)` per grain, id order.
    normalised: Vec<[f64; 2]>,
    /// `(u', v')` per grain of the current step, m/s.
    seen: Vec<[f64; 2]>,
}

/// Mixed into the run's seed for the turbulence generator, so that its
/// stream is not the run's main one ("turbulen" in ASCII).
pub const SEED_SALT: u64 = 0x7475_7262_756c_656e;

impl Langevin {
    /// A process with no grains, its generator seeded from the run's seed.
    pub fn new(model: TurbulenceModel, run_seed: u64) -> Langevin {
        Langevin {
            steps: model.steps(),
            rng: Pcg64::seed_from_u64(run_seed ^ SEED_SALT),
            normalised: Vec::new(),
            seen: Vec::new(),
        }
    }

    /// Two independent standard normals, `g1` then `g2`.
    #[inline]
    fn normals(&mut self) -> (f64, f64) {
        standard_normals(&mut self.rng)
    }

    /// Replace the grains by new ones at heights `ys` (id order), each with
    /// one stationary draw at its height (MODEL §13: `r_u = g1`,
    /// `r_v = R·g1 + sqrt(1 − R²)·g2`).
    pub fn start_grains(&mut self, ys: impl IntoIterator<Item = f64>) {
        self.normalised.clear();
        self.seen.clear();
        for y in ys {
            let (r, seen) = self.stationary_draw(y);
            self.normalised.push(r);
            self.seen.push(seen);
        }
    }

    /// One stationary draw at height `y`: `(r_u, r_v)` and `(u', v')`.
    fn stationary_draw(&mut self, y: f64) -> ([f64; 2], [f64; 2]) {
        let s = self.steps.model().at_y(y);
        let (g1, g2) = self.normals();
        let r_v = s.correlation * g1 + (1.0 - s.correlation * s.correlation).sqrt() * g2;
        ([g1, r_v], [s.sigma_u * g1, s.sigma_v * r_v])
    }

    /// A grain entrained at height `y` joins, last in id order (MODEL §15
    /// step 4): the stationary draw of a new grain, and `u' = v' = 0` until
    /// it is first advanced (it saw no fluid yet).
    pub fn add_grain(&mut self, y: f64) {
        let (r, _) = self.stationary_draw(y);
        self.normalised.push(r);
        self.seen.push([0.0, 0.0]);
    }

    /// Only the grains whose `keep` is true stay, in order (MODEL §15: the
    /// deposited grains leave).
    pub fn retain(&mut self, keep: &[bool]) {
        let mut k = keep.iter();
        self.normalised.retain(|_| *k.next().unwrap_or(&true));
        let mut k = keep.iter();
        self.seen.retain(|_| *k.next().unwrap_or(&true));
    }

    /// Advance every grain's fluctuation by one step `dt` from its
    /// start-of-step height `ys[i]` (MODEL §13), grains in id order.
    pub fn advance(&mut self, dt: f64, ys: impl IntoIterator<Item = f64>) {
        for (i, y) in ys.into_iter().enumerate() {
            let s = self.steps.at_y(y, dt);
            let a = s.memory;
            let b = (1.0 - a * a).sqrt();
            let (g1, g2) = self.normals();
            let [r_u, r_v] = &mut self.normalised[i];
            // r_u ← a·r_u + sqrt(1 − a²)·g1
            *r_u = a * *r_u + b * g1;
            // r_v ← a·r_v + sqrt(1 − a²)·(R·g1 + sqrt(1 − R²)·g2)
            let rr = s.correlation;
            *r_v = a * *r_v + b * (rr * g1 + (1.0 - rr * rr).sqrt() * g2);
            // u' = σ_u·r_u, v' = σ_v·r_v
            self.seen[i] = [s.sigma_u * *r_u, s.sigma_v * *r_v];
        }
    }

    /// `(u', v')` per grain of the current step, m/s.
    pub fn seen(&self) -> &[[f64; 2]] {
        &self.seen
    }

    /// `(r_u, r_v)` per grain.
    pub fn normalised(&self) -> &[[f64; 2]] {
        &self.normalised
    }
}

/// Two independent standard normal deviates, `g1` then `g2`, each by the
/// ziggurat method of `rand_distr::StandardNormal` (one 64-bit draw for
/// almost every deviate; no logarithm or sine in the common case).
#[inline]
pub fn standard_normals<R: Rng + ?Sized>(rng: &mut R) -> (f64, f64) {
    let g1: f64 = rng.sample(StandardNormal);
    let g2: f64 = rng.sample(StandardNormal);
    (g1, g2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_normals_are_standard_and_independent() {
        // 200,000 pairs: the standard error of a mean is 0.0022, of a
        // variance 0.0032, of a correlation 0.0022
        let mut rng = Pcg64::seed_from_u64(5);
        let n = 200_000;
        let (mut s1, mut s2, mut q1, mut q2, mut c, mut tail) = (0.0, 0.0, 0.0, 0.0, 0.0, 0);
        for _ in 0..n {
            let (g1, g2) = standard_normals(&mut rng);
            (s1, s2, q1, q2, c) = (s1 + g1, s2 + g2, q1 + g1 * g1, q2 + g2 * g2, c + g1 * g2);
            tail += usize::from(g1.abs() > 3.0) + usize::from(g2.abs() > 3.0);
        }
        let n = n as f64;
        for (mean, var) in [(s1 / n, q1 / n), (s2 / n, q2 / n)] {
            assert!(mean.abs() < 0.01, "mean {mean}");
            assert!((var - 1.0).abs() < 0.015, "variance {var}");
        }
        assert!((c / n).abs() < 0.01, "correlation {}", c / n);
        // P(|g| > 3) = 0.0027: 1,080 of 400,000 expected (sd 33)
        assert!((950..1210).contains(&tail), "{tail} beyond 3 sd");
    }
}
