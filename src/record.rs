//! The recorder: runs the stages of MODEL.md §8 and turns what the physics
//! reports into the log messages of LOG-FORMAT.md. It is the only bridge
//! between `physics` and `log`.

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use rand::SeedableRng;
use rand_pcg::Pcg64;

use crate::config::Config;
use crate::log::messages::{BedCollision, ParticleCollision, Pickup, State};
use crate::log::scene::{bed_scene, GrainFrames, Time};
use crate::log::topics::{
    time_to_nanos, Stage, FORMAT_VERSION, META_END, META_RUN, META_SIZING, SCHEMA_BED,
    SCHEMA_COLLISION, SCHEMA_PICKUP, SCHEMA_SCENE, SCHEMA_STATE,
};
use crate::log::writer::{Channel, LogError, LogWriter};
use crate::physics::observer::{BedContact, Observer, ParticleContact, PickupEvent};
use crate::physics::stages::{
    place_grains, run_spt, run_stage, size_control_volume, spt_system, steps_in, PlacementError,
    Sizing, SizingError, StageControl, StageTotals,
};
use crate::physics::step::StepError;
use crate::physics::system::System;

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
    /// After each step; `false` stops the run there (the file is finished).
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
    bed: Channel,
    pickup: Channel,
    collision: Option<Channel>,
    scene_particles: Option<Channel>,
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

fn stage_metadata(sys: &System, d: f64, duration: f64, steps: u64) -> BTreeMap<String, String> {
    BTreeMap::from([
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
    duration: f64,
    steps: u64,
) -> Result<StageRecorder<'a, W>, LogError> {
    log.write_metadata(
        &stage.metadata_name(),
        stage_metadata(sys, cfg.particle.diameter, duration, steps),
    )?;
    let ch = StageChannels {
        state: log.add_channel(&stage.state_topic(), SCHEMA_STATE)?,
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

fn run_stages<W: Write + Seek + Send + 'static, H: RecordHooks + ?Sized>(
    cfg: &Config,
    preset: &str,
    log: &mut LogWriter<W>,
    hooks: &mut H,
    summary: &mut RunSummary,
) -> Result<(), RecordError> {
    let p = cfg.params();
    let flow = cfg.flow();
    let d = cfg.particle.diameter;
    let mut rng = Pcg64::seed_from_u64(cfg.seed);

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

    // SPT stage (§8.1)
    let mut sys = spt_system(&p, cfg.spt_length(), cfg.time.dt);
    let spt_steps = steps_in(cfg.spt.duration, cfg.time.dt);
    let mut rec = open_stage(log, cfg, Stage::Spt, &sys, cfg.spt.duration, spt_steps)?;
    hooks.stage_started(Stage::Spt, spt_steps);
    let mut control = HookControl {
        hooks,
        stage: Stage::Spt,
    };
    let spt = run_spt(
        &mut sys,
        &p,
        &flow,
        &mut rng,
        &mut rec,
        spt_steps,
        &mut control,
    )
    .map_err(|e| stage_error(Stage::Spt, e))?;
    summary.spt = StageCounts {
        totals: spt.outcome.totals,
        stops: rec.stops,
        pickups: rec.pickups,
        t_end: sys.time(),
        completed: spt.outcome.completed,
    };
    hooks.stage_finished(Stage::Spt, &summary.spt);
    if !spt.outcome.completed {
        return Ok(());
    }

    // Sizing (§8.2)
    let sizing = size_control_volume(
        cfg.formula(),
        cfg.sizing.tau_star,
        &p,
        spt.mean_u,
        cfg.sizing.nominal_length,
        cfg.sizing.n_particles,
        cfg.sizing.length,
    )?;
    log.write_metadata(META_SIZING, sizing_metadata(&sizing))?;
    summary.sizing = Some(sizing);

    // MPT stage (§8.3)
    let grains = place_grains(sizing.n_particles, sizing.length, d, &spt.pool, &mut rng)?;
    let mut sys = System {
        step: 0,
        dt: cfg.time.dt,
        length: sizing.length,
        grains,
    };
    let mpt_steps = steps_in(cfg.mpt.duration, cfg.time.dt);
    let mut rec = open_stage(log, cfg, Stage::Mpt, &sys, cfg.mpt.duration, mpt_steps)?;
    hooks.stage_started(Stage::Mpt, mpt_steps);
    let mut control = HookControl {
        hooks,
        stage: Stage::Mpt,
    };
    let outcome = run_stage(
        &mut sys,
        &p,
        &flow,
        &mut rng,
        &mut rec,
        mpt_steps,
        &mut control,
    )
    .map_err(|e| stage_error(Stage::Mpt, e))?;
    let mpt_counts = StageCounts {
        totals: outcome.totals,
        stops: rec.stops,
        pickups: rec.pickups,
        t_end: sys.time(),
        completed: outcome.completed,
    };
    hooks.stage_finished(Stage::Mpt, &mpt_counts);
    summary.mpt = Some(mpt_counts);
    Ok(())
}
