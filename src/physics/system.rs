//! The state of a stage: the moving grains in their periodic control volume.

use super::grain::Kinematics;

/// One moving grain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grain {
    /// Stable id (a picked-up grain keeps its id).
    pub id: u32,
    /// Centre (x wrapped into `[0, L)` between steps) and velocity.
    pub kin: Kinematics,
    /// Unwrapped streamwise centre, m (MODEL.md §6).
    pub xu: f64,
    /// Index of its class in the run's [`ClassTable`](super::grain::ClassTable).
    pub class: u8,
}

impl Grain {
    /// A grain of class 0 with its unwrapped centre at its centre.
    pub fn new(id: u32, kin: Kinematics) -> Grain {
        Grain {
            id,
            kin,
            xu: kin.x,
            class: 0,
        }
    }
}

/// The grains of one stage and the clock.
#[derive(Debug, Clone, PartialEq)]
pub struct System {
    /// Completed steps.
    pub step: u64,
    /// Time step, s.
    pub dt: f64,
    /// Periodic length `L` of the control volume, m.
    pub length: f64,
    /// The grains, ordered by id.
    pub grains: Vec<Grain>,
}

impl System {
    /// Simulated time at the end of the completed steps, s.
    pub fn time(&self) -> f64 {
        self.step as f64 * self.dt
    }
}
