//! The flat, derived parameter set the physics runs on (all SI).
//!
//! Built once from the validated config; derived coefficients of Eqs. 1–3
//! are precomputed here so the step loop only multiplies.

/// How a grain rebounds from the bed (MODEL.md §4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReboundModel {
    /// The paper's random hypothetical repulsive plane (Eq. 5, `ξ0` drawn).
    Stochastic,
    /// The true tangent plane of the bed sphere hit (comparison only).
    Geometric,
}

/// How pairs of grains are found that may touch in a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BroadPhase {
    /// A periodic cell list along x: cost per grain flat in N.
    Cells,
    /// Every pair (for checking the cell list).
    AllPairs,
}

/// Physical and numerical parameters of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// Grain diameter `d`, m.
    pub diameter: f64,
    /// Specific density `s = σ/ρ`.
    pub density_ratio: f64,
    /// Added-mass coefficient `C_M`.
    pub added_mass: f64,
    /// `C_D∞` of Eq. 3.
    pub drag_coefficient_inf: f64,
    /// Kinematic viscosity `ν`, m²/s.
    pub kinematic_viscosity: f64,
    /// Gravitational acceleration `g`, m/s².
    pub gravity: f64,
    /// `K = (3/4) / ((s + C_M)·d)`, 1/m (Eqs. 1–2 divided by the virtual mass).
    pub drag_factor: f64,
    /// `G_x = (s − 1)·g·sin θ / (s + C_M)`, m/s².
    pub gravity_x: f64,
    /// `G_y = (s − 1)·g·cos θ / (s + C_M)`, m/s².
    pub gravity_y: f64,
    /// Bed rebound model.
    pub rebound: ReboundModel,
    /// Tangential restitution `e` at the bed (Eq. 4).
    pub bed_tangential: f64,
    /// Normal restitution `f` at the bed (Eq. 4).
    pub bed_normal: f64,
    /// Protrusion height `Δ_b`, m (Eq. 6).
    pub protrusion: f64,
    /// Tangential restitution `e_p` between grains (Eq. 12).
    pub particle_tangential: f64,
    /// Normal restitution `f_p` between grains (Eq. 12).
    pub particle_normal: f64,
    /// Pick-up velocity, m/s (MODEL.md §7).
    pub pickup_u: f64,
    /// Pick-up velocity, m/s (MODEL.md §7).
    pub pickup_v: f64,
    /// Cap on the events one grain takes part in within one step.
    pub max_events_per_grain: u32,
    /// Pair search.
    pub broad_phase: BroadPhase,
}

impl Params {
    /// Derive the coefficients from the physical inputs.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        diameter: f64,
        density_ratio: f64,
        added_mass: f64,
        drag_coefficient_inf: f64,
        kinematic_viscosity: f64,
        gravity: f64,
        sin_slope: f64,
    ) -> Self {
        let virtual_mass = density_ratio + added_mass;
        let cos_slope = (1.0 - sin_slope * sin_slope).sqrt();
        Params {
            diameter,
            density_ratio,
            added_mass,
            drag_coefficient_inf,
            kinematic_viscosity,
            gravity,
            drag_factor: 0.75 / (virtual_mass * diameter),
            gravity_x: (density_ratio - 1.0) * gravity * sin_slope / virtual_mass,
            gravity_y: (density_ratio - 1.0) * gravity * cos_slope / virtual_mass,
            rebound: ReboundModel::Stochastic,
            bed_tangential: 0.75,
            bed_normal: 0.75,
            protrusion: 0.1 * diameter,
            particle_tangential: 0.8,
            particle_normal: 0.8,
            pickup_u: 0.0,
            pickup_v: 0.0,
            max_events_per_grain: 100,
            broad_phase: BroadPhase::Cells,
        }
    }
}
