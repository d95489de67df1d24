//! The recorder: runs the stages of MODEL.md §8 and turns what the physics
//! reports into the log messages of LOG-FORMAT.md. It is the only bridge
//! between `physics` and `log`.

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use rand::SeedableRng;
use rand_pcg::Pcg64;

use crate::config::{Config, Coupling as CouplingMode, Turbulence as TurbulenceMode};
use crate::log::messages::{BedCollision, FlowProfile, ParticleCollision, Pickup, State};
use crate::log::scene::{bed_scene, flow_scene, GrainFrames, Time};
use crate::log::topics::{
    time_to_nanos, Stage, FORMAT_VERSION, META_END, META_RUN, META_SIZING, SCHEMA_BED,
    SCHEMA_COLLISION, SCHEMA_FLOW, SCHEMA_PICKUP, SCHEMA_SCENE, SCHEMA_STATE, TOPIC_MPT_FLOW,
    TOPIC_MPT_SCENE_FLOW,
};
use crate::log::writer::{Channel, LogError, LogWriter};
use crate::physics::coupling::{Coupling, FlowUpdate};
use crate::physics::observer::{BedContact, Observer, ParticleContact, PickupEvent};
use crate::physics::params::Params;
use crate::physics::stages::{
    place_grains, place_grains_until, run_spt, run_stage, size_control_volume, spt_system,
    steps_in, Fluid, PlacementError, Sizing, SizingError, SptResult, StageControl, StageTotals,
};
use crate::physics::step::StepError;
use crate::physics::system::System;
use crate::physics::turbulence::Langevin;

/// The software name and version written into the header and metadata.
pub fn software() -> String {
    format!("bedload {}", env!("CARGO_PKG_VERSION"))
}

/// Why a recording failed.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// Writing the log failed.
    #[error(transparent)]
    Log(#[from] LogError),
    /// The physics broke an invariant.
    #[error("{stage} stage: {source}")]
    Invariant {
        /// Stage.
        stage: &'static str,
        /// What broke.
        source: crate::physics::step::InvariantViolation,
    },
    /// Sizing impossible.
    #[error(transparent)]
    Sizing(#[from] SizingError),
    /// Placement impossible.
    #[error(transparent)]
    Placement(#[from] PlacementError),
}

fn stage_error(stage: Stage, e: StepError<LogError>) -> RecordError {
    match e {
        StepError::Invariant(v) => RecordError::Invariant {
            stage: stage.name(),
            source: v,
        },
        StepError::Observer(l) => RecordError::Log(l),
    }
}

/// Event counts of one stage as logged.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageCounts {
    /// Step counts from the physics.
    pub totals: StageTotals,
    /// Bed contacts that ended in a stop.
    pub stops: u64,
    /// Pick-ups logged (including the SPT start).
    pub pickups: u64,
    /// Simulated time reached, s.
    pub t_end: f64,
    /// All steps were traced.
    pub completed: bool,
    /// The coupled column's stress partition (MPT of a coupled run).
    pub flow: Option<FlowStats>,
    /// The turbulent fluctuations seen (with turbulence on).
    pub fluctuations: Option<FluctuationStats>,
}

/// Time-mean stress partition of a coupled stage (MODEL.md §12), over the
/// column updates after the spin-up: the first 20 s, or the first half of a
/// shorter stage.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FlowStats {
    /// Updates averaged.
    pub updates: u64,
    /// Averaging starts at this time, s.
    pub from_t: f64,
    /// Mean `τ_w`, Pa.
    pub tau_wall: f64,
    /// Mean grain-borne stress `ρ·Σ F·Δy`, Pa.
    pub drag: f64,
    /// `ρ·u*²`, Pa.
    pub bed_stress: f64,
}

impl FlowStats {
    /// Fluid-borne share `τ_w/(ρu*²)`.
    pub fn fluid_share(&self) -> f64 {
        self.tau_wall / self.bed_stress
    }
    /// Grain-borne share `drag/(ρu*²)`.
    pub fn grain_share(&self) -> f64 {
        self.drag / self.bed_stress
    }
}

/// Rms of the fluctuations the grains saw over a stage (MODEL.md §13).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FluctuationStats {
    /// Grain-steps counted.
    pub samples: u64,
    /// rms `u'`, m/s.
    pub rms_u: f64,
    /// rms `v'`, m/s.
    pub rms_v: f64,
}

/// What a recording produced.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// SPT counts.
    pub spt: StageCounts,
    /// Sizing (absent if the run stopped during SPT).
    pub sizing: Option<Sizing>,
    /// MPT counts (absent if the run stopped before MPT).
    pub mpt: Option<StageCounts>,
}

impl RunSummary {
    /// Both stages ran to the end.
    pub fn completed(&self) -> bool {
        self.spt.completed && self.mpt.is_some_and(|m| m.completed)
    }
}

/// Hooks the caller gives the recording: progress and cancellation.
pub trait RecordHooks {
    /// A stage starts with this many steps.
    fn stage_started(&mut self, stage: Stage, steps: u64);
    /// After each step, and every few milliseconds of the MPT placement
    /// (with the empty MPT system at step 0); `false` stops the run there
    /// (the file is finished).
    fn keep_going(&mut self, stage: Stage, sys: &System) -> bool;
    /// A stage ended.
    fn stage_finished(&mut self, stage: Stage, counts: &StageCounts);
}

impl RecordHooks for () {
    fn stage_started(&mut self, _: Stage, _: u64) {}
    fn keep_going(&mut self, _: Stage, _: &System) -> bool {
        true
    }
    fn stage_finished(&mut self, _: Stage, _: &StageCounts) {}
}

struct HookControl<'a, H: ?Sized> {
    hooks: &'a mut H,
    stage: Stage,
}

impl<H: RecordHooks + ?Sized> StageControl for HookControl<'_, H> {
    fn keep_going(&mut self, sys: &System) -> bool {
        self.hooks.keep_going(self.stage, sys)
    }
}

/// The channels of one stage.
struct StageChannels {
    state: Channel,
    flow: Option<Channel>,
    bed: Channel,
    pickup: Channel,
    collision: Option<Channel>,
    scene_particles: Option<Channel>,
    scene_flow: Option<Channel>,
}

/// Implements the physics observer by writing log messages.
struct StageRecorder<'a, W: Write + Seek + Send + 'static> {
    log: &'a mut LogWriter<W>,
    ch: StageChannels,
    scene_every: u64,
    frames: GrainFrames,
    state: State,
    stops: u64,
    pickups: u64,
    flow_every: u64,
    flow_sums: FlowSums,
    fluct_sums: [f64; 3],
}

/// Running sums of the column's stresses after the spin-up.
#[derive(Debug, Clone, Copy, Default)]
struct FlowSums {
    from_t: f64,
    updates: u64,
    tau_wall: f64,
    drag: f64,
}

impl<W: Write + Seek + Send + 'static> Observer for StageRecorder<'_, W> {
    type Error = LogError;

    fn bed_contact(&mut self, e: &BedContact) -> Result<(), LogError> {
        self.stops += u64::from(e.stopped);
        let msg = BedCollision {
            t: e.t,
            step: e.step,
            id: e.id,
            x: e.x,
            xu: e.xu,
            y: e.y,
            u_in: e.u_in,
            v_in: e.v_in,
            u_out: e.u_out,
            v_out: e.v_out,
            theta_in: e.theta_in,
            alpha: e.alpha,
            xi: e.xi,
            stopped: e.stopped,
        };
        self.log.write(self.ch.bed, e.t, &msg)
    }

    fn particle_collision(&mut self, e: &ParticleContact) -> Result<(), LogError> {
        let msg = ParticleCollision {
            t: e.t,
            step: e.step,
            i: e.i,
            j: e.j,
            r_c: e.r_c,
            phi: e.phi,
            xi: e.pos_i[0],
            yi: e.pos_i[1],
            xj: e.pos_j[0],
            yj: e.pos_j[1],
            ui_in: e.vel_i_in[0],
            vi_in: e.vel_i_in[1],
            uj_in: e.vel_j_in[0],
            vj_in: e.vel_j_in[1],
            ui_out: e.vel_i_out[0],
            vi_out: e.vel_i_out[1],
            uj_out: e.vel_j_out[0],
            vj_out: e.vel_j_out[1],
        };
        match self.ch.collision {
            Some(ch) => self.log.write(ch, e.t, &msg),
            None => Ok(()), // SPT has a single grain: no collisions can occur
        }
    }

    fn pickup(&mut self, e: &PickupEvent) -> Result<(), LogError> {
        self.pickups += 1;
        let msg = Pickup {
            t: e.t,
            step: e.step,
            id: e.id,
            x: e.x,
            xu: e.xu,
            y: e.y,
            u: e.u,
            v: e.v,
        };
        self.log.write(self.ch.pickup, e.t, &msg)
    }

    fn fluctuations(&mut self, seen: &[[f64; 2]]) -> Result<(), LogError> {
        let s = &mut self.state;
        s.uf.clear();
        s.vf.clear();
        for &[du, dv] in seen {
            s.uf.push(du);
            s.vf.push(dv);
            self.fluct_sums[0] += 1.0;
            self.fluct_sums[1] += du * du;
            self.fluct_sums[2] += dv * dv;
        }
        Ok(())
    }

    fn flow_update(&mut self, f: &FlowUpdate) -> Result<(), LogError> {
        if f.step > 0 && f.t > self.flow_sums.from_t {
            self.flow_sums.updates += 1;
            self.flow_sums.tau_wall += f.tau_wall;
            self.flow_sums.drag += f.drag;
        }
        let Some(ch) = self.ch.flow else {
            return Ok(());
        };
        if f.step % self.flow_every != 0 {
            return Ok(());
        }
        let msg = FlowProfile {
            t: f.t,
            step: f.step,
            y: f.y.to_vec(),
            u: f.u(),
            f: f.f(),
            tau_wall: f.tau_wall,
            drag: f.drag,
        };
        self.log.write(ch, f.t, &msg)?;
        if let Some(sc) = self.ch.scene_flow {
            // the mean flow profile drawn at x = 0 (scale: scene::FLOW_SCALE)
            let stamp = Time::from_nanos(time_to_nanos(f.t));
            self.log
                .write_json(sc, f.t, &flow_scene(stamp, 0.0, f.y, &msg.u, 4))?;
        }
        Ok(())
    }

    fn state(&mut self, sys: &System, multi: u32) -> Result<(), LogError> {
        let t = sys.time();
        let s = &mut self.state;
        s.t = t;
        s.step = sys.step;
        s.multi = multi;
        s.id.clear();
        s.x.clear();
        s.xu.clear();
        s.y.clear();
        s.u.clear();
        s.v.clear();
        for g in &sys.grains {
            s.id.push(g.id);
            s.x.push(g.kin.x);
            s.xu.push(g.xu);
            s.y.push(g.kin.y);
            s.u.push(g.kin.u);
            s.v.push(g.kin.v);
        }
        let state = &self.state;
        self.log.write(self.ch.state, t, state)?;
        if let Some(ch) = self.ch.scene_particles {
            if sys.step % self.scene_every == 0 {
                let stamp = Time::from_nanos(time_to_nanos(t));
                let grains = sys.grains.iter().map(|g| (g.id, g.kin.x, g.kin.y));
                let frames = &self.frames;
                self.log
                    .write_encoded(ch, t, |out| frames.write(out, stamp, grains))?;
            }
        }
        Ok(())
    }
}

fn stage_metadata(
    sys: &System,
    cfg: &Config,
    fluid: &Fluid,
    duration: f64,
    steps: u64,
) -> BTreeMap<String, String> {
    let d = cfg.particle.diameter;
    let coupled = fluid.coupling.as_ref();
    BTreeMap::from([
        (
            "coupling".to_string(),
            if coupled.is_some() { "two-way" } else { "none" }.to_string(),
        ),
        (
            "fluid_every".to_string(),
            coupled.map_or(0, |c| c.fluid_every).to_string(),
        ),
        (
            "cells".to_string(),
            coupled.map_or(0, |c| c.column.grid.n).to_string(),
        ),
        (
            "turbulence".to_string(),
            if fluid.turbulence.is_some() {
                "langevin"
            } else {
                "none"
            }
            .to_string(),
        ),
        ("n_particles".to_string(), sys.grains.len().to_string()),
        ("length".to_string(), sys.length.to_string()),
        (
            "n_bed".to_string(),
            ((sys.length / d).round() as u64).to_string(),
        ),
        ("dt".to_string(), sys.dt.to_string()),
        ("duration".to_string(), duration.to_string()),
        ("steps".to_string(), steps.to_string()),
    ])
}

/// Register a stage's channels, write its metadata and its bed scene; the
/// observer that records the stage.
fn open_stage<'a, W: Write + Seek + Send + 'static>(
    log: &'a mut LogWriter<W>,
    cfg: &Config,
    stage: Stage,
    sys: &System,
    fluid: &Fluid,
    duration: f64,
    steps: u64,
) -> Result<StageRecorder<'a, W>, LogError> {
    log.write_metadata(
        &stage.metadata_name(),
        stage_metadata(sys, cfg, fluid, duration, steps),
    )?;
    let ch = StageChannels {
        state: log.add_channel(&stage.state_topic(), SCHEMA_STATE)?,
        flow: match fluid.coupling {
            Some(_) => Some(log.add_channel(TOPIC_MPT_FLOW, SCHEMA_FLOW)?),
            None => None,
        },
        bed: log.add_channel(&stage.bed_topic(), SCHEMA_BED)?,
        pickup: log.add_channel(&stage.pickup_topic(), SCHEMA_PICKUP)?,
        collision: match stage {
            Stage::Mpt => Some(log.add_channel(&stage.collision_topic(), SCHEMA_COLLISION)?),
            Stage::Spt => None,
        },
        scene_particles: if cfg.log.scene {
            Some(log.add_channel(&stage.scene_particles_topic(), SCHEMA_SCENE)?)
        } else {
            None
        },
        scene_flow: if cfg.log.scene && fluid.coupling.is_some() {
            Some(log.add_channel(TOPIC_MPT_SCENE_FLOW, SCHEMA_SCENE)?)
        } else {
            None
        },
    };
    if cfg.log.scene {
        let bed = log.add_channel(&stage.scene_bed_topic(), SCHEMA_SCENE)?;
        let d = cfg.particle.diameter;
        let n_bed = (sys.length / d).round() as u32;
        log.write_json(
            bed,
            0.0,
            &bed_scene(Time { sec: 0, nsec: 0 }, d, n_bed, sys.length),
        )?;
    }
    Ok(StageRecorder {
        log,
        ch,
        scene_every: u64::from(cfg.log.scene_every),
        frames: GrainFrames::new(cfg.particle.diameter, cfg.log.scene_labels),
        state: State::default(),
        stops: 0,
        pickups: 0,
        flow_every: u64::from(cfg.log.flow_every),
        flow_sums: FlowSums {
            // MODEL §12: skip the spin-up (20 s, or half a shorter stage)
            from_t: 20.0_f64.min(0.5 * duration),
            ..FlowSums::default()
        },
        fluct_sums: [0.0; 3],
    })
}

impl<W: Write + Seek + Send + 'static> StageRecorder<'_, W> {
    /// The stage's counts, with the flow and fluctuation statistics.
    fn counts(
        &self,
        cfg: &Config,
        totals: StageTotals,
        t_end: f64,
        completed: bool,
    ) -> StageCounts {
        let f = self.flow_sums;
        let n = self.fluct_sums[0];
        StageCounts {
            totals,
            stops: self.stops,
            pickups: self.pickups,
            t_end,
            completed,
            flow: self.ch.flow.map(|_| {
                let k = f.updates.max(1) as f64;
                let u_star = cfg.flow.shear_velocity;
                FlowStats {
                    updates: f.updates,
                    from_t: f.from_t,
                    tau_wall: f.tau_wall / k,
                    drag: f.drag / k,
                    bed_stress: cfg.fluid.density * u_star * u_star,
                }
            }),
            fluctuations: (n > 0.0).then(|| FluctuationStats {
                samples: n as u64,
                rms_u: (self.fluct_sums[1] / n).sqrt(),
                rms_v: (self.fluct_sums[2] / n).sqrt(),
            }),
        }
    }
}

/// The fluid of a stage: the log law, the coupled column (MPT only) and the
/// turbulence (both stages), as the config asks.
pub fn stage_fluid(cfg: &Config, stage: Stage, turbulence: Option<Langevin>) -> Fluid {
    let mut fluid = Fluid::clear(cfg.flow());
    if stage == Stage::Mpt && cfg.flow.coupling == CouplingMode::TwoWay {
        fluid.coupling = Some(Coupling::new(
            cfg.column_grid(),
            cfg.flow(),
            u64::from(cfg.flow.fluid_every),
            cfg.fluid.density,
            cfg.particle.diameter,
        ));
    }
    fluid.turbulence = turbulence;
    fluid
}

/// The turbulence of a run (MODEL §13), its grains started at the heights
/// of `sys` (the SPT grain), or `None` without turbulence.
pub fn start_turbulence(cfg: &Config, sys: &System) -> Option<Langevin> {
    (cfg.flow.turbulence == TurbulenceMode::Langevin).then(|| {
        let mut t = Langevin::new(cfg.turbulence_model(), cfg.seed);
        t.start_grains(sys.grains.iter().map(|g| g.kin.y));
        t
    })
}

/// The same process carried on to the grains of `sys` (each MPT grain,
/// after all are placed, in id order: MODEL §13).
pub fn restart_turbulence(t: Option<Langevin>, sys: &System) -> Option<Langevin> {
    t.map(|mut t| {
        t.start_grains(sys.grains.iter().map(|g| g.kin.y));
        t
    })
}

/// Metadata `bedload.sizing`.
fn sizing_metadata(s: &Sizing) -> BTreeMap<String, String> {
    BTreeMap::from([
        ("q_b".to_string(), s.q_b.to_string()),
        ("mean_u_spt".to_string(), s.mean_u_spt.to_string()),
        ("n_particles".to_string(), s.n_particles.to_string()),
        ("length".to_string(), s.length.to_string()),
        ("n_bed".to_string(), s.n_bed.to_string()),
        ("tau_star".to_string(), s.tau_star.to_string()),
        ("implied_q_b".to_string(), s.implied_q_b.to_string()),
        ("q_star".to_string(), s.q_star.to_string()),
        ("n_float".to_string(), s.n_float.to_string()),
    ])
}

/// Metadata `bedload.end` (an addition to format 1): how the run ended.
fn end_metadata(summary: &RunSummary, error: Option<&str>) -> BTreeMap<String, String> {
    let mut m = BTreeMap::from([("completed".to_string(), summary.completed().to_string())]);
    if let Some(e) = error {
        m.insert("error".to_string(), e.to_string());
    }
    let mut put = |stage: Stage, c: &StageCounts| {
        let n = stage.name();
        m.insert(format!("{n}.completed"), c.completed.to_string());
        m.insert(format!("{n}.t_end"), c.t_end.to_string());
        m.insert(format!("{n}.steps"), c.totals.steps.to_string());
        m.insert(
            format!("{n}.bed_contacts"),
            c.totals.bed_contacts.to_string(),
        );
        m.insert(format!("{n}.stops"), c.stops.to_string());
        m.insert(format!("{n}.collisions"), c.totals.collisions.to_string());
        m.insert(format!("{n}.multi_steps"), c.totals.multi_steps.to_string());
        m.insert(format!("{n}.cap_hits"), c.totals.cap_hits.to_string());
        m.insert(
            format!("{n}.segment_corrections"),
            c.totals.segment_corrections.to_string(),
        );
    };
    put(Stage::Spt, &summary.spt);
    if let Some(mpt) = &summary.mpt {
        put(Stage::Mpt, mpt);
    }
    m
}

/// Run SPT, sizing and MPT for `cfg` (preset name `preset` for the record),
/// writing everything to `log`, which is finished before returning, also when
/// the hooks stop the run early. A physics error also finishes the file, with
/// `bedload.end` saying `completed = false` and why; a log error leaves it as
/// the failing write left it.
pub fn record<W: Write + Seek + Send + 'static, H: RecordHooks + ?Sized>(
    cfg: &Config,
    preset: &str,
    mut log: LogWriter<W>,
    hooks: &mut H,
) -> Result<(RunSummary, W), RecordError> {
    let mut summary = RunSummary {
        spt: StageCounts::default(),
        sizing: None,
        mpt: None,
    };
    match run_stages(cfg, preset, &mut log, hooks, &mut summary) {
        Ok(()) => {
            log.write_metadata(META_END, end_metadata(&summary, None))?;
            Ok((summary, log.finish()?))
        }
        Err(RecordError::Log(e)) => Err(RecordError::Log(e)),
        Err(e) => {
            log.write_metadata(META_END, end_metadata(&summary, Some(&e.to_string())))?;
            log.finish()?;
            Err(e)
        }
    }
}

/// SPT, sizing and MPT of `cfg` with no observer: the physics alone (with
/// the config's coupling and turbulence), for benchmarks. Returns the steps.
pub fn simulate_only(cfg: &Config) -> Result<u64, RecordError> {
    let p = cfg.params();
    let mut rng = Pcg64::seed_from_u64(cfg.seed);
    let dt = cfg.time.dt;
    let mut spt = spt_system(&p, cfg.spt_length(), dt);
    let n_spt = steps_in(cfg.spt.duration, dt);
    let mut fluid = stage_fluid(cfg, Stage::Spt, start_turbulence(cfg, &spt));
    let never = |e: StepError<std::convert::Infallible>| match e {
        StepError::Invariant(v) => RecordError::Invariant {
            stage: "physics",
            source: v,
        },
        StepError::Observer(i) => match i {},
    };
    let r = run_spt(&mut spt, &p, &mut fluid, &mut rng, &mut (), n_spt, &mut ()).map_err(never)?;
    let z = size_control_volume(
        cfg.sizing.formula,
        cfg.sizing.tau_star,
        &p,
        r.mean_u,
        cfg.sizing.nominal_length,
        cfg.sizing.n_particles,
        cfg.sizing.length,
    )?;
    let grains = place_grains(z.n_particles, z.length, p.diameter, &r.pool, &mut rng)?;
    let mut sys = System {
        step: 0,
        dt,
        length: z.length,
        grains,
    };
    let n_mpt = steps_in(cfg.mpt.duration, dt);
    let turbulence = restart_turbulence(fluid.turbulence.take(), &sys);
    let mut fluid = stage_fluid(cfg, Stage::Mpt, turbulence);
    run_stage(&mut sys, &p, &mut fluid, &mut rng, &mut (), n_mpt, &mut ()).map_err(never)?;
    Ok(n_spt + n_mpt)
}

fn run_stages<W: Write + Seek + Send + 'static, H: RecordHooks + ?Sized>(
    cfg: &Config,
    preset: &str,
    log: &mut LogWriter<W>,
    hooks: &mut H,
    summary: &mut RunSummary,
) -> Result<(), RecordError> {
    let p = cfg.params();
    let mut rng = Pcg64::seed_from_u64(cfg.seed);
    write_run_metadata(cfg, preset, log)?;
    // MODEL §13: one generator of its own, SPT then MPT; "none" draws nothing
    let (spt, turbulence) = record_spt(cfg, &p, &mut rng, log, hooks, summary)?;
    if !spt.outcome.completed {
        return Ok(());
    }

    // Sizing (§8.2)
    let sizing = size_control_volume(
        cfg.sizing.formula,
        cfg.sizing.tau_star,
        &p,
        spt.mean_u,
        cfg.sizing.nominal_length,
        cfg.sizing.n_particles,
        cfg.sizing.length,
    )?;
    log.write_metadata(META_SIZING, sizing_metadata(&sizing))?;
    summary.sizing = Some(sizing);
    record_mpt(
        cfg, &p, &mut rng, log, hooks, summary, &sizing, &spt.pool, turbulence,
    )
}

/// `bedload.run`: format, software, seed, preset and the full config.
fn write_run_metadata<W: Write + Seek + Send + 'static>(
    cfg: &Config,
    preset: &str,
    log: &mut LogWriter<W>,
) -> Result<(), RecordError> {
    log.set_data_encoding(cfg.log.encoding);
    let config_json = serde_json::to_string(cfg).map_err(LogError::Json)?;
    log.write_metadata(
        META_RUN,
        BTreeMap::from([
            ("format".to_string(), FORMAT_VERSION.to_string()),
            ("software".to_string(), software()),
            ("seed".to_string(), cfg.seed.to_string()),
            ("preset".to_string(), preset.to_string()),
            ("config".to_string(), config_json),
            ("encoding".to_string(), cfg.log.encoding.name().to_string()),
        ]),
    )?;
    Ok(())
}

/// The SPT stage (§8.1), recorded; its result and the turbulence state the
/// MPT stage continues from.
fn record_spt<W: Write + Seek + Send + 'static, H: RecordHooks + ?Sized>(
    cfg: &Config,
    p: &Params,
    rng: &mut Pcg64,
    log: &mut LogWriter<W>,
    hooks: &mut H,
    summary: &mut RunSummary,
) -> Result<(SptResult, Option<Langevin>), RecordError> {
    let mut sys = spt_system(p, cfg.spt_length(), cfg.time.dt);
    let steps = steps_in(cfg.spt.duration, cfg.time.dt);
    let mut fluid = stage_fluid(cfg, Stage::Spt, start_turbulence(cfg, &sys));
    let mut rec = open_stage(log, cfg, Stage::Spt, &sys, &fluid, cfg.spt.duration, steps)?;
    hooks.stage_started(Stage::Spt, steps);
    let mut control = HookControl {
        hooks,
        stage: Stage::Spt,
    };
    let spt = run_spt(&mut sys, p, &mut fluid, rng, &mut rec, steps, &mut control)
        .map_err(|e| stage_error(Stage::Spt, e))?;
    summary.spt = rec.counts(cfg, spt.outcome.totals, sys.time(), spt.outcome.completed);
    control.hooks.stage_finished(Stage::Spt, &summary.spt);
    Ok((spt, fluid.turbulence.take()))
}

/// The MPT stage (§8.3), recorded: grains placed from the SPT pool in the
/// sized control volume.
#[allow(clippy::too_many_arguments)]
fn record_mpt<W: Write + Seek + Send + 'static, H: RecordHooks + ?Sized>(
    cfg: &Config,
    p: &Params,
    rng: &mut Pcg64,
    log: &mut LogWriter<W>,
    hooks: &mut H,
    summary: &mut RunSummary,
    sizing: &Sizing,
    pool: &[[f64; 3]],
    turbulence: Option<Langevin>,
) -> Result<(), RecordError> {
    // the placement is asked to stop as the steps are (with the empty MPT
    // system at step 0): a crowded volume takes up to 10,000·N draws
    let placing = System {
        step: 0,
        dt: cfg.time.dt,
        length: sizing.length,
        grains: Vec::new(),
    };
    let Some(grains) = place_grains_until(
        sizing.n_particles,
        sizing.length,
        p.diameter,
        pool,
        rng,
        || hooks.keep_going(Stage::Mpt, &placing),
    )?
    else {
        // stopped before the first step: an MPT stage of no steps
        summary.mpt = Some(StageCounts::default());
        return Ok(());
    };
    let mut sys = System {
        step: 0,
        dt: cfg.time.dt,
        length: sizing.length,
        grains,
    };
    let steps = steps_in(cfg.mpt.duration, cfg.time.dt);
    let turbulence = restart_turbulence(turbulence, &sys);
    let mut fluid = stage_fluid(cfg, Stage::Mpt, turbulence);
    let mut rec = open_stage(log, cfg, Stage::Mpt, &sys, &fluid, cfg.mpt.duration, steps)?;
    hooks.stage_started(Stage::Mpt, steps);
    let mut control = HookControl {
        hooks,
        stage: Stage::Mpt,
    };
    let outcome = run_stage(&mut sys, p, &mut fluid, rng, &mut rec, steps, &mut control)
        .map_err(|e| stage_error(Stage::Mpt, e))?;
    let counts = rec.counts(cfg, outcome.totals, sys.time(), outcome.completed);
    control.hooks.stage_finished(Stage::Mpt, &counts);
    summary.mpt = Some(counts);
    Ok(())
}
