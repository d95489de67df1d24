//! The flow the grains move in (MODEL.md §2), behind one interface.
//!
//! The physics asks one question: "what fluid velocity does grain `i` see in
//! this step?" ([`FluidSeen::seen_by`], answered by a [`Flow`] that is a
//! function of height for the rest of the step). The clear-water log law
//! ([`LogLaw`]), the two-way coupled profile (`coupling::CoupledProfile`,
//! MODEL.md §12) and either of them plus a grain's turbulent fluctuation
//! ([`WithFluctuations`], §13) answer it.

use super::forces::FluidSample;
use super::grain::GrainClass;
use crate::formulas::LogLaw;

/// The fluid a grain sees during a step: velocity as a function of height.
///
/// Heights are centre heights above the bed-sphere centres, m; velocities m/s.
pub trait Flow {
    /// Streamwise fluid velocity `U(y)`, m/s.
    fn velocity(&self, y: f64) -> f64;
    /// `U(y)` at the height a step (or the rest of a step after an event)
    /// starts from: the same value, which a flow may have kept from the
    /// step before ([`velocity`](Flow::velocity) otherwise).
    #[inline(always)]
    fn velocity_at_start(&self, y: f64) -> f64 {
        self.velocity(y)
    }
    /// Vertical fluid velocity `V(y)`, m/s (zero in the mean flow, §2).
    #[inline]
    fn vertical_velocity(&self, _y: f64) -> f64 {
        0.0
    }
    /// What the force law needs of the fluid at a grain of class `c`
    /// centred at `y`: with §17a's lift on, also the streamwise velocity at
    /// its top and bottom, `U_f(y ± d/2)` of the same flow (turbulence's
    /// `u'` and the coupled column's `ΔU` included, MODEL.md §17a).
    #[inline(always)]
    fn sample(&self, c: &GrainClass, y: f64) -> FluidSample {
        FluidSample {
            u: self.velocity(y),
            v: self.vertical_velocity(y),
            top_bottom: self.top_bottom(c, y),
        }
    }
    /// [`sample`](Flow::sample) at the height a step (or the rest of a
    /// step) starts from, with [`velocity_at_start`](Flow::velocity_at_start).
    #[inline(always)]
    fn sample_at_start(&self, c: &GrainClass, y: f64) -> FluidSample {
        FluidSample {
            u: self.velocity_at_start(y),
            v: self.vertical_velocity(y),
            top_bottom: self.top_bottom(c, y),
        }
    }
    /// `(U_f(y + d/2), U_f(y − d/2))` for a grain of class `c` when its
    /// lift is on (MODEL.md §17a), `None` otherwise (nothing evaluated).
    #[inline(always)]
    fn top_bottom(&self, c: &GrainClass, y: f64) -> Option<(f64, f64)> {
        c.lift_factor.map(|_| {
            let half = 0.5 * c.diameter;
            (self.velocity(y + half), self.velocity(y - half))
        })
    }
}

impl<T: Flow + ?Sized> Flow for &T {
    #[inline]
    fn velocity(&self, y: f64) -> f64 {
        (**self).velocity(y)
    }
    #[inline]
    fn velocity_at_start(&self, y: f64) -> f64 {
        (**self).velocity_at_start(y)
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
/// (MODEL.md §13): grain `i` sees `(U(y) + u'_i, v'_i)`, `U` what the mean
/// profile gives grain `i`.
#[derive(Debug, Clone, Copy)]
pub struct WithFluctuations<'a, P> {
    /// The mean profile.
    pub profile: &'a P,
    /// `(u', v')` per grain, m/s, in id order.
    pub fluctuations: &'a [[f64; 2]],
}

/// What one grain sees: the mean profile shifted by its fluctuation.
#[derive(Debug, Clone, Copy)]
pub struct Fluctuated<S> {
    profile: S,
    du: f64,
    dv: f64,
}

impl<S: Flow> Flow for Fluctuated<S> {
    #[inline(always)]
    fn velocity(&self, y: f64) -> f64 {
        // MODEL §13: U_f = U_seen(y) + u'
        self.profile.velocity(y) + self.du
    }
    #[inline(always)]
    fn velocity_at_start(&self, y: f64) -> f64 {
        self.profile.velocity_at_start(y) + self.du
    }
    #[inline(always)]
    fn vertical_velocity(&self, _y: f64) -> f64 {
        // MODEL §13: V_f = v'
        self.dv
    }
}

impl<P: FluidSeen> FluidSeen for WithFluctuations<'_, P> {
    type Seen<'b>
        = Fluctuated<P::Seen<'b>>
    where
        Self: 'b;
    #[inline]
    fn seen_by(&self, i: usize) -> Self::Seen<'_> {
        let [du, dv] = self.fluctuations[i];
        Fluctuated {
            profile: self.profile.seen_by(i),
            du,
            dv,
        }
    }
}

impl Flow for LogLaw {
    #[inline]
    fn velocity(&self, y: f64) -> f64 {
        self.velocity_at(y)
    }
}
