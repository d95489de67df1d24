//! The recorder: runs the stages of MODEL.md §8 and turns what the physics
//! reports into the log messages of LOG-FORMAT.md. It is the only bridge
//! between `physics` and `log`.

use crate::plan::Plan;
use std::collections::BTreeMap;
use std::io::{Seek, Write};

use crate::config::{Config, CouplingMode, ExchangeMode, OptionName, TurbulenceMode};
use crate::formulas;
use crate::log::messages::PickupCause;
use crate::log::messages::{BedCollision, FlowProfile, ParticleCollision, Pickup, State};
use crate::log::metadata::{
    ClassCounts, EndFields, EndRecord, GrainClassRecord, GrainSizes, GrainsRecord, MetaRecord,
    RunRecord, SizingRecord, StageEnd, StageRecord,
};
use crate::log::scene::{
    bed_scene, flow_scene, graded_bed_scene, BedLook, ClassCount, Distributions, ExchangeCount,
    Framing, GrainFrames, NotePlace, StageNote, Time, Trails,
};
use crate::log::topics::{
    time_to_nanos, Stage, FORMAT_VERSION, META_END, META_GRAINS, META_RUN, META_SIZING, SCHEMA_BED,
    SCHEMA_COLLISION, SCHEMA_FLOW, SCHEMA_PICKUP, SCHEMA_SCENE, SCHEMA_STATE, TOPIC_MPT_FLOW,
    TOPIC_MPT_SCENE_CLASSES, TOPIC_MPT_SCENE_DISTRIBUTIONS, TOPIC_MPT_SCENE_EXCHANGE,
    TOPIC_MPT_SCENE_FLOW,
};
use crate::log::writer::{Channel, LogError, LogWriter};
use crate::physics::coupling::FlowUpdate;
use crate::physics::exchange::{Exchange, ExchangeTotals};
use crate::physics::grain::{BedRow, GradedSediment};
use crate::physics::observer::ExchangeStep;
use crate::physics::observer::{BedContact, Observer, ParticleContact, PickupEvent};
use crate::physics::sequence::{run_sequence, RunError, RunSink, RunStages, StageSink};
use crate::physics::stages::{Fluid, Sizing, StageOutcome, StageTotals};
use crate::physics::system::System;

/// Why a recording failed: the run's errors ([`RunError`]), the sink's
/// being the log's.
pub type RecordError = RunError<LogError>;

impl From<LogError> for RecordError {
    fn from(e: LogError) -> RecordError {
        RunError::Sink(e)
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
    /// Entrainment and deposition (MPT with `bed.exchange = "rate"`).
    pub exchange: Option<ExchangeStats>,
    /// A graded bed's counters (MODEL.md §18b: MPT with several classes).
    pub graded: Option<crate::physics::grain::GradedCounts>,
}

/// The exchange of a stage (MODEL.md §15): its totals and the time means of
/// the steps' `N`, transport rate and `θ_f` (every step after step 0).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ExchangeStats {
    /// Entrainments, depositions, blocked and capped candidates.
    pub totals: ExchangeTotals,
    /// Mean number of moving grains.
    pub mean_n: f64,
    /// Mean transport rate `q = A3·d²·Σu/L`, m²/s.
    pub mean_q: f64,
    /// Mean fluid Shields number of the steps' entrainment.
    pub mean_theta_f: f64,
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

/// What a recording produced: each stage's counts as logged.
pub type RunSummary = RunStages<StageCounts>;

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
    /// The log's file name, when it has one: the viewer note of a msgpack
    /// log names it in its `convert` command.
    fn log_name(&self) -> Option<String> {
        None
    }
}

impl RecordHooks for () {
    fn stage_started(&mut self, _: Stage, _: u64) {}
    fn keep_going(&mut self, _: Stage, _: &System) -> bool {
        true
    }
    fn stage_finished(&mut self, _: Stage, _: &StageCounts) {}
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

/// The run sink of a recording: the log, the caller's hooks, and what the
/// run produced so far (for `bedload.end`, also when the run fails).
struct Recorder<'a, W: Write + Seek + Send + 'static, H: ?Sized> {
    cfg: &'a Config,
    log: &'a mut LogWriter<W>,
    hooks: &'a mut H,
    summary: RunSummary,
    /// A graded sediment's bed row and class diameters (MODEL.md §18),
    /// once drawn: the MPT stage's log carries the classes.
    graded: Option<GradedLog>,
}

/// What the log of a graded MPT stage needs of its sediment.
#[derive(Debug, Clone)]
struct GradedLog {
    /// The class diameters `d_i`, m.
    diameters: Vec<f64>,
    /// The bed row.
    row: BedRow,
}

/// Implements the physics observer of one stage by writing log messages.
struct StageRecorder<'a, W: Write + Seek + Send + 'static, H: ?Sized> {
    cfg: &'a Config,
    log: &'a mut LogWriter<W>,
    hooks: &'a mut H,
    summary: &'a mut RunSummary,
    stage: Stage,
    ch: StageChannels,
    /// A graded stage (MODEL.md §18): the class diameters; the log's
    /// `class` fields and `overlaps` are written.
    graded: Option<Vec<f64>>,
    scene_every: u64,
    frames: GrainFrames,
    /// The grains' trails in the scene frames.
    trails: Trails,
    /// The running distributions of the viewer channel
    /// `/mpt/scene/distributions` and the channel (MPT, scene frames on).
    distributions: Option<(Distributions, Channel)>,
    /// Ids in the last scene frame, and those gone since (MODEL.md §15).
    framed: Vec<u32>,
    gone: Vec<u32>,
    /// MODEL.md §15 is on and frames are written: the count of grains in
    /// motion and exchange events, where its text goes, and its viewer
    /// channel, written with each particle frame.
    count: Option<(ExchangeCount, NotePlace, Channel)>,
    /// A graded run's frames are written: the per-class count, where its
    /// text goes, and its viewer channel (MODEL.md §18d).
    class_count: Option<(ClassCount, NotePlace, Channel)>,
    state: State,
    stops: u64,
    pickups: u64,
    /// MODEL.md §15 is on: sums over the steps of `N`, `Σu` and `θ_f`.
    exchange: Option<ExchangeSums>,
    flow_every: u64,
    flow_sums: FlowSums,
    fluct_sums: [f64; 3],
}

/// Running sums of the exchange statistics (steps after step 0).
#[derive(Debug, Clone, Copy, Default)]
struct ExchangeSums {
    steps: u64,
    n: f64,
    sum_u: f64,
    theta_f: f64,
}

/// Running sums of the column's stresses after the spin-up.
#[derive(Debug, Clone, Copy, Default)]
struct FlowSums {
    from_t: f64,
    updates: u64,
    tau_wall: f64,
    drag: f64,
}

impl<W: Write + Seek + Send + 'static, H: RecordHooks + ?Sized> Observer
    for StageRecorder<'_, W, H>
{
    type Error = LogError;

    fn keep_going(&mut self, sys: &System) -> bool {
        self.hooks.keep_going(self.stage, sys)
    }

    fn bed_contact(&mut self, e: &BedContact) -> Result<(), LogError> {
        self.stops += u64::from(e.stopped);
        if let Some((dist, _)) = &mut self.distributions {
            dist.contact(e.u_out, e.v_out);
        }
        if let (Some((c, _, _)), true) = (&mut self.count, e.stopped) {
            // MODEL §15: a stop is a deposition (no pick-up follows)
            c.deposited += 1;
            c.deposited_since += 1;
        }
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
            // MODEL §18: only with more than one class
            class: self.graded.as_ref().map(|_| e.class),
            sphere: self.graded.as_ref().and(e.sphere),
            hidden: self.graded.as_ref().map(|_| e.hidden),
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
            class_i: self.graded.as_ref().map(|_| e.class_i),
            class_j: self.graded.as_ref().map(|_| e.class_j),
        };
        match self.ch.collision {
            Some(ch) => self.log.write(ch, e.t, &msg),
            None => Ok(()), // SPT has a single grain: no collisions can occur
        }
    }

    fn pickup(&mut self, e: &PickupEvent) -> Result<(), LogError> {
        self.pickups += 1;
        if let (Some((c, _, _)), true) = (&mut self.count, e.entrainment) {
            c.entrained += 1;
            c.entrained_since += 1;
        }
        let msg = Pickup {
            t: e.t,
            step: e.step,
            id: e.id,
            x: e.x,
            xu: e.xu,
            y: e.y,
            u: e.u,
            v: e.v,
            // written only when MODEL.md §15 is on (the paper log unchanged)
            cause: self.exchange.map(|_| {
                if e.entrainment {
                    PickupCause::Entrainment
                } else {
                    PickupCause::Rebound
                }
            }),
            class: self.graded.as_ref().map(|_| e.class),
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
            let d = self.cfg.particle.diameter;
            let stamp = Time::from_nanos(time_to_nanos(f.t));
            self.log
                .write_json(sc, f.t, &flow_scene(stamp, 0.0, f.y, &msg.u, 4, d))?;
        }
        Ok(())
    }

    fn exchange(&mut self, e: &ExchangeStep) -> Result<(), LogError> {
        self.state.blocked = Some(e.blocked);
        self.state.capped = Some(e.capped);
        if let Some(d) = &self.graded {
            // MODEL §18c: the candidates not made, by class
            let n = d.len();
            self.state.blocked_class = Some(e.blocked_by_class[..n].to_vec());
            self.state.capped_class = Some(e.capped_by_class[..n].to_vec());
        }
        if let Some(x) = &mut self.exchange {
            x.theta_f += e.theta_f;
        }
        Ok(())
    }

    fn overlaps(&mut self, pairs: u32) -> Result<(), LogError> {
        self.state.overlaps = Some(pairs);
        Ok(())
    }

    fn state(&mut self, sys: &System, multi: u32) -> Result<(), LogError> {
        if let (Some(x), true) = (&mut self.exchange, sys.step > 0) {
            x.steps += 1;
            x.n += sys.grains.len() as f64;
            x.sum_u += sys.grains.iter().map(|g| g.kin.u).sum::<f64>();
        }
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
        if self.graded.is_some() {
            // MODEL §18: the classes in id order; no overlaps at step 0
            let c = s.class.get_or_insert_with(Vec::new);
            c.clear();
            c.extend(sys.grains.iter().map(|g| g.class));
            if sys.step == 0 {
                s.overlaps = Some(0);
            }
        }
        let state = &self.state;
        self.log.write(self.ch.state, t, state)?;
        if let Some((dist, ch)) = &mut self.distributions {
            if sys.step > 0 {
                for g in &sys.grains {
                    dist.sample(g.kin.y, g.kin.u);
                }
            }
            let stamp = Time::from_nanos(time_to_nanos(t));
            if dist.due(sys.step) {
                self.log.write_encoded(*ch, t, |out| {
                    dist.end_step(sys.step, stamp, out);
                })?;
            }
        }
        if let Some(ch) = self.ch.scene_particles {
            if sys.step % self.scene_every == 0 {
                let stamp = Time::from_nanos(time_to_nanos(t));
                // MODEL §15: the grains of the last frame that have left
                // (ids ascending in both, and never reused)
                self.gone.clear();
                let mut now = sys.grains.iter().map(|g| g.id).peekable();
                for &id in &self.framed {
                    while now.next_if(|&n| n < id).is_some() {}
                    if now.peek() != Some(&id) {
                        self.gone.push(id);
                    }
                }
                self.framed.clear();
                self.framed.extend(sys.grains.iter().map(|g| g.id));
                self.trails
                    .update(t, sys.grains.iter().map(|g| (g.id, g.xu, g.kin.y)));
                let grains = sys
                    .grains
                    .iter()
                    .map(|g| ((g.id, g.kin.x, g.kin.y, g.kin.u.hypot(g.kin.v)), g.class));
                let (frames, gone, trails) = (&self.frames, &self.gone, &self.trails);
                self.log.write_encoded(ch, t, |out| {
                    frames.write_classed(out, stamp, gone, grains, trails)
                })?;
                if let (Some((c, place, ch)), Some(d)) = (&mut self.class_count, &self.graded) {
                    // MODEL §18d: N_i and q_i = A3·d_i²·Σu/L of the frame
                    let mut sum_u = vec![0.0; d.len()];
                    c.n.clear();
                    c.n.resize(d.len(), 0);
                    for g in &sys.grains {
                        let i = usize::from(g.class);
                        c.n[i] += 1;
                        sum_u[i] += g.kin.u;
                    }
                    c.q.clear();
                    c.q.extend(
                        d.iter()
                            .zip(&sum_u)
                            .map(|(&d, &u)| formulas::transport_rate(d, u, sys.length)),
                    );
                    self.log.write_json(*ch, t, &c.scene(stamp, *place, d))?;
                }
                if let Some((c, place, ch)) = &mut self.count {
                    if sys.step > 0 && c.entrained_since + c.deposited_since > 0 {
                        // N(t) as a step: the previous N at this time first
                        self.log
                            .write_json(*ch, t, &c.before().scene(stamp, *place))?;
                    }
                    c.n = sys.grains.len();
                    self.log.write_json(*ch, t, &c.scene(stamp, *place))?;
                    c.entrained_since = 0;
                    c.deposited_since = 0;
                }
            }
        }
        Ok(())
    }
}

/// The note of a stage's bed scene (its span on the time axis, the data
/// encoding) and the 3-D panel's window it is placed for, as `bedload
/// layout --log` frames it: to the flow depth when the profile is drawn
/// (and a line above it with the `exchange` count, MODEL.md §15).
fn viewer_note(
    cfg: &Config,
    stage: Stage,
    fluid: &Fluid,
    length: f64,
    exchange: bool,
    file: Option<String>,
) -> (StageNote, NotePlace) {
    let (duration, other) = match stage {
        Stage::Spt => (cfg.spt.duration, ("mpt", cfg.mpt.duration)),
        Stage::Mpt => (cfg.mpt.duration, ("spt", cfg.spt.duration)),
    };
    let note = StageNote {
        stage: stage.name(),
        duration,
        other: Some(other),
        encoding: cfg.log.encoding.name(),
        file,
    };
    let d = cfg.particle.diameter;
    let top = Framing::content_top(d, cfg.flow.depth, fluid.coupling.is_some(), exchange);
    let framing = Framing::new(d, length, top);
    (note, framing.note_place())
}

/// `bedload.stage.STAGE`; with MODEL.md §15, the exchange's settings and
/// its rates at the start.
fn stage_record(
    sys: &System,
    cfg: &Config,
    fluid: &Fluid,
    exchange: Option<&Exchange>,
    duration: f64,
    steps: u64,
    graded_bed: Option<usize>,
) -> StageRecord {
    let d = cfg.particle.diameter;
    let coupled = fluid.coupling.as_ref();
    let p = cfg.params();
    let theta_f = fluid.shields_number(&p);
    let rates = exchange.map(|x| x.rates(theta_f));
    StageRecord {
        exchange: exchange.map(|_| ExchangeMode::Rate.name()),
        max_particles: exchange.map(|x| x.max_particles),
        theta_f: exchange.map(|_| theta_f),
        p_s: rates.map(|r| r.0),
        lambda: rates.map(|r| r.1),
        coupling: Some(
            if coupled.is_some() {
                CouplingMode::TwoWay
            } else {
                CouplingMode::None
            }
            .name(),
        ),
        fluid_every: Some(coupled.map_or(0, |c| c.fluid_every)),
        cells: Some(coupled.map_or(0, |c| c.column.grid.n as u64)),
        turbulence: Some(
            if fluid.turbulence.is_some() {
                TurbulenceMode::Langevin
            } else {
                TurbulenceMode::None
            }
            .name(),
        ),
        n_particles: Some(sys.grains.len() as u32),
        length: Some(sys.length),
        // a graded bed row's own count (MODEL.md §18a)
        n_bed: Some(graded_bed.map_or(u64::from(formulas::bed_count(sys.length, d)), |n| n as u64)),
        dt: Some(sys.dt),
        duration: Some(duration),
        steps: Some(steps),
    }
}

impl<'r, W: Write + Seek + Send + 'static, H: RecordHooks + ?Sized> RunSink for Recorder<'r, W, H> {
    type Error = LogError;
    type Stage<'a>
        = StageRecorder<'a, W, H>
    where
        Self: 'a;

    /// Register a stage's channels, write its metadata and its bed scene;
    /// the observer that records the stage.
    fn open_stage(
        &mut self,
        stage: Stage,
        sys: &System,
        fluid: &Fluid,
        exchange: Option<&Exchange>,
        steps: u64,
    ) -> Result<StageRecorder<'_, W, H>, LogError> {
        let (cfg, log) = (self.cfg, &mut *self.log);
        let graded = match stage {
            Stage::Mpt => self.graded.as_ref(),
            Stage::Spt => None,
        };
        let duration = match stage {
            Stage::Spt => cfg.spt.duration,
            Stage::Mpt => cfg.mpt.duration,
        };
        log.write_metadata(
            &stage.metadata_name(),
            stage_record(
                sys,
                cfg,
                fluid,
                exchange,
                duration,
                steps,
                graded.map(|g| g.row.len()),
            )
            .to_map(),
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
        let (mut count, mut class_count) = (None, None);
        let mut distributions = None;
        if cfg.log.scene && stage == Stage::Mpt {
            // a graded run's in units of d_m (particle.diameter, MODEL.md §18a)
            let ch = log.add_channel(TOPIC_MPT_SCENE_DISTRIBUTIONS, SCHEMA_SCENE)?;
            distributions = Some((Distributions::new(cfg.particle.diameter, sys.dt), ch));
        }
        if cfg.log.scene {
            let bed = log.add_channel(&stage.scene_bed_topic(), SCHEMA_SCENE)?;
            let d = cfg.particle.diameter;
            let n_bed = formulas::bed_count(sys.length, d);
            let name = self.hooks.log_name();
            let (note, place) =
                viewer_note(cfg, stage, fluid, sys.length, exchange.is_some(), name);
            let t0 = Time { sec: 0, nsec: 0 };
            let scene = match graded {
                // MODEL §18: the row, each sphere at its own diameter
                Some(g) => graded_bed_scene(
                    t0,
                    &BedLook {
                        diameters: g.diameters.clone(),
                        order: g.row.order().to_vec(),
                    },
                    sys.length,
                    &note,
                    place,
                ),
                None => bed_scene(t0, d, n_bed, sys.length, &note, place),
            };
            log.write_json(bed, 0.0, &scene)?;
            if graded.is_some() {
                let ch = log.add_channel(TOPIC_MPT_SCENE_CLASSES, SCHEMA_SCENE)?;
                class_count = Some((ClassCount::default(), place, ch));
            }
            if exchange.is_some() {
                let ch = log.add_channel(TOPIC_MPT_SCENE_EXCHANGE, SCHEMA_SCENE)?;
                count = Some((ExchangeCount::default(), place, ch));
            }
        }
        self.hooks.stage_started(stage, steps);
        Ok(StageRecorder {
            cfg,
            log,
            hooks: &mut *self.hooks,
            summary: &mut self.summary,
            stage,
            ch,
            graded: graded.map(|g| g.diameters.clone()),
            scene_every: u64::from(cfg.log.scene_every),
            frames: match graded {
                Some(g) => GrainFrames::graded(&g.diameters, cfg.log.scene_labels),
                None => GrainFrames::new(cfg.particle.diameter, cfg.log.scene_labels),
            },
            class_count,
            trails: Trails::new(),
            distributions,
            framed: Vec::new(),
            gone: Vec::new(),
            count,
            state: State::default(),
            stops: 0,
            pickups: 0,
            exchange: exchange.map(|_| ExchangeSums::default()),
            flow_every: u64::from(cfg.log.flow_every),
            flow_sums: FlowSums {
                // MODEL §12: skip the spin-up (20 s, or half a shorter stage)
                from_t: 20.0_f64.min(0.5 * duration),
                ..FlowSums::default()
            },
            fluct_sums: [0.0; 3],
        })
    }

    fn sized(&mut self, sizing: &Sizing) -> Result<(), LogError> {
        self.log
            .write_metadata(META_SIZING, sizing_record(sizing).to_map())?;
        self.summary.sizing = Some(*sizing);
        Ok(())
    }

    /// `bedload.grains` (MODEL.md §18a), before the MPT stage.
    fn graded_bed(&mut self, sediment: &GradedSediment, row: &BedRow) -> Result<(), LogError> {
        self.log
            .write_metadata(META_GRAINS, grains_record(self.cfg, sediment, row).to_map())?;
        self.graded = Some(GradedLog {
            diameters: sediment.diameters(),
            row: row.clone(),
        });
        Ok(())
    }

    /// The hooks asked with the stage's empty system at step 0; a stop
    /// there is an MPT stage of no steps.
    fn keep_going_before(&mut self, stage: Stage) -> bool {
        let waiting = System {
            step: 0,
            dt: self.cfg.time.dt,
            length: self.summary.sizing.map_or(0.0, |z| z.length),
            grains: Vec::new(),
        };
        let go = self.hooks.keep_going(stage, &waiting);
        if !go && stage == Stage::Mpt {
            self.summary.mpt = Some(StageCounts::default());
        }
        go
    }
}

impl<W: Write + Seek + Send + 'static, H: RecordHooks + ?Sized> StageSink
    for StageRecorder<'_, W, H>
{
    /// The stage's counts, with the flow and fluctuation statistics, into
    /// the run summary; the hooks told.
    fn finish(self, outcome: &StageOutcome, sys: &System) -> Result<(), LogError> {
        let mut counts = self.counts(outcome.totals, sys.time(), outcome.completed);
        counts.graded = outcome.graded;
        if let (Some(x), Some(totals)) = (self.exchange, outcome.exchange) {
            let k = x.steps.max(1) as f64;
            let d = self.cfg.particle.diameter;
            counts.exchange = Some(ExchangeStats {
                totals,
                mean_n: x.n / k,
                // MODEL §16: q_k = A3·d²·Σu/L
                mean_q: formulas::transport_rate(d, x.sum_u, k * sys.length),
                mean_theta_f: x.theta_f / k,
            });
        }
        self.hooks.stage_finished(self.stage, &counts);
        match self.stage {
            Stage::Spt => self.summary.spt = counts,
            Stage::Mpt => self.summary.mpt = Some(counts),
        }
        Ok(())
    }
}

impl<W: Write + Seek + Send + 'static, H: ?Sized> StageRecorder<'_, W, H> {
    /// The stage's counts, with the flow and fluctuation statistics.
    fn counts(&self, totals: StageTotals, t_end: f64, completed: bool) -> StageCounts {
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
                let u_star = self.cfg.flow.shear_velocity;
                FlowStats {
                    updates: f.updates,
                    from_t: f.from_t,
                    tau_wall: f.tau_wall / k,
                    drag: f.drag / k,
                    bed_stress: self.cfg.fluid.density * u_star * u_star,
                }
            }),
            exchange: None,
            graded: None,
            fluctuations: (n > 0.0).then(|| FluctuationStats {
                samples: n as u64,
                rms_u: (self.fluct_sums[1] / n).sqrt(),
                rms_v: (self.fluct_sums[2] / n).sqrt(),
            }),
        }
    }
}

/// `bedload.sizing`.
fn sizing_record(s: &Sizing) -> SizingRecord {
    SizingRecord {
        q_b: Some(s.q_b),
        mean_u_spt: Some(s.mean_u_spt),
        n_particles: Some(s.n_particles),
        length: Some(s.length),
        n_bed: Some(s.n_bed),
        tau_star: Some(s.tau_star),
        implied_q_b: Some(s.implied_q_b),
        q_star: Some(s.q_star),
        n_float: Some(s.n_float),
    }
}

/// `bedload.grains`: the class table with its nominal and realised
/// fractions and counts, both sets of reference sizes, and the bed row
/// (MODEL.md §18a).
fn grains_record(cfg: &Config, sediment: &GradedSediment, row: &BedRow) -> GrainsRecord {
    let realised = row.realised_fractions();
    let counts = row.class_counts();
    let d = sediment.diameters();
    let classes = d
        .iter()
        .enumerate()
        .map(|(i, &diameter)| GrainClassRecord {
            diameter,
            bed_fraction: sediment.fractions[i],
            realised_fraction: realised[i],
            n_bed: counts[i],
        })
        .collect();
    let sed = cfg.sediment.as_ref();
    GrainsRecord {
        classes: Some(classes),
        sizes: GrainSizes {
            d_m: sed.map(|s| s.mean_diameter()),
            d_g: sed.map(|s| s.geometric_mean_diameter()),
            d_m_realised: Some(row.realised_mean_diameter()),
            d_g_realised: Some(row.realised_geometric_mean_diameter()),
            sand_fraction: Some(row.realised_sand_fraction()),
            length: Some(row.length()),
            hiding: Some(
                if sediment.hiding {
                    "egiazaroff"
                } else {
                    "none"
                }
                .to_string(),
            ),
        },
        bed: Some(row.order().to_vec()),
    }
}

/// `bedload.end` (an addition to format 1): how the run ended.
fn end_record(summary: &RunSummary, classes: usize, error: Option<&str>) -> EndRecord {
    let stage = |c: &StageCounts| StageEnd {
        completed: Some(c.completed),
        t_end: Some(c.t_end),
        steps: Some(c.totals.steps),
        bed_contacts: Some(c.totals.bed_contacts),
        stops: Some(c.stops),
        collisions: Some(c.totals.collisions),
        multi_steps: Some(c.totals.multi_steps),
        cap_hits: Some(c.totals.cap_hits),
        segment_corrections: Some(c.totals.segment_corrections),
    };
    let mut stages = BTreeMap::from([(Stage::Spt, stage(&summary.spt))]);
    if let Some(mpt) = &summary.mpt {
        stages.insert(Stage::Mpt, stage(mpt));
    }
    let x = summary.mpt.and_then(|m| m.exchange).map(|x| x.totals);
    // MODEL §18b's counters, only with more than one class
    let g = summary.mpt.and_then(|m| m.graded).filter(|_| classes > 1);
    EndRecord {
        run: EndFields {
            completed: Some(summary.completed()),
            error: error.map(str::to_string),
            exchange_entrained: x.map(|x| x.entrained),
            exchange_deposited: x.map(|x| x.deposited),
            exchange_blocked: x.map(|x| x.blocked),
            exchange_cap_hits: x.map(|x| x.capped),
            rebound_hidden_arc: g.map(|g| g.rebound_hidden_arc),
            contacts_inside_envelope: g
                .map(|g| ClassCounts(g.contacts_inside_envelope[..classes].to_vec())),
            overlap_pairs: g.map(|g| g.overlap_pairs),
            ..EndFields::default()
        },
        stages,
    }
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
    write_run_metadata(cfg, preset, &mut log)?;
    let mut rec = Recorder {
        cfg,
        log: &mut log,
        hooks,
        summary: RunSummary {
            spt: StageCounts::default(),
            sizing: None,
            mpt: None,
        },
        graded: None,
    };
    let run = run_sequence(&cfg.run_plan(), &mut rec);
    let summary = rec.summary;
    match run {
        Ok(_) => {
            log.write_metadata(
                META_END,
                end_record(&summary, cfg.class_count(), None).to_map(),
            )?;
            Ok((summary, log.finish()?))
        }
        Err(RunError::Sink(e)) => Err(RunError::Sink(e)),
        Err(e) => {
            log.write_metadata(
                META_END,
                end_record(&summary, cfg.class_count(), Some(&e.to_string())).to_map(),
            )?;
            log.finish()?;
            Err(e)
        }
    }
}

/// `bedload.run`: format, software, seed, preset and the full config.
fn write_run_metadata<W: Write + Seek + Send + 'static>(
    cfg: &Config,
    preset: &str,
    log: &mut LogWriter<W>,
) -> Result<(), RecordError> {
    log.set_data_encoding(cfg.log.encoding);
    let config_json = serde_json::to_string(cfg).map_err(LogError::Json)?;
    let run = RunRecord {
        format: Some(FORMAT_VERSION.to_string()),
        software: Some(crate::software()),
        seed: Some(cfg.seed.to_string()),
        preset: Some(preset.to_string()),
        config: Some(config_json),
        encoding: Some(cfg.log.encoding.name().to_string()),
    };
    log.write_metadata(META_RUN, run.to_map())?;
    Ok(())
}
