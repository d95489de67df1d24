//! The flow the grains move in (MODEL.md §2), behind one interface.
//!
//! The physics asks one question: "what fluid velocity does grain `i` see in
//! this step?" ([`FluidSeen::seen_by`], answered by a [`Flow`] that is a
//! function of height for the rest of the step). The clear-water log law
//! ([`LogLaw`]), the two-way coupled profile (`coupling::CoupledProfile`,
//! MODEL.md §12) and either of them plus a grain's turbulent fluctuation
//! ([`WithFluctuations`], §13) answer it.

/// The fluid a grain sees during a step: velocity as a function of height.
///
/// Heights are centre heights above the bed-sphere centres, m; velocities m/s.
pub trait Flow {
    /// Streamwise fluid velocity `U(y)`, m/s.
    fn velocity(&self, y: f64) -> f64;
    /// Vertical fluid velocity `V(y)`, m/s (zero in the mean flow, §2).
    #[inline]
    fn vertical_velocity(&self, _y: f64) -> f64 {
        0.0
    }
}

impl<T: Flow + ?Sized> Flow for &T {
    #[inline]
    fn velocity(&self, y: f64) -> f64 {
        (**self).velocity(y)
    }
    #[inline]
    fn vertical_velocity(&self, y: f64) -> f64 {
        (**self).vertical_velocity(y)
    }
}

/// The flow each grain sees in the current step (MODEL.md §2, §12, §13).
pub trait FluidSeen {
    /// The flow grain `i` (its index in the system, id order) sees.
    type Seen<'a>: Flow
    where
        Self: 'a;
    /// What grain `i` sees for the whole of this step.
    fn seen_by(&self, i: usize) -> Self::Seen<'_>;
}

impl FluidSeen for LogLaw {
    type Seen<'a> = &'a LogLaw;
    #[inline]
    fn seen_by(&self, _: usize) -> &LogLaw {
        self
    }
}

/// A mean profile plus each grain's fluctuation `(u', v')` of this step
/// (MODEL.md §13): grain `i` sees `(U(y) + u'_i, v'_i)`.
#[derive(Debug, Clone, Copy)]
pub struct WithFluctuations<'a, P> {
    /// The mean profile.
    pub profile: &'a P,
    /// `(u', v')` per grain, m/s, in id order.
    pub fluctuations: &'a [[f64; 2]],
}

/// What one grain sees: the mean profile shifted by its fluctuation.
#[derive(Debug, Clone, Copy)]
pub struct Fluctuated<'a, P> {
    profile: &'a P,
    du: f64,
    dv: f64,
}

impl<P: Flow> Flow for Fluctuated<'_, P> {
    #[inline]
    fn velocity(&self, y: f64) -> f64 {
        // MODEL §13: U_f = U_seen(y) + u'
        self.profile.velocity(y) + self.du
    }
    #[inline]
    fn vertical_velocity(&self, _y: f64) -> f64 {
        // MODEL §13: V_f = v'
        self.dv
    }
}

impl<P: Flow> FluidSeen for WithFluctuations<'_, P> {
    type Seen<'b>
        = Fluctuated<'b, P>
    where
        Self: 'b;
    #[inline]
    fn seen_by(&self, i: usize) -> Fluctuated<'_, P> {
        let [du, dv] = self.fluctuations[i];
        Fluctuated {
            profile: self.profile,
            du,
            dv,
        }
    }
}

/// Clear-water log law (MODEL.md §2):
/// `U(y) = u* · ((1/κ) · ln((y − y0)/k_s) + A_r)`, zero below the height where
/// it reaches zero, and constant above the free surface `y0 + h`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LogLaw {
    /// Shear velocity `u*`, m/s.
    pub shear_velocity: f64,
    /// Von Kármán constant `κ`.
    pub kappa: f64,
    /// Log-law constant `A_r` of rough walls.
    pub log_law_constant: f64,
    /// Equivalent roughness height `k_s`, m.
    pub roughness_height: f64,
    /// Theoretical bed level `y0`, m above the bed-sphere centres.
    pub zero_level: f64,
    /// Flow depth `h` above `y0`, m.
    pub depth: f64,
}

impl LogLaw {
    /// The log law of a bed of spheres of diameter `d` whose zero level lies
    /// `zero_level_below_crest · d` below the crests (crests at `d/2`).
    pub fn new(
        shear_velocity: f64,
        kappa: f64,
        log_law_constant: f64,
        roughness_height: f64,
        d: f64,
        zero_level_below_crest: f64,
        depth: f64,
    ) -> Self {
        LogLaw {
            shear_velocity,
            kappa,
            log_law_constant,
            roughness_height,
            zero_level: 0.5 * d - zero_level_below_crest * d,
            depth,
        }
    }

    /// The log law itself, without the clamps at the bed and the surface.
    fn log_law(&self, y: f64) -> f64 {
        // MODEL §2: U = u*·((1/κ)·ln((y − y0)/k_s) + A_r)
        self.shear_velocity
            * (((y - self.zero_level) / self.roughness_height).ln() / self.kappa
                + self.log_law_constant)
    }

    /// Depth-averaged velocity of the log law over `y0 .. y0 + h`, m/s
    /// (`u*·((1/κ)·(ln(h/k_s) − 1) + A_r)`), used to check Table 1's `U_m`.
    pub fn depth_mean_velocity(&self) -> f64 {
        self.shear_velocity
            * (((self.depth / self.roughness_height).ln() - 1.0) / self.kappa
                + self.log_law_constant)
    }
}

impl Flow for LogLaw {
    #[inline]
    fn velocity(&self, y: f64) -> f64 {
        let y = y.min(self.zero_level + self.depth);
        if y <= self.zero_level {
            return 0.0;
        }
        self.log_law(y).max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> LogLaw {
        LogLaw::new(0.116, 0.4, 8.5, 0.004, 0.004, 0.25, 0.0605)
    }

    #[test]
    fn log_law_hand_worked() {
        // y = d: (y − y0)/k_s = (0.004 − 0.001)/0.004 = 0.75,
        // U = 0.116·(ln 0.75 / 0.4 + 8.5) = 0.902572198988984
        let u = paper().velocity(0.004);
        assert!((u - 0.902_572_198_988_983_6).abs() < 1e-12, "{u}");
    }

    #[test]
    fn zero_below_root_and_at_zero_level() {
        let f = paper();
        assert_eq!(f.velocity(0.001), 0.0);
        assert_eq!(f.velocity(0.0), 0.0);
        // root of the log law: y − y0 = k_s·exp(−κ·A_r)
        let root = f.zero_level + 0.004 * (-0.4f64 * 8.5).exp();
        assert_eq!(f.velocity(root * 0.999_999), 0.0);
        assert!(f.velocity(root * 1.01) > 0.0);
    }

    #[test]
    fn constant_above_surface() {
        let f = paper();
        let top = f.zero_level + f.depth;
        assert_eq!(f.velocity(top), f.velocity(top + 1.0));
    }
}
