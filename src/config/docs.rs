//! The field documentation `bedload config` prints, and a config written
//! as commented TOML.

use std::fmt::Write as _;

use super::*;

/// Documentation of each field (meaning, unit, MODEL.md section), in the
/// order `bedload config` prints them. Values are not repeated here: the
/// presets ([`Config::paper`]) are their one source, and `bedload config`
/// prints the paper preset's value beside each field.
pub const FIELD_DOCS: &[(&str, &str)] = &[
    ("seed", "Seed of the run's random generator (PCG64); --seed overrides it."),
    ("particle.diameter", "Grain diameter d, m (the paper's glass beads). MODEL §9. With [sediment], the mean size d_m of its classes (MODEL §18a)."),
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
    ("flow.lift", "Shear lift on a grain in free flight, both stages: \"none\" (the paper) or \"wiberg-smith\" (½ρC_L·A2·d²·(w_T² − w_B²) from the fluid velocity relative to the grain at its top and bottom, with coupling and turbulence; vertical only; MODEL §17a). Changes ū_p and so the sizing; docs/recording.md says what it costs."),
    ("flow.lift_coefficient", "Lift coefficient C_L of flow.lift, a finite number ≥ 0. Unset: 0.2 (Wiberg & Smith 1985), written into the recorded config when the lift is on. MODEL §17a."),
    ("flow.roughness", "Roughness regime of the log law: \"rough\" (fully rough, the paper; holds for k_s+ = u*·k_s/ν ≳ 70) or \"transitional\" (Colebrook & White's composite k_s' = k_s + 3.3·ν/u* in the log law of both stages, the coupled column's wall and the recorder's checks; MODEL §17b). `bedload record` prints k_s+ and k_s' and warns below 70 with \"rough\"."),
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
    ("collision.max_events_per_grain", "Cap on the events (bed, collision, segment correction) one grain takes part in within one step, against runaway loops (MODEL §5); a grain that reaches it has its further events in the step dropped, and the step is reported; with bed.exchange = \"rate\", one whose next event is a bed contact (a fine grain pinched between the bed and a coarse one) is deposited there instead of carried into the bed."),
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
    ("sediment.classes", "Graded sediment (absent: one class of particle.diameter): the size classes of the grains and the bed, `[{ diameter = …, bed_fraction = … }, …]`, 1 to 16 classes in strictly increasing diameter (m, finite, > 0); bed_fraction F_i is the fraction of the bed row's length the class covers, > 0, the fractions summing to 1 within 1e-9 (then normalised). particle.diameter is then d_m = Σ F_i·d_i (set beside the table it must equal d_m within 1e-9 relative), and so is flow.roughness_height unless set; the flow, the SPT stage and the sizing use d_m. More than one class needs bed.exchange = \"rate\". The bed row holds round(F_i·L/d_i) spheres of each class (at least one) in a random order drawn from the bed's own generator. MODEL §18."),
    ("sediment.hiding", "Hiding and exposure of the per-class pick-up rate: \"egiazaroff\" (θ_c,i = θ_c·ξ_i, Egiazaroff's ξ_i for d_i/d_m' ≥ 0.4 and Ashida & Michiue's 0.85·d_m'/d_i below; fine grains sheltered, coarse ones exposed) or \"none\" (ξ_i = 1). MODEL §18c."),
];

impl Config {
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
                let absent = (sec == "scaled" && self.scaled.is_none())
                    || (sec == "sediment" && self.sediment.is_none());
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
