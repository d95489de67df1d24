//! Turbulent fluctuations seen by the grains (MODEL.md §13): a Langevin
//! (first-order autoregressive) process per grain with the open-channel
//! intensities of Nezu & Nakagawa (1993) and the Reynolds-stress
//! correlation, drawn from a generator of its own.

use std::f64::consts::PI;

use rand::{Rng, RngExt, SeedableRng};
use rand_pcg::Pcg64;

use crate::formulas::TurbulenceModel;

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
    /// The constants.
    pub model: TurbulenceModel,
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
            model,
            rng: Pcg64::seed_from_u64(run_seed ^ SEED_SALT),
            normalised: Vec::new(),
            seen: Vec::new(),
        }
    }

    /// Two independent standard normals `(g1, g2)` (Box–Muller).
    fn normals(&mut self) -> (f64, f64) {
        normal_pair(&mut self.rng)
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
        let s = self.model.at_y(y);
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
            let s = self.model.at_y(y);
            let a = memory(dt, s.time_scale);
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

/// Two independent standard normal deviates from two uniforms (Box–Muller):
/// `g1 = ρ·cos 2πu₂`, `g2 = ρ·sin 2πu₂`, `ρ = sqrt(−2 ln u₁)`, `u₁ ∈ (0, 1]`.
pub fn normal_pair<R: Rng + ?Sized>(rng: &mut R) -> (f64, f64) {
    let u1 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random();
    let rho = (-2.0 * u1.ln()).sqrt();
    let (s, c) = (2.0 * PI * u2).sin_cos();
    (rho * c, rho * s)
}
