//! The run's parameters: one TOML structure in SI units, built from a preset,
//! an optional user file and `--set key=value` overrides, validated before
//! any simulation starts.

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use crate::formulas::{
    grain_time_scale, shear_velocity_of_shields, stokes_response_time, LogLaw, PickupRate,
    TransportFormula,
};

pub mod reference;

/// Every parameter of MODEL.md. Each field's doc gives its meaning and
/// unit, [`FIELD_DOCS`] the text `bedload config` prints (with the MODEL.md
/// section); the values are the presets' alone ([`Config::paper`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Seed of the run's random generator (PCG64).
    pub seed: u64,
    /// The grains.
    pub particle: ParticleConfig,
    /// The fluid.
    pub fluid: FluidConfig,
    /// The flow (§2).
    pub flow: FlowConfig,
    /// The bed and bed contacts (§4).
    pub bed: BedConfig,
    /// Particle–particle collisions (§5).
    pub collision: CollisionConfig,
    /// Pick-up after a stop (§7).
    pub pickup: PickupConfig,
    /// Time stepping (§3).
    pub time: TimeConfig,
    /// SPT stage (§8.1).
    pub spt: SptConfig,
    /// Sizing of the control volume (§8.2).
    pub sizing: SizingConfig,
    /// MPT stage (§8.3).
    pub mpt: MptConfig,
    /// The recorded log.
    pub log: LogConfig,
    /// Entrainment and deposition (MODEL.md §15, with `bed.exchange =
    /// "rate"`); logs of earlier versions have no such table and read as
    /// the preset's values.
    #[serde(default = "ExchangeConfig::nakagawa_tsujimoto")]
    pub exchange: ExchangeConfig,
    /// A case stated by `d` and the Shields number alone (preset `scaled`):
    /// when present, the flow, the sizing's `τ*`, the lengths and the times
    /// are derived from it and `particle.diameter` ([`Config::apply_scaling`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scaled: Option<ScaledConfig>,
}

/// A case by grain size and Shields number: everything else is
/// the paper's case in units of `d` and of `t_g = sqrt(d/((s − 1)·g))`, so
/// every case has the paper's resolution and number of steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScaledConfig {
    /// Shields number `θ`: `u* = sqrt(θ·(s − 1)·g·d)`, and the sizing's `τ* = θ`.
    pub shields: f64,
    /// Flow depth `h/d`.
    #[serde(default = "ScaledConfig::paper_depth_d")]
    pub depth_d: f64,
    /// Nominal length `L0/d` of the control volume.
    #[serde(default = "ScaledConfig::paper_nominal_length_d")]
    pub nominal_length_d: f64,
    /// Time step `Δt/t_g`.
    #[serde(default = "ScaledConfig::paper_dt_tg")]
    pub dt_tg: f64,
    /// SPT duration in `t_g`.
    #[serde(default = "ScaledConfig::paper_spt_duration_tg")]
    pub spt_duration_tg: f64,
    /// MPT duration in `t_g`.
    #[serde(default = "ScaledConfig::paper_mpt_duration_tg")]
    pub mpt_duration_tg: f64,
}

impl ScaledConfig {
    /// The paper preset's `t_g`, s.
    fn paper_tg() -> f64 {
        let p = Config::paper();
        grain_time_scale(
            p.particle.density_ratio,
            p.fluid.gravity,
            p.particle.diameter,
        )
    }
    fn paper_depth_d() -> f64 {
        let p = Config::paper();
        p.flow.depth / p.particle.diameter
    }
    fn paper_nominal_length_d() -> f64 {
        let p = Config::paper();
        p.sizing.nominal_length / p.particle.diameter
    }
    fn paper_dt_tg() -> f64 {
        Config::paper().time.dt / Self::paper_tg()
    }
    fn paper_spt_duration_tg() -> f64 {
        Config::paper().spt.duration / Self::paper_tg()
    }
    fn paper_mpt_duration_tg() -> f64 {
        Config::paper().mpt.duration / Self::paper_tg()
    }

    /// The paper's case in units of `d` and `t_g` at the Shields number
    /// `shields`.
    pub fn paper_at(shields: f64) -> ScaledConfig {
        ScaledConfig {
            shields,
            depth_d: Self::paper_depth_d(),
            nominal_length_d: Self::paper_nominal_length_d(),
            dt_tg: Self::paper_dt_tg(),
            spt_duration_tg: Self::paper_spt_duration_tg(),
            mpt_duration_tg: Self::paper_mpt_duration_tg(),
        }
    }
}

/// The fields a scaled case derives ([`Config::apply_scaling`]): setting one
/// of them beside `[scaled]` is an error naming it.
/// How a grain rebounds from the bed (MODEL.md §4; `bed.rebound`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReboundModel {
    /// The paper's random hypothetical repulsive plane (Eq. 5, `ξ0` drawn).
    Stochastic,
    /// The true tangent plane of the bed sphere hit (comparison only).
    Geometric,
}

/// How pairs of grains are found that may touch in a step
/// (`collision.broad_phase`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BroadPhase {
    /// A periodic cell list along x: cost per grain flat in N.
    Cells,
    /// Every pair (for checking the cell list).
    AllPairs,
}

/// The column's wall and height of a config's flow (MODEL.md §12), for
/// validation: `z0 = k_s·exp(−κ·A_r)`, `H = h − z0`.
struct ColumnExtent {
    z0: f64,
    height: f64,
}

impl ColumnExtent {
    fn of(c: &Config) -> ColumnExtent {
        let z0 = c.flow().roughness_length();
        ColumnExtent {
            z0,
            height: c.flow.depth - z0,
        }
    }
}

pub const SCALED_DERIVED: &[(&str, &str)] = &[
    ("flow.shear_velocity", "scaled.shields"),
    ("flow.depth", "scaled.depth_d"),
    ("flow.roughness_height", "particle.diameter (k_s = d)"),
    (
        "flow.energy_slope",
        "scaled.shields and scaled.depth_d (I_e = u*²/(g·h))",
    ),
    (
        "flow.bulk_velocity",
        "scaled.shields and scaled.depth_d (the log law's depth mean)",
    ),
    ("sizing.tau_star", "scaled.shields"),
    ("sizing.nominal_length", "scaled.nominal_length_d"),
    ("time.dt", "scaled.dt_tg"),
    ("spt.duration", "scaled.spt_duration_tg"),
    ("mpt.duration", "scaled.mpt_duration_tg"),
];

/// The grains (§3, §9).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticleConfig {
    /// Diameter `d`, m.
    pub diameter: f64,
    /// Specific density `σ/ρ`.
    pub density_ratio: f64,
    /// `C_D∞` of Eq. 3 (0.4 sphere, 2.0 natural sand).
    pub drag_coefficient_inf: f64,
    /// Added-mass coefficient `C_M`.
    pub added_mass_coefficient: f64,
    /// `sin θ` of the bed slope in the equations of motion (may be set to I_e).
    pub slope: f64,
}

/// The fluid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidConfig {
    /// Kinematic viscosity `ν`, m²/s.
    pub kinematic_viscosity: f64,
    /// Gravitational acceleration `g`, m/s².
    pub gravity: f64,
    /// Density `ρ`, kg/m³: turns the column's stresses into Pa (§12).
    pub density: f64,
}

/// Interphase momentum transfer (MODEL.md §12).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CouplingMode {
    /// Clear water: the grains do not act on the flow (the paper).
    None,
    /// The grains' drag is the momentum sink of a 1-D fluid column (MPT).
    TwoWay,
}

/// Turbulent fluctuations seen by the grains (MODEL.md §13).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TurbulenceMode {
    /// No fluctuations (the paper).
    None,
    /// A Langevin process per grain with Nezu & Nakagawa's intensities.
    Langevin,
}

/// Flow profile (§2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ProfileShape {
    /// Clear-water log law.
    Log,
}

/// The flow (§2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlowConfig {
    /// Profile: only "log" now.
    pub profile: ProfileShape,
    /// Shear velocity `u*`, m/s.
    pub shear_velocity: f64,
    /// Flow depth `h`, m.
    pub depth: f64,
    /// Von Kármán constant `κ`.
    pub kappa: f64,
    /// Log-law constant `A_r`.
    pub log_law_constant: f64,
    /// Roughness height `k_s`, m.
    pub roughness_height: f64,
    /// Depth of the log-law zero level `y0` below the crests, in units of d.
    pub zero_level: f64,
    /// Energy slope `I_e`, for the consistency checks.
    pub energy_slope: f64,
    /// Bulk mean velocity `U_m`, m/s, for the consistency checks.
    pub bulk_velocity: f64,
    /// "none" (paper) or "two-way" (§12).
    pub coupling: CouplingMode,
    /// Column cells per grain diameter `c` (§12).
    pub cells_per_d: f64,
    /// Steps between column updates (§12).
    pub fluid_every: u32,
    /// "none" (paper) or "langevin" (§13).
    pub turbulence: TurbulenceMode,
}

/// The bed (§4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BedConfig {
    /// "stochastic" (paper) or "geometric".
    pub rebound: ReboundModel,
    /// Tangential restitution `e`.
    pub restitution_tangential: f64,
    /// Normal restitution `f`.
    pub restitution_normal: f64,
    /// Protrusion height `Δ_b/d` of Eq. 6.
    pub protrusion: f64,
    /// How the MPT stage's grains leave and join the flow: "immediate"
    /// (§7, the paper; absent in logs of earlier versions) or "rate" (§15).
    #[serde(default)]
    pub exchange: ExchangeMode,
}

/// How grains leave and join the flow in the MPT stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ExchangeMode {
    /// §7: a stopped grain is picked up at once; `N` stays the sizing's.
    #[default]
    Immediate,
    /// §15: a stopped grain is deposited; grains are entrained from the bed
    /// at the pick-up rate.
    Rate,
}

/// Entrainment from the bed (MODEL.md §15): Nakagawa & Tsujimoto's pick-up
/// rate and the cap on `N`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExchangeConfig {
    /// `F0` of the pick-up rate.
    pub f0: f64,
    /// `k_p` of the pick-up rate.
    pub k_p: f64,
    /// Critical Shields number `θ_c` of the pick-up rate.
    pub theta_c: f64,
    /// Exponent `m` of the pick-up rate.
    pub m: f64,
    /// Most grains in motion (unset: `4·n_b`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_particles: Option<u32>,
}

impl ExchangeConfig {
    /// The pick-up law of these coefficients (MODEL.md §15).
    pub fn pickup_rate(&self) -> PickupRate {
        PickupRate {
            f0: self.f0,
            k_p: self.k_p,
            theta_c: self.theta_c,
            m: self.m,
        }
    }

    /// Nakagawa & Tsujimoto (1980), the presets' values (MODEL.md §15).
    pub fn nakagawa_tsujimoto() -> ExchangeConfig {
        ExchangeConfig {
            f0: 0.03,
            k_p: 0.7,
            theta_c: 0.05,
            m: 3.0,
            max_particles: None,
        }
    }
}

/// Particle collisions (§5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollisionConfig {
    /// Tangential restitution `e_p`.
    pub restitution_tangential: f64,
    /// Normal restitution `f_p`.
    pub restitution_normal: f64,
    /// Cap on the events one grain takes part in within one step.
    pub max_events_per_grain: u32,
    /// Pair search: "cells" or "all-pairs" (for checking).
    pub broad_phase: BroadPhase,
}

/// Pick-up (§7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PickupConfig {
    /// Streamwise pick-up velocity, in units of u* (an assumption).
    pub u: f64,
    /// Upward pick-up velocity, in units of u* (an assumption).
    pub v: f64,
}

/// Time stepping (§3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeConfig {
    /// Time step `Δt`, s.
    pub dt: f64,
}

/// SPT stage (§8.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SptConfig {
    /// Simulated duration, s.
    pub duration: f64,
}

/// Sizing (§8.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SizingConfig {
    /// "meyer-peter-muller" (paper) or "wong-parker".
    pub formula: TransportFormula,
    /// Shields number `τ*` used for the sizing.
    pub tau_star: f64,
    /// Nominal length `L0` of the control volume, m.
    pub nominal_length: f64,
    /// Number of grains `N`, overriding the sizing (unset: sized).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub n_particles: Option<u32>,
    /// Length `L` of the control volume, m, a whole number of d (unset: sized).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub length: Option<f64>,
}

/// MPT stage (§8.3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MptConfig {
    /// Simulated duration, s.
    pub duration: f64,
}

/// The recorded log (LOG-FORMAT.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LogConfig {
    /// Message encoding of the data channels: "msgpack" or "json".
    #[serde(default)]
    pub encoding: crate::log::encoding::Encoding,
    /// Write the Foxglove scene channels.
    pub scene: bool,
    /// One scene frame every this many steps.
    pub scene_every: u32,
    /// Draw each grain's id as a text label in the viewer frames.
    pub scene_labels: bool,
    /// Chunk size before compression, bytes.
    pub chunk_size: u64,
    /// Longest span of simulated time one chunk holds, s.
    pub chunk_span: f64,
    /// zstd compression level, -7 to -1 (fast) or 1 to 19.
    pub compression_level: i32,
    /// One `/mpt/flow` message every this many steps, coupled runs.
    pub flow_every: u32,
}

impl LogConfig {
    /// The log writer's options.
    pub fn writer_options(&self) -> crate::log::writer::WriterOptions {
        crate::log::writer::WriterOptions {
            library: crate::software(),
            chunk_size: self.chunk_size,
            chunk_span: crate::log::topics::time_to_nanos(self.chunk_span),
            compression_level: self.compression_level,
        }
    }
}

/// Documentation of each field (meaning, unit, MODEL.md section), in the
/// order `bedload config` prints them. Values are not repeated here: the
/// presets ([`Config::paper`]) are their one source, and `bedload config`
/// prints the paper preset's value beside each field.
pub const FIELD_DOCS: &[(&str, &str)] = &[
    ("seed", "Seed of the run's random generator (PCG64); --seed overrides it."),
    ("particle.diameter", "Grain diameter d, m (the paper's glass beads). MODEL §9."),
    ("particle.density_ratio", "Specific density s = σ/ρ. MODEL §3."),
    ("particle.drag_coefficient_inf", "C_D∞ of Eq. 3: 0.4 sphere, 2.0 natural sand."),
    ("particle.added_mass_coefficient", "Added-mass coefficient C_M. MODEL §3."),
    ("particle.slope", "sin θ of the bed slope in Eqs. 1-2 (the paper has no slope term; may be set to I_e). Must be in (-1, 1)."),
    ("fluid.kinematic_viscosity", "Kinematic viscosity ν, m²/s."),
    ("fluid.gravity", "Gravitational acceleration g, m/s²."),
    ("fluid.density", "Fluid density ρ, kg/m³, turning the coupled column's stresses into Pa (MODEL §12)."),
    ("flow.profile", "Flow profile: \"log\" (clear-water log law, MODEL §2) is the only one now."),
    ("flow.shear_velocity", "Shear velocity u*, m/s (Table 1)."),
    ("flow.depth", "Flow depth h above the log-law zero level, m (Table 1)."),
    ("flow.kappa", "Von Kármán constant κ."),
    ("flow.log_law_constant", "Log-law constant A_r of a rough wall."),
    ("flow.roughness_height", "Roughness height k_s, m. MODEL §2: k_s = d."),
    ("flow.zero_level", "Depth of the log-law zero level y0 below the crests, in units of d (MODEL §2; the paper does not state it)."),
    ("flow.energy_slope", "Energy slope I_e (Table 1). Used for the consistency checks (and for particle.slope if you set it)."),
    ("flow.bulk_velocity", "Bulk mean velocity U_m, m/s (Table 1). Used for the consistency checks."),
    ("flow.coupling", "Interphase momentum transfer in the MPT stage: \"none\" (clear water, the paper) or \"two-way\" (the grains' drag slows a 1-D mixing-length fluid column, MODEL §12; its cost is in docs/performance.md). SPT and the sizing stay in clear water."),
    ("flow.cells_per_d", "Cells of the coupled column per grain diameter d (dimensionless, ≥ 2, at most 100,000 cells in the column). MODEL §12."),
    ("flow.fluid_every", "Steps between updates of the coupled column (Δt_f = fluid_every·Δt), a whole number ≥ 1. MODEL §12."),
    ("flow.turbulence", "Turbulent fluctuations seen by the grains, both stages: \"none\" (the paper; draws nothing) or \"langevin\" (Nezu & Nakagawa intensities, Reynolds-stress correlation, Lagrangian time scale; MODEL §13). Changes ū_p and so the sizing."),
    ("bed.rebound", "Bed rebound: \"stochastic\" (random hypothetical plane, Eq. 5, the paper) or \"geometric\" (true tangent plane, for comparison). MODEL §4."),
    ("bed.restitution_tangential", "Tangential restitution e of Eq. 4, in [0, 1]."),
    ("bed.restitution_normal", "Normal restitution f of Eq. 4, in [0, 1]."),
    ("bed.protrusion", "Protrusion height Δ_b/d of Eq. 6 (dimensionless)."),
    ("bed.exchange", "How grains leave and join the flow in the MPT stage: \"immediate\" (a stopped grain is picked up at once, N stays the sizing's: the paper, MODEL §7) or \"rate\" (a stopped grain is deposited and grains are entrained from the bed at Nakagawa & Tsujimoto's pick-up rate: the bed sets N and the transport rate is a result, MODEL §15). SPT and the sizing are unchanged."),
    ("exchange.f0", "F0 of the pick-up rate p_s = F0·θ_f·(1 − k_p·θ_c/θ_f)^m·sqrt((s−1)g/d), dimensionless, > 0 (Nakagawa & Tsujimoto 1980). MODEL §15; used with bed.exchange = \"rate\"."),
    ("exchange.k_p", "k_p of the pick-up rate, dimensionless, > 0: no pick-up at θ_f ≤ k_p·θ_c. MODEL §15."),
    ("exchange.theta_c", "Critical Shields number θ_c of the pick-up rate, dimensionless, > 0. MODEL §15."),
    ("exchange.m", "Exponent m of the pick-up rate, dimensionless, > 0. MODEL §15."),
    ("exchange.max_particles", "Most grains in motion in the MPT stage (a bound of the option, not physics): an entrainment beyond it is not made and is counted as a cap hit. Unset: 4·n_b. At least the stage's initial N. MODEL §15."),
    ("collision.restitution_tangential", "Tangential restitution e_p of Eq. 12, in [0, 1]."),
    ("collision.restitution_normal", "Normal restitution f_p of Eq. 12, in [0, 1]."),
    ("collision.max_events_per_grain", "Cap on the events (bed, collision, segment correction) one grain takes part in within one step, against runaway loops (MODEL §5); a grain that reaches it has its further events in the step dropped, and the step is reported."),
    ("collision.broad_phase", "Pair search: \"cells\" (periodic cell list along x, cost per grain flat in N) or \"all-pairs\" (same results, for checking)."),
    ("pickup.u", "Streamwise pick-up velocity after a stop, in units of u* (MODEL §7; an assumption, the paper does not state it)."),
    ("pickup.v", "Upward pick-up velocity after a stop, in units of u* (MODEL §7; an assumption). Must be > 0."),
    ("time.dt", "Time step Δt, s."),
    ("spt.duration", "Simulated duration of the single-particle (SPT) stage, s."),
    ("sizing.formula", "Transport formula for the sizing: \"meyer-peter-muller\" (paper, q* = 8(τ*-0.047)^1.5) or \"wong-parker\" (q* = 3.97(τ*-0.0495)^1.5). MODEL §8.2."),
    ("sizing.tau_star", "Shields number τ* used for the sizing (Table 1)."),
    ("sizing.nominal_length", "Nominal length L0 of the control volume, m."),
    ("sizing.n_particles", "Number of grains N, overriding the sizing (--particles). At least 2. Unset: sized."),
    ("sizing.length", "Length L of the control volume, m, a whole number of d, at least 2 d (--length). Unset: sized."),
    ("mpt.duration", "Simulated duration of the multiple-particle (MPT) stage, s."),
    ("log.encoding", "Message encoding of the data channels (state, events, flow): \"msgpack\" (MessagePack maps) or \"json\" (JSON objects), same field names and JSON Schemas. Foxglove and Lichtblick decode only json (docs/viewers.md); `bedload convert` re-encodes a recorded log."),
    ("log.scene", "Write the Foxglove SceneUpdate channels for viewers."),
    ("log.scene_every", "One scene frame every this many steps (5: 100 frames per simulated second at Δt = 0.002 s)."),
    ("log.scene_labels", "Draw each grain's id as a text label above it in the viewer frames. Off, the id is still the entity id (`grain/ID`) and its metadata, shown by the viewer for a selected grain; labels add 75 % to the frames' uncompressed bytes and about 10 % to the recording time of the paper run."),
    ("log.chunk_size", "MCAP chunk size before compression, bytes."),
    ("log.chunk_span", "Longest span of simulated time one chunk holds, s: a chunk closes at log.chunk_size or when the next message is this much later than its first, never on the wall clock (same seed and config, same bytes). A killed run loses at most its open chunks and the one or two closed ones not yet written."),
    ("log.flow_every", "One /mpt/flow message (the coupled column) every this many steps, a multiple of flow.fluid_every (LOG-FORMAT.md)."),
    ("log.compression_level", "zstd compression level: -7 to -1 (zstd's fast levels) or 1 to 19. The state data is nearly incompressible and the viewer frames compress 20× at any level; level 1 makes the paper log 7 % smaller but records it 1.2× slower than -3."),
    ("scaled.shields", "A case stated by d and the Shields number θ alone (preset `scaled`; absent otherwise): u* = sqrt(θ·(s−1)·g·d) and the sizing's τ* = θ, k_s = d, and the depth, nominal length, Δt and durations below in units of d and t_g = sqrt(d/((s−1)·g)), so every d has the paper's resolution and number of steps. The fields it derives (flow.shear_velocity, flow.depth, flow.roughness_height, flow.energy_slope, flow.bulk_velocity, sizing.tau_star, sizing.nominal_length, time.dt, spt.duration, mpt.duration) cannot be set beside it. Must exceed the sizing formula's threshold (0.047 for MPM). docs/validation.md."),
    ("scaled.depth_d", "Flow depth h/d of a scaled case (paper: 15.125), at least 2."),
    ("scaled.nominal_length_d", "Nominal length L0/d of a scaled case's control volume (paper: 50), at least 2."),
    ("scaled.dt_tg", "Time step Δt/t_g of a scaled case (paper: 0.1253), in (0, 0.5]; Δt must also stay below the grain's Stokes response time (s + C_M)·d²/(18ν)."),
    ("scaled.spt_duration_tg", "SPT duration of a scaled case in t_g (paper: 12,528 t_g = 200 s)."),
    ("scaled.mpt_duration_tg", "MPT duration of a scaled case in t_g (paper: 6,264 t_g = 100 s)."),
];

/// The built-in presets.
pub const PRESETS: &[(&str, &str)] = &[
    (
        "paper",
        "The paper's case (MODEL §9): SPT 200 s, MPM sizing, MPT 100 s.",
    ),
    (
        "short",
        "The paper's physics with SPT 20 s and MPT 10 s: a quick look.",
    ),
    (
        "coupled",
        "The paper's case with the two-way coupled flow column in MPT (MODEL §12).",
    ),
    (
        "turbulent",
        "The paper's case with Langevin turbulent fluctuations (MODEL §13).",
    ),
    (
        "combined",
        "The paper's case with both: coupled column and turbulence (MODEL §12–§13).",
    ),
    (
        "exchange",
        "The paper's case with entrainment and deposition: the bed sets N in MPT (MODEL §15).",
    ),
    (
        "exchange-coupled",
        "The exchange preset with the two-way coupled column: θ_f from the column's τ_w (MODEL §12, §15).",
    ),
    (
        "scaled",
        "A case by d and θ alone (set particle.diameter and scaled.shields): the paper's case in units of d and t_g, u* from θ and τ* = θ (default θ = 0.2143, Table 1's u*).",
    ),
];

/// Keys of earlier versions, with what replaced them: named in the error so an
/// old config is mended in one edit.
const RENAMED: &[(&str, &str)] = &[(
    "log.chunk_interval",
    "replaced by `log.chunk_span`, in seconds of simulated time, so that chunks \
     no longer depend on the machine's speed",
)];

impl Config {
    /// The paper's case, MODEL.md §9.
    pub fn paper() -> Config {
        Config {
            seed: 1,
            particle: ParticleConfig {
                diameter: 0.004,
                density_ratio: 2.60,
                drag_coefficient_inf: 0.4,
                added_mass_coefficient: 0.5,
                slope: 0.0,
            },
            fluid: FluidConfig {
                kinematic_viscosity: 1.0e-6,
                gravity: 9.81,
                density: 1000.0,
            },
            flow: FlowConfig {
                profile: ProfileShape::Log,
                shear_velocity: 0.116,
                depth: 0.0605,
                kappa: 0.4,
                log_law_constant: 8.5,
                roughness_height: 0.004,
                zero_level: 0.25,
                energy_slope: 0.02,
                bulk_velocity: 1.364,
                coupling: CouplingMode::None,
                cells_per_d: 20.0,
                fluid_every: 5,
                turbulence: TurbulenceMode::None,
            },
            bed: BedConfig {
                rebound: ReboundModel::Stochastic,
                restitution_tangential: 0.75,
                restitution_normal: 0.75,
                protrusion: 0.1,
                exchange: ExchangeMode::Immediate,
            },
            collision: CollisionConfig {
                restitution_tangential: 0.8,
                restitution_normal: 0.8,
                max_events_per_grain: 100,
                broad_phase: BroadPhase::Cells,
            },
            pickup: PickupConfig { u: 0.0, v: 1.0 },
            time: TimeConfig { dt: 0.002 },
            spt: SptConfig { duration: 200.0 },
            sizing: SizingConfig {
                formula: TransportFormula::MeyerPeterMuller,
                tau_star: 0.16,
                nominal_length: 0.2,
                n_particles: None,
                length: None,
            },
            mpt: MptConfig { duration: 100.0 },
            log: LogConfig {
                encoding: crate::log::encoding::Encoding::Msgpack,
                scene: true,
                scene_every: 5,
                scene_labels: false,
                chunk_size: 1 << 20,
                chunk_span: 10.0,
                compression_level: -3,
                flow_every: 50,
            },
            exchange: ExchangeConfig::nakagawa_tsujimoto(),
            scaled: None,
        }
    }

    /// Derive a scaled case's fields from `[scaled]` and `particle.diameter`
    /// (nothing without `[scaled]`): `u* = sqrt(θ·(s − 1)·g·d)`,
    /// `τ* = θ`, `k_s = d`, `h`, `L0` in d, `Δt` and the durations in
    /// `t_g`, and the Table 1 consistency inputs of uniform flow
    /// (`I_e = u*²/(g·h)`, `U_m` the log law's depth mean).
    pub fn apply_scaling(&mut self) {
        let Some(sc) = self.scaled.clone() else {
            return;
        };
        let (d, s, g) = (
            self.particle.diameter,
            self.particle.density_ratio,
            self.fluid.gravity,
        );
        let t_g = grain_time_scale(s, g, d);
        self.flow.shear_velocity = shear_velocity_of_shields(sc.shields, s, g, d);
        self.flow.depth = sc.depth_d * d;
        self.flow.roughness_height = d;
        self.flow.energy_slope =
            self.flow.shear_velocity * self.flow.shear_velocity / (g * self.flow.depth);
        self.sizing.tau_star = sc.shields;
        self.sizing.nominal_length = sc.nominal_length_d * d;
        self.time.dt = sc.dt_tg * t_g;
        self.spt.duration = sc.spt_duration_tg * t_g;
        self.mpt.duration = sc.mpt_duration_tg * t_g;
        self.flow.bulk_velocity = self.flow().depth_mean_velocity();
    }

    /// `scaled.*`, before the fields are derived from it.
    fn validate_scaled(&self) -> Result<(), ConfigError> {
        let Some(sc) = &self.scaled else {
            return Ok(());
        };
        let finite = |field: &str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(out_of_range(field, v, "a finite number"))
            }
        };
        finite("scaled.shields", sc.shields)?;
        // the sizing's threshold is checked on τ* = θ (validate_stages)
        positive("scaled.shields", sc.shields)?;
        finite("scaled.depth_d", sc.depth_d)?;
        above(
            "scaled.depth_d",
            sc.depth_d,
            2.0 - f64::EPSILON,
            "a depth of at least 2 d (the flow must be deeper than a grain resting on the bed)",
        )?;
        finite("scaled.nominal_length_d", sc.nominal_length_d)?;
        above(
            "scaled.nominal_length_d",
            sc.nominal_length_d,
            2.0 - f64::EPSILON,
            "a length of at least 2 d",
        )?;
        if !(sc.dt_tg > 0.0 && sc.dt_tg <= 0.5) {
            return Err(out_of_range(
                "scaled.dt_tg",
                sc.dt_tg,
                "a time step in (0, 0.5] t_g (a saltation lasts about 8 t_g)",
            ));
        }
        for (field, v) in [
            ("scaled.spt_duration_tg", sc.spt_duration_tg),
            ("scaled.mpt_duration_tg", sc.mpt_duration_tg),
        ] {
            finite(field, v)?;
            if v < sc.dt_tg {
                return Err(out_of_range(
                    field,
                    v,
                    &format!("a duration ≥ scaled.dt_tg = {} t_g", sc.dt_tg),
                ));
            }
        }
        Ok(())
    }

    /// A built-in preset by name.
    pub fn preset(name: &str) -> Result<Config, ConfigError> {
        match name {
            "paper" => Ok(Config::paper()),
            "short" => {
                let mut c = Config::paper();
                c.spt.duration = 20.0;
                c.mpt.duration = 10.0;
                Ok(c)
            }
            "exchange" | "exchange-coupled" => {
                let mut c = Config::paper();
                c.bed.exchange = ExchangeMode::Rate;
                if name == "exchange-coupled" {
                    c.flow.coupling = CouplingMode::TwoWay;
                }
                Ok(c)
            }
            "scaled" => {
                let mut c = Config::paper();
                let p = &c;
                let theta = crate::formulas::shields_number(
                    p.flow.shear_velocity,
                    p.particle.density_ratio,
                    p.fluid.gravity,
                    p.particle.diameter,
                );
                c.scaled = Some(ScaledConfig::paper_at(theta));
                c.apply_scaling();
                Ok(c)
            }
            "coupled" | "turbulent" | "combined" => {
                let mut c = Config::paper();
                if name != "turbulent" {
                    c.flow.coupling = CouplingMode::TwoWay;
                }
                if name != "coupled" {
                    c.flow.turbulence = TurbulenceMode::Langevin;
                }
                Ok(c)
            }
            _ => Err(ConfigError::UnknownPreset(name.to_string())),
        }
    }

    /// The flow of this config.
    pub fn flow(&self) -> LogLaw {
        match self.flow.profile {
            ProfileShape::Log => LogLaw::new(
                self.flow.shear_velocity,
                self.flow.kappa,
                self.flow.log_law_constant,
                self.flow.roughness_height,
                self.particle.diameter,
                self.flow.zero_level,
                self.flow.depth,
            ),
        }
    }

    /// Build a config: a preset, then a TOML file's tables merged over it,
    /// then `key=value` overrides; then validate.
    pub fn build(
        preset: &str,
        file: Option<(&str, &str)>,
        overrides: &[String],
    ) -> Result<Config, ConfigError> {
        let base = Config::preset(preset)?;
        let mut table =
            toml::Table::try_from(&base).map_err(|e| ConfigError::Internal(e.to_string()))?;
        // the dotted keys the user set, file then overrides
        let mut user_keys: Vec<(String, &str)> = Vec::new();
        if let Some((path, text)) = file {
            let user: toml::Table =
                text.parse()
                    .map_err(|e: toml::de::Error| ConfigError::Toml {
                        path: path.to_string(),
                        message: e.to_string(),
                    })?;
            for key in dotted_keys("", &user) {
                user_keys.push((key, path));
            }
            merge(&mut table, user);
        }
        for o in overrides {
            apply_override(&mut table, o)?;
            if let Some((key, _)) = o.split_once('=') {
                user_keys.push((key.trim().to_string(), "--set"));
            }
        }
        check_finite("", &toml::Value::Table(table.clone()))?;
        let config: Config =
            serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
                let field = e.path().to_string();
                let mut message = e.inner().to_string();
                if let Some((_, hint)) = RENAMED.iter().find(|(old, _)| *old == field) {
                    message = format!("{message} ({hint})");
                }
                ConfigError::Field { field, message }
            })?;
        let mut config = config;
        if config.scaled.is_some() {
            if let Some((key, from, source)) = user_keys.iter().find_map(|(key, source)| {
                SCALED_DERIVED
                    .iter()
                    .find(|(derived, _)| derived == key)
                    .map(|(k, from)| (*k, *from, *source))
            }) {
                return Err(ConfigError::Field {
                    field: key.to_string(),
                    message: format!(
                        "set in {source}, but a scaled case ([scaled], preset `scaled`) derives it from {from}; set that instead, or use a preset without [scaled]"
                    ),
                });
            }
            config.validate_scaled()?;
            config.apply_scaling();
        }
        config.validate()?;
        Ok(config)
    }

    /// Range checks of every field (MODEL.md).
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.validate_scaled()?;
        self.validate_grains_and_fluid()?;
        self.validate_flow()?;
        self.validate_contacts()?;
        self.validate_stages()?;
        self.validate_exchange()?;
        self.validate_log()
    }

    /// `exchange.*` (MODEL.md §15).
    fn validate_exchange(&self) -> Result<(), ConfigError> {
        let x = &self.exchange;
        for (field, v) in [
            ("exchange.f0", x.f0),
            ("exchange.k_p", x.k_p),
            ("exchange.theta_c", x.theta_c),
            ("exchange.m", x.m),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(out_of_range(field, v, "a finite number > 0"));
            }
        }
        if let Some(cap) = x.max_particles {
            // the sized N is checked when the MPT stage starts
            let n = self.sizing.n_particles.unwrap_or(1);
            if cap < n {
                return Err(ConfigError::OutOfRange {
                    field: "exchange.max_particles".into(),
                    value: cap.to_string(),
                    allowed: format!(
                        "at least the MPT stage's initial N ({n}, sizing.n_particles)"
                    ),
                });
            }
        }
        Ok(())
    }

    /// `particle.*`, `fluid.*`.
    fn validate_grains_and_fluid(&self) -> Result<(), ConfigError> {
        positive("particle.diameter", self.particle.diameter)?;
        above(
            "particle.density_ratio",
            self.particle.density_ratio,
            1.0,
            "a number > 1 (grains heavier than the fluid)",
        )?;
        non_negative(
            "particle.drag_coefficient_inf",
            self.particle.drag_coefficient_inf,
        )?;
        non_negative(
            "particle.added_mass_coefficient",
            self.particle.added_mass_coefficient,
        )?;
        if self.particle.slope.abs() >= 1.0 {
            return Err(out_of_range(
                "particle.slope",
                self.particle.slope,
                "sin θ in (-1, 1)",
            ));
        }
        positive("fluid.kinematic_viscosity", self.fluid.kinematic_viscosity)?;
        positive("fluid.gravity", self.fluid.gravity)
    }

    /// `flow.*` (MODEL.md §2).
    fn validate_flow(&self) -> Result<(), ConfigError> {
        positive("flow.shear_velocity", self.flow.shear_velocity)?;
        positive("flow.depth", self.flow.depth)?;
        positive("flow.kappa", self.flow.kappa)?;
        positive("flow.roughness_height", self.flow.roughness_height)?;
        non_negative("flow.zero_level", self.flow.zero_level)?;
        non_negative("flow.energy_slope", self.flow.energy_slope)?;
        positive("flow.bulk_velocity", self.flow.bulk_velocity)
    }

    /// `bed.*`, `collision.*`, `pickup.*` (MODEL.md §4, §5, §7).
    fn validate_contacts(&self) -> Result<(), ConfigError> {
        unit_interval(
            "bed.restitution_tangential",
            self.bed.restitution_tangential,
        )?;
        unit_interval("bed.restitution_normal", self.bed.restitution_normal)?;
        non_negative("bed.protrusion", self.bed.protrusion)?;
        unit_interval(
            "collision.restitution_tangential",
            self.collision.restitution_tangential,
        )?;
        unit_interval(
            "collision.restitution_normal",
            self.collision.restitution_normal,
        )?;
        if self.collision.max_events_per_grain == 0 {
            return Err(out_of_range(
                "collision.max_events_per_grain",
                0.0,
                "a whole number ≥ 1",
            ));
        }
        positive("pickup.v", self.pickup.v)
    }

    /// `time.*`, `spt.*`, `sizing.*`, `mpt.*` (MODEL.md §3, §8).
    fn validate_stages(&self) -> Result<(), ConfigError> {
        let d = self.particle.diameter;
        positive("time.dt", self.time.dt)?;
        let response = stokes_response_time(
            self.particle.density_ratio,
            self.particle.added_mass_coefficient,
            d,
            self.fluid.kinematic_viscosity,
        );
        if self.time.dt > response {
            // a scaled case derives Δt from d: the grain is what is out of range
            let field = if self.scaled.is_some() {
                "particle.diameter"
            } else {
                "time.dt"
            };
            let value = if self.scaled.is_some() {
                d
            } else {
                self.time.dt
            };
            return Err(out_of_range(
                field,
                value,
                &format!(
                    "Δt = {} s at most the grain's Stokes response time (s + C_M)·d²/(18ν) = {response:.3e} s, or the explicit RK4 step of the drag is unstable{}",
                    self.time.dt,
                    if self.scaled.is_some() {
                        " (a scaled case's Δt/t_g is fixed, so d is too small for it: set a smaller scaled.dt_tg or a larger d)"
                    } else {
                        ""
                    }
                ),
            ));
        }
        at_least_dt("spt.duration", self.spt.duration, self.time.dt)?;
        at_least_dt("mpt.duration", self.mpt.duration, self.time.dt)?;
        positive("sizing.tau_star", self.sizing.tau_star)?;
        let (_, threshold) = self.sizing.formula.coefficients();
        if (self.sizing.n_particles.is_none() || self.sizing.length.is_none())
            && self.sizing.tau_star <= threshold
        {
            let field = if self.scaled.is_some() {
                "scaled.shields"
            } else {
                "sizing.tau_star"
            };
            return Err(out_of_range(
                field,
                self.sizing.tau_star,
                &format!(
                    "a Shields number above the sizing formula's threshold {threshold} ({} gives no transport at or below it, so nothing to size; or set both sizing.n_particles and sizing.length)",
                    self.sizing.formula.name()
                ),
            ));
        }
        if self.sizing.nominal_length < 2.0 * d {
            return Err(out_of_range(
                "sizing.nominal_length",
                self.sizing.nominal_length,
                &format!("a length ≥ 2 d = {} m", 2.0 * d),
            ));
        }
        if let Some(n) = self.sizing.n_particles {
            if n < 2 {
                return Err(out_of_range(
                    "sizing.n_particles",
                    f64::from(n),
                    "a whole number ≥ 2",
                ));
            }
        }
        if let Some(l) = self.sizing.length {
            check_length("sizing.length", l, d)?;
            if let Some(n) = self.sizing.n_particles {
                // N grains must fit side by side above the bed at least
                let spacings = (l / d).round();
                if f64::from(n) > 4.0 * spacings {
                    return Err(ConfigError::OutOfRange {
                        field: "sizing.n_particles".into(),
                        value: n.to_string(),
                        allowed: format!(
                            "at most 4 grains per bed spacing for sizing.length = {l} m ({spacings} spacings): at most {}",
                            4.0 * spacings
                        ),
                    });
                }
            }
        }
        Ok(())
    }

    /// `log.*` (LOG-FORMAT.md), and the flow options that depend on it.
    fn validate_log(&self) -> Result<(), ConfigError> {
        self.validate_flow_options()?;
        if self.log.scene_every == 0 {
            return Err(out_of_range("log.scene_every", 0.0, "a whole number ≥ 1"));
        }
        if self.log.chunk_size < 1024 {
            return Err(out_of_range(
                "log.chunk_size",
                self.log.chunk_size as f64,
                "at least 1024 bytes",
            ));
        }
        positive("log.chunk_span", self.log.chunk_span)?;
        if !(-7..=19).contains(&self.log.compression_level) || self.log.compression_level == 0 {
            return Err(out_of_range(
                "log.compression_level",
                f64::from(self.log.compression_level),
                "a whole number from -7 to -1 (zstd's fast levels) or 1 to 19",
            ));
        }
        Ok(())
    }

    /// The options of MODEL.md §12–§13 and `log.flow_every`.
    fn validate_flow_options(&self) -> Result<(), ConfigError> {
        positive("fluid.density", self.fluid.density)?;
        if self.flow.cells_per_d < 2.0 {
            return Err(out_of_range(
                "flow.cells_per_d",
                self.flow.cells_per_d,
                "a number ≥ 2 (cells per grain diameter)",
            ));
        }
        if self.flow.fluid_every == 0 {
            return Err(out_of_range("flow.fluid_every", 0.0, "a whole number ≥ 1"));
        }
        if self.log.flow_every == 0 || self.log.flow_every % self.flow.fluid_every != 0 {
            return Err(out_of_range(
                "log.flow_every",
                f64::from(self.log.flow_every),
                &format!(
                    "a whole multiple of flow.fluid_every = {}",
                    self.flow.fluid_every
                ),
            ));
        }
        if self.flow.coupling == CouplingMode::TwoWay {
            let d = self.particle.diameter;
            // the column's wall and height (MODEL §12: z0 = k_s·exp(−κ·A_r), H = h − z0)
            let grid = ColumnExtent::of(self);
            if grid.height <= 0.0 {
                return Err(out_of_range(
                    "flow.depth",
                    self.flow.depth,
                    &format!("a depth above the column's wall z0 = {} m", grid.z0),
                ));
            }
            let cells = grid.height / (d / self.flow.cells_per_d);
            if cells > 100_000.0 {
                return Err(out_of_range(
                    "flow.cells_per_d",
                    self.flow.cells_per_d,
                    &format!("at most {:.0} (the column would have {cells:.0} cells; the limit is 100,000)", 100_000.0 * d / grid.height),
                ));
            }
            if self.flow.zero_level * d <= grid.z0 {
                return Err(out_of_range(
                    "flow.zero_level",
                    self.flow.zero_level,
                    &format!(
                        "with flow.coupling = \"two-way\", a zero level deeper than the wall height z0 = k_s·exp(−κ·A_r) = {} d below the crests (the column's wall must lie below the crests)",
                        grid.z0 / d
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Table 1 consistency (MODEL.md §9): each derived value beside its input,
    /// and whether they differ by more than 10 %.
    pub fn consistency_checks(&self) -> Vec<ConsistencyCheck> {
        let s = self.particle.density_ratio;
        let g = self.fluid.gravity;
        let d = self.particle.diameter;
        let u_star = self.flow.shear_velocity;
        let checks = [
            (
                "u* (flow.shear_velocity)",
                "sqrt(g·h·I_e)",
                u_star,
                (g * self.flow.depth * self.flow.energy_slope).sqrt(),
                "m/s",
            ),
            (
                "τ* (sizing.tau_star)",
                "u*²/((s−1)·g·d)",
                self.sizing.tau_star,
                u_star * u_star / ((s - 1.0) * g * d),
                "",
            ),
            (
                "U_m (flow.bulk_velocity)",
                "depth mean of the log law",
                self.flow.bulk_velocity,
                self.flow().depth_mean_velocity(),
                "m/s",
            ),
        ];
        checks
            .into_iter()
            .map(
                |(input, derived_from, value, derived, unit)| ConsistencyCheck {
                    input,
                    derived_from,
                    value,
                    derived,
                    unit,
                    warn: (value - derived).abs() > 0.1 * derived.abs(),
                },
            )
            .collect()
    }

    /// The full config as commented TOML, the file a user copies and edits.
    pub fn to_commented_toml(&self) -> String {
        let table = toml::Table::try_from(self).expect("a config always serialises to TOML");
        let paper =
            toml::Table::try_from(Config::paper()).expect("a config always serialises to TOML");
        let mut out = String::from(
            "# bedload run configuration (all quantities SI unless the comment says otherwise).\n\
             # Pass it with `bedload record --config FILE`; `--set key=value` overrides one field.\n",
        );
        let mut section = "";
        for (path, doc) in FIELD_DOCS {
            let (sec, key) = path.rsplit_once('.').unwrap_or(("", path));
            if sec != section {
                // an optional table left out is printed commented, whole
                let absent = sec == "scaled" && self.scaled.is_none();
                let _ = write!(out, "\n{}[{sec}]\n", if absent { "# " } else { "" });
                section = sec;
            }
            let value = if sec.is_empty() {
                table.get(key)
            } else {
                table.get(sec).and_then(|t| t.get(key))
            };
            let paper = if sec.is_empty() {
                paper.get(key)
            } else {
                paper.get(sec).and_then(|t| t.get(key))
            };
            let paper = paper.map_or("unset".to_string(), render);
            let _ = writeln!(out, "# {doc} Paper preset: {paper}.");
            let derived = self.scaled.is_some() && SCALED_DERIVED.iter().any(|(k, _)| k == path);
            match value {
                Some(v) if derived => {
                    let _ = writeln!(
                        out,
                        "# {key} = {}   (derived from [scaled]; setting it is an error)",
                        render(v)
                    );
                }
                Some(v) => {
                    let _ = writeln!(out, "{key} = {}", render(v));
                }
                None => {
                    let _ = writeln!(out, "# {key} = ");
                }
            }
        }
        out
    }
}

fn render(v: &toml::Value) -> String {
    match v {
        toml::Value::Float(f) => format!("{f:?}"),
        other => other.to_string(),
    }
}

/// One Table 1 consistency check.
#[derive(Debug, Clone, PartialEq)]
pub struct ConsistencyCheck {
    /// The input checked.
    pub input: &'static str,
    /// What the others imply it to be.
    pub derived_from: &'static str,
    /// Its value.
    pub value: f64,
    /// The implied value.
    pub derived: f64,
    /// Unit.
    pub unit: &'static str,
    /// They differ by more than 10 %.
    pub warn: bool,
}

/// A config that cannot be used, naming the field, the value and what is allowed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// Unknown preset.
    #[error("unknown preset `{0}`: expected one of paper, short, coupled, turbulent, combined, exchange, exchange-coupled, scaled")]
    UnknownPreset(String),
    /// Not TOML.
    #[error("config file {path} is not valid TOML: {message}")]
    Toml {
        /// File.
        path: String,
        /// Parser message (with line and column).
        message: String,
    },
    /// Unknown key or wrong type.
    #[error("config field `{field}`: {message}")]
    Field {
        /// Dotted path.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A `--set` that is not `key=value`.
    #[error("--set `{0}`: expected key=value, e.g. mpt.duration=300")]
    BadOverride(String),
    /// A value out of range.
    #[error("config field `{field}` = {value}: expected {allowed}")]
    OutOfRange {
        /// Dotted path.
        field: String,
        /// The value given.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// Should not happen.
    #[error("internal config error: {0}")]
    Internal(String),
}

fn out_of_range(field: &str, value: f64, allowed: &str) -> ConfigError {
    ConfigError::OutOfRange {
        field: field.to_string(),
        value: value.to_string(),
        allowed: allowed.to_string(),
    }
}

fn positive(field: &str, v: f64) -> Result<(), ConfigError> {
    above(field, v, 0.0, "a number > 0")
}

fn above(field: &str, v: f64, lo: f64, allowed: &str) -> Result<(), ConfigError> {
    if v > lo {
        Ok(())
    } else {
        Err(out_of_range(field, v, allowed))
    }
}

fn non_negative(field: &str, v: f64) -> Result<(), ConfigError> {
    if v >= 0.0 {
        Ok(())
    } else {
        Err(out_of_range(field, v, "a number ≥ 0"))
    }
}

fn unit_interval(field: &str, v: f64) -> Result<(), ConfigError> {
    if (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(out_of_range(
            field,
            v,
            "a restitution coefficient in [0, 1]",
        ))
    }
}

fn at_least_dt(field: &str, v: f64, dt: f64) -> Result<(), ConfigError> {
    if v >= dt {
        Ok(())
    } else {
        Err(out_of_range(
            field,
            v,
            &format!("a duration ≥ time.dt = {dt} s"),
        ))
    }
}

/// `L ≥ 2 d` and a whole number of bed spacings.
pub fn check_length(field: &str, l: f64, d: f64) -> Result<(), ConfigError> {
    if l < 2.0 * d {
        return Err(out_of_range(
            field,
            l,
            &format!("a length ≥ 2 d = {} m", 2.0 * d),
        ));
    }
    let spacings = l / d;
    if (spacings - spacings.round()).abs() > 1e-9 * spacings {
        return Err(out_of_range(
            field,
            l,
            &format!(
                "a whole number of bed spacings d = {d} m (e.g. {} or {} m)",
                spacings.floor() * d,
                spacings.ceil() * d
            ),
        ));
    }
    Ok(())
}

/// Every leaf of `table` as a dotted key.
fn dotted_keys(prefix: &str, table: &toml::Table) -> Vec<String> {
    let mut keys = Vec::new();
    for (k, v) in table {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) => keys.extend(dotted_keys(&key, t)),
            _ => keys.push(key),
        }
    }
    keys
}

/// Recursively merge `user` over `base` (tables merge, values replace).
fn merge(base: &mut toml::Table, user: toml::Table) {
    for (k, v) in user {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(u)) => merge(b, u),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// Apply `a.b.c=value`; the value is read as TOML (number, bool, string,
/// array) and, failing that, as a bare string.
fn apply_override(table: &mut toml::Table, o: &str) -> Result<(), ConfigError> {
    let (key, raw) = o
        .split_once('=')
        .ok_or_else(|| ConfigError::BadOverride(o.to_string()))?;
    let key = key.trim();
    if key.is_empty() || key.split('.').any(str::is_empty) {
        return Err(ConfigError::BadOverride(o.to_string()));
    }
    let raw = raw.trim();
    let value = format!("v = {raw}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()));
    let mut parts: Vec<&str> = key.split('.').collect();
    let last = parts.pop().expect("split yields at least one part");
    let mut t = table;
    let mut walked = String::new();
    for p in parts {
        if !walked.is_empty() {
            walked.push('.');
        }
        walked.push_str(p);
        let entry = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = match entry {
            toml::Value::Table(t) => t,
            _ => {
                return Err(ConfigError::Field {
                    field: walked,
                    message: "is a value, not a table".into(),
                })
            }
        };
    }
    t.insert(last.to_string(), value);
    Ok(())
}

/// Reject NaN and infinities anywhere, naming the field.
fn check_finite(path: &str, v: &toml::Value) -> Result<(), ConfigError> {
    match v {
        toml::Value::Float(f) if !f.is_finite() => Err(ConfigError::OutOfRange {
            field: path.to_string(),
            value: f.to_string(),
            allowed: "a finite number".into(),
        }),
        toml::Value::Table(t) => {
            for (k, v) in t {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                check_finite(&p, v)?;
            }
            Ok(())
        }
        toml::Value::Array(a) => {
            for (i, v) in a.iter().enumerate() {
                check_finite(&format!("{path}[{i}]"), v)?;
            }
            Ok(())
        }
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::Plan;

    /// Every leaf key of a TOML table, dotted.
    fn keys(t: &toml::Table, prefix: &str, out: &mut Vec<String>) {
        for (k, v) in t {
            let path = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match v {
                toml::Value::Table(sub) => keys(sub, &path, out),
                _ => out.push(path),
            }
        }
    }

    #[test]
    fn the_documented_keys_are_exactly_the_config_keys() {
        let mut c = Config::paper();
        // the optional keys, so that they serialise too
        c.sizing.n_particles = Some(7);
        c.sizing.length = Some(0.188);
        c.exchange.max_particles = Some(188);
        c.scaled = Some(ScaledConfig::paper_at(0.2));
        let mut have = Vec::new();
        keys(&toml::Table::try_from(&c).unwrap(), "", &mut have);
        have.sort();
        let mut documented: Vec<String> = FIELD_DOCS.iter().map(|(k, _)| k.to_string()).collect();
        documented.sort();
        assert_eq!(documented, have);
        // and every documented key is printed by `bedload config`
        let text = Config::paper().to_commented_toml();
        for (k, _) in FIELD_DOCS {
            let key = k.rsplit('.').next().unwrap();
            assert!(
                text.contains(&format!("\n{key} = ")) || text.contains(&format!("# {key} = ")),
                "{k} missing from bedload config"
            );
        }
    }

    #[test]
    fn a_renamed_key_is_named_with_what_replaced_it() {
        let old = "[log]\nchunk_interval = 2.0\n";
        match Config::build("paper", Some(("old.toml", old)), &[]) {
            Err(ConfigError::Field { field, message }) => {
                assert_eq!(field, "log.chunk_interval");
                assert!(message.contains("unknown field"), "{message}");
                assert!(message.contains("`log.chunk_span`"), "{message}");
            }
            other => panic!("expected a field error, got {other:?}"),
        }
        // an unknown key that was never ours gets no hint
        match Config::build("paper", None, &["log.chunk_spam=1".to_string()]) {
            Err(ConfigError::Field { message, .. }) => assert!(!message.contains("replaced")),
            other => panic!("expected a field error, got {other:?}"),
        }
    }

    #[test]
    fn the_commented_toml_reads_back_to_the_same_config() {
        for preset in ["paper", "short"] {
            let c = Config::preset(preset).unwrap();
            let back =
                Config::build("paper", Some(("x.toml", &c.to_commented_toml())), &[]).unwrap();
            assert_eq!(back, c, "{preset}");
        }
    }

    #[test]
    fn params_take_every_value_from_the_config() {
        let mut c = Config::paper();
        c.bed.rebound = ReboundModel::Geometric;
        c.collision.broad_phase = BroadPhase::AllPairs;
        c.pickup.u = 0.5;
        c.bed.protrusion = 0.2;
        c.collision.max_events_per_grain = 7;
        let p = c.params();
        assert_eq!(p.rebound, ReboundModel::Geometric);
        assert_eq!(p.broad_phase, BroadPhase::AllPairs);
        assert_eq!(p.pickup_u, 0.5 * c.flow.shear_velocity);
        let class = p.classes.reference();
        // Eq. 6's right side with Δ_b = 0.2·d
        assert_eq!(
            class.stop_energy,
            (p.density_ratio - 1.0) * p.gravity * (0.2 * c.particle.diameter)
        );
        assert_eq!(p.max_events_per_grain, 7);
        // Eqs. 1–3 by hand: K = 0.75/((2.6 + 0.5)·0.004), G_y = 1.6·9.81/3.1
        assert!((class.motion.drag_factor - 0.75 / (3.1 * 0.004)).abs() < 1e-12);
        assert!((class.motion.gravity_y - 1.6 * 9.81 / 3.1).abs() < 1e-12);
        assert_eq!(class.motion.gravity_x, 0.0);
    }
}
