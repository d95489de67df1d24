//! What the physics reports, and the trait through which it reports it.
//!
//! The recorder implements [`Observer`] and is the only bridge from the
//! physics to the log; the physics itself knows nothing of files or formats.

use super::coupling::FlowUpdate;
use super::system::System;

/// A contact with the bed (MODEL.md §4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BedContact {
    /// Contact instant, s.
    pub t: f64,
    /// Step that contains it.
    pub step: u64,
    /// Grain id.
    pub id: u32,
    /// Centre at contact, wrapped into `[0, L)`, m.
    pub x: f64,
    /// Centre at contact, unwrapped, m.
    pub xu: f64,
    /// Centre height at contact, m.
    pub y: f64,
    /// Incoming velocity, m/s.
    pub u_in: f64,
    /// Incoming velocity, m/s.
    pub v_in: f64,
    /// Outgoing velocity, m/s.
    pub u_out: f64,
    /// Outgoing velocity, m/s.
    pub v_out: f64,
    /// Incidence angle, rad.
    pub theta_in: f64,
    /// Repulsive-plane angle, rad.
    pub alpha: f64,
    /// The uniform number drawn for Eq. 5 (stochastic mode only).
    pub xi: Option<f64>,
    /// The grain stopped (deposition, §7) instead of rebounding.
    pub stopped: bool,
    /// The grain's class (MODEL.md §18; 0 with one class).
    pub class: u8,
    /// The bed sphere contacted, its index in a graded bed's row (the
    /// owner of the contact's `x` for the grain's class, §18b); `None` on
    /// a uniform bed.
    pub sphere: Option<u32>,
    /// The stochastic rebound found the visible arc empty and used the
    /// true tangent (§18b; never on a uniform bed).
    pub hidden: bool,
}

/// A collision of two moving grains (MODEL.md §5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParticleContact {
    /// Contact instant, s.
    pub t: f64,
    /// Step that contains it.
    pub step: u64,
    /// Contact instant as a fraction of the whole step.
    pub r_c: f64,
    /// Eq. 11 angle, rad.
    pub phi: f64,
    /// The lower id.
    pub i: u32,
    /// The higher id.
    pub j: u32,
    /// Centres at contact (`x` wrapped), m.
    pub pos_i: [f64; 2],
    /// Centres at contact (`x` wrapped), m.
    pub pos_j: [f64; 2],
    /// Velocities before, m/s.
    pub vel_i_in: [f64; 2],
    /// Velocities before, m/s.
    pub vel_j_in: [f64; 2],
    /// Velocities after (Eq. 12), m/s.
    pub vel_i_out: [f64; 2],
    /// Velocities after (Eq. 12), m/s.
    pub vel_j_out: [f64; 2],
    /// The classes of `i` and `j` (MODEL.md §18; 0 with one class).
    pub class_i: u8,
    /// The class of `j`.
    pub class_j: u8,
}

/// A pick-up after a stop (MODEL.md §7), or the start of the SPT stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PickupEvent {
    /// Time, s.
    pub t: f64,
    /// Step that contains it.
    pub step: u64,
    /// Grain id.
    pub id: u32,
    /// Centre, wrapped, m.
    pub x: f64,
    /// Centre, unwrapped, m.
    pub xu: f64,
    /// Centre height, m.
    pub y: f64,
    /// Velocity given, m/s.
    pub u: f64,
    /// Velocity given, m/s.
    pub v: f64,
    /// An entrainment from the bed (MODEL.md §15), not a §7 pick-up.
    pub entrainment: bool,
    /// The grain's class (MODEL.md §18; 0 with one class).
    pub class: u8,
}

/// What the exchange did in one step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ExchangeStep {
    /// The fluid Shields number `θ_f` the step's entrainment used.
    pub theta_f: f64,
    /// Grains deposited.
    pub deposited: u32,
    /// Grains entrained.
    pub entrained: u32,
    /// Candidates not made: the bed there was covered.
    pub blocked: u32,
    /// Candidates not made: `N` was at the cap.
    pub capped: u32,
    /// A graded bed (MODEL.md §18c): `blocked` by the candidates' class
    /// (all 0 on a uniform bed).
    pub blocked_by_class: [u32; crate::physics::grain::MAX_CLASSES],
    /// A graded bed: `capped` by the candidates' class (as `blocked_by_class`).
    pub capped_by_class: [u32; crate::physics::grain::MAX_CLASSES],
}

/// Receives the events of a stage in time order, and each end-of-step state.
/// Every method has a default that ignores what it is given, so an observer
/// writes only the ones it uses.
pub trait Observer {
    /// What the observer can fail with (e.g. an I/O error of the log).
    type Error;
    /// A bed contact.
    fn bed_contact(&mut self, _e: &BedContact) -> Result<(), Self::Error> {
        Ok(())
    }
    /// A particle–particle collision.
    fn particle_collision(&mut self, _e: &ParticleContact) -> Result<(), Self::Error> {
        Ok(())
    }
    /// A pick-up.
    fn pickup(&mut self, _e: &PickupEvent) -> Result<(), Self::Error> {
        Ok(())
    }
    /// The state at the end of a step (and the initial state, step 0), with
    /// the count of grains that took part in more than one event in the step.
    fn state(&mut self, _sys: &System, _multi: u32) -> Result<(), Self::Error> {
        Ok(())
    }
    /// The turbulent fluctuations `(u', v')` (m/s, id order) of the step
    /// whose state comes next (MODEL.md §13; only with turbulence on).
    fn fluctuations(&mut self, _seen: &[[f64; 2]]) -> Result<(), Self::Error> {
        Ok(())
    }
    /// A column update of the coupled flow (MODEL.md §12; only when
    /// coupled), after the state of its step; and the clear-water column
    /// after the initial state.
    fn flow_update(&mut self, _f: &FlowUpdate) -> Result<(), Self::Error> {
        Ok(())
    }
    /// What the entrainment and deposition of the step did (MODEL.md §15;
    /// only with `bed.exchange = "rate"`), before the step's state, and
    /// all zero before the initial state.
    fn exchange(&mut self, _e: &ExchangeStep) -> Result<(), Self::Error> {
        Ok(())
    }
    /// The pairs of grains overlapping at the end of the step whose state
    /// comes next (MODEL.md §18b; only on a graded bed).
    fn overlaps(&mut self, _pairs: u32) -> Result<(), Self::Error> {
        Ok(())
    }
    /// Asked after each completed step (progress display, signals); `false`
    /// stops the stage there. By default the stage goes on.
    fn keep_going(&mut self, _sys: &System) -> bool {
        true
    }
}

/// An observer that ignores everything (benchmarks, sizing runs).
impl Observer for () {
    type Error = std::convert::Infallible;
}

/// An observer for unit tests: every event and the count of end states.
#[cfg(test)]
#[derive(Debug, Default)]
pub(crate) struct Recorded {
    pub bed: Vec<BedContact>,
    pub pairs: Vec<ParticleContact>,
    pub pickups: Vec<PickupEvent>,
    pub states: u32,
}

#[cfg(test)]
impl Observer for Recorded {
    type Error = std::convert::Infallible;
    fn bed_contact(&mut self, e: &BedContact) -> Result<(), Self::Error> {
        self.bed.push(*e);
        Ok(())
    }
    fn particle_collision(&mut self, e: &ParticleContact) -> Result<(), Self::Error> {
        self.pairs.push(*e);
        Ok(())
    }
    fn pickup(&mut self, e: &PickupEvent) -> Result<(), Self::Error> {
        self.pickups.push(*e);
        Ok(())
    }
    fn state(&mut self, _: &System, _: u32) -> Result<(), Self::Error> {
        self.states += 1;
        Ok(())
    }
}
