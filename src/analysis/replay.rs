//! Replay of one log: stream its messages in file order and feed the
//! accumulators of each stage.
//!
//! Per stage, a *sample* is one particle in one `state` message with
//! `step ≥ k0`, where `k0 = ⌊skip/Δt⌋ + 1` is the first step whose end time
//! is later than `--skip` (step 0, the initial state, is never a sample).
//! Events of steps before `k0` are ignored too. The analysed duration is
//! `T = (steps) · Δt`, and `N·T = samples · Δt`, so the rates per particle
//! per second are `count / (samples · Δt)`.

use std::collections::BTreeMap;
use std::path::Path;

use crate::analysis::accumulate::{Bins, Profile, Windows};
use crate::analysis::classes::GradedStage;
use crate::analysis::decode::{
    decode_bed, decode_collision, decode_event_as, decode_msgpack, decode_pickup, decode_state_as,
    DecodeError, StateBuf,
};
use crate::analysis::events::{BedStats, CollisionStats};
use crate::analysis::exchange::{ExchangeAcc, ExchangeParams, ExchangeResult, TrackerEffect};
use crate::analysis::flow::{FlowAcc, FlowParams, TurbAcc};
use crate::analysis::graded::{GradedError, Material, RealisedSizes};
use crate::analysis::lift::{LiftAcc, LiftParams};
use crate::analysis::saltation::{SaltationTracker, Saltations};
use crate::analysis::{AnalysisError, LogResult, Options, RunParams};
use crate::log::encoding::Encoding;
use crate::log::messages::{BedCollision, FlowProfile, ParticleCollision, Pickup};
use crate::log::metadata::{GrainsRecord, MetaRecord, SizingRecord, StageRecord};
use crate::log::reader::{Item, LogReader, MessageRef};
use crate::log::run::check_run;
use crate::log::topics::{self, Stage, TopicKind};

/// One snapshot of the MPT grains (Fig. 8).
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// Time, s.
    pub t: f64,
    /// Ids.
    pub id: Vec<u32>,
    /// Wrapped x, m.
    pub x: Vec<f64>,
    /// Heights above the bed-sphere centres, m.
    pub y: Vec<f64>,
}

/// A grain's path for Fig. 9.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trajectory {
    /// Particle id.
    pub id: u32,
    /// End-of-step points `(xu, y)`, m.
    pub points: Vec<(f64, f64)>,
    /// Particle-collision points `(xu, y)`, m.
    pub collisions: Vec<(f64, f64)>,
    /// Bed-contact points `(xu, y)`, m.
    pub contacts: Vec<(f64, f64)>,
    last_x: f64,
    last_xu: f64,
}

/// Everything accumulated for one stage of one log.
#[derive(Debug, Clone)]
pub struct StageResult {
    /// The stage.
    pub stage: Stage,
    /// Samples per height bin.
    pub profile: Profile,
    /// Per-window accumulators.
    pub windows: Windows,
    /// Bed contacts.
    pub bed: BedStats,
    /// Particle collisions (and `multi`).
    pub coll: CollisionStats,
    /// Complete saltations (a compact store, see [`Saltations`]).
    pub saltations: Saltations,
    /// Index of the log among the inputs (the pooled result: the first's).
    pub log_index: usize,
    /// Analysed steps.
    pub steps: u64,
    /// `samples · Δt`, particle-seconds (`N·T`).
    pub particle_seconds: f64,
    /// `steps · Δt`, s (`T`).
    pub duration: f64,
    /// Time of the first and last analysed state, s.
    pub t_first: f64,
    /// Time of the last analysed state, s.
    pub t_last: f64,
    /// Largest particle count of a state.
    pub max_particles: usize,
    /// `L`, m, and where it came from.
    pub length: Option<(f64, String)>,
    /// Steps missing between consecutive states (should be 0).
    pub step_gaps: u64,
    /// Fig. 8 snapshots (MPT only, first log).
    pub snapshots: Vec<Snapshot>,
    /// Fig. 9 paths of every grain (up to 64) over the span (MPT only).
    pub trajectories: Vec<Trajectory>,
    /// The run's `d`, `Δt` and `u*` (the analyser's one record of them).
    pub run: RunParams,
    /// First analysed step, `k0 = ⌊skip/Δt⌋ + 1`.
    pub k0: u64,
    /// The coupled column after `--skip` (MODEL.md §14; coupled runs).
    pub flow: Option<FlowAcc>,
    /// The fluctuations by height bin (MODEL.md §14; turbulent runs).
    pub turbulence: Option<TurbAcc>,
    /// The config values of §14 (absent in older logs).
    pub flow_params: Option<FlowParams>,
    /// The statistics of MODEL.md §16 (MPT stage of exchange logs only).
    pub exchange: Option<ExchangeResult>,
    /// The lift by height bin (MODEL.md §17a; logs with the lift on).
    pub lift: Option<LiftAcc>,
    /// The sums per size class (MODEL.md §18d; the MPT stage of a log
    /// with a `bedload.grains` record only).
    pub graded: Option<GradedStage>,
}

impl StageResult {
    /// Samples.
    pub fn samples(&self) -> u64 {
        self.profile.total
    }
    /// Mean particles per step, `N`.
    pub fn n_mean(&self) -> f64 {
        if self.steps == 0 {
            f64::NAN
        } else {
            self.samples() as f64 / self.steps as f64
        }
    }
    /// Transport rate `q = N·A3·d²·mean(u)/L`, m²/s; in a graded stage
    /// `Σ q_i`, each class with its own `d_i` (MODEL.md §18d).
    pub fn q(&self) -> Option<f64> {
        let (l, _) = self.length.as_ref()?;
        if let Some(g) = &self.graded {
            let q: f64 = g.q(self.steps, *l).iter().sum();
            return q.is_finite().then_some(q);
        }
        let q = crate::formulas::transport_rate(
            self.run.d,
            self.n_mean() * self.profile.mean_u_all(),
            *l,
        );
        q.is_finite().then_some(q)
    }
}

struct StageAcc {
    r: StageResult,
    k0: u64,
    last_step: Option<u64>,
    tracker: SaltationTracker,
    inv_d: f64,
    offset: f64,
    /// Smallest |xu − x| > 0 seen: `L` when a grain has wrapped once.
    wrap_l: f64,
    snap_steps: Vec<u64>,
    traj_from: u64,
    traj_to: u64,
    want_traj: bool,
    flow_params: Option<FlowParams>,
    exchange: Option<ExchangeAcc>,
    ex_params: Option<ExchangeParams>,
    deposited: Vec<u32>,
    lift_params: Option<LiftParams>,
    /// The last state's samples for the lift, `(bin, y, u, uf)`, held until
    /// the `/mpt/flow` message of the same step (if any) has been read.
    lift_pending: Vec<(Result<usize, bool>, f64, f64, f64)>,
    lift_pending_step: u64,
}

fn steps_of(t: f64, dt: f64) -> f64 {
    // Robust floor of t/dt for t a multiple of dt.
    (t / dt + 1e-9).floor()
}

/// What a stage's accumulator needs of the logged config besides the run's
/// parameters (each absent when the config has no such option or is older).
#[derive(Debug, Clone, Copy)]
struct ConfigParams<'a> {
    flow: Option<FlowParams>,
    exchange: Option<ExchangeParams>,
    lift: Option<LiftParams>,
    /// The size classes (`bedload.grains`), for the MPT stage.
    graded: Option<&'a GradedStage>,
    /// `--by class`: the centre height hop heights are measured from, m
    /// (MODEL.md §18d's `(d_i + d_m')/2`).
    hop_datum: Option<f64>,
}

impl StageAcc {
    fn new(
        stage: Stage,
        bins: Bins,
        o: &Options,
        p: &RunParams,
        from_config: ConfigParams<'_>,
        figures: bool,
    ) -> Result<Self, AnalysisError> {
        let ConfigParams {
            flow: flow_params,
            exchange: ex_params,
            lift: lift_params,
            graded,
            hop_datum,
        } = from_config;
        let spw = o.window / p.dt;
        if (spw - spw.round()).abs() > 1e-6 * spw.max(1.0) || spw.round() < 1.0 {
            return Err(AnalysisError::Options(format!(
                "--window {} s is not a whole number of time steps (dt = {} s)",
                o.window, p.dt
            )));
        }
        let k0 = steps_of(o.skip, p.dt) as u64 + 1;
        let mpt = stage == Stage::Mpt && figures;
        let s0 = (o.snapshot_at / p.dt).round() as u64;
        let every = ((o.snapshot_every / p.dt).round() as u64).max(1);
        let snap_steps = if mpt {
            (0..10).map(|k| s0 + k * every).collect()
        } else {
            Vec::new()
        };
        let traj_to = s0 + ((o.trajectory_span / p.dt).round() as u64);
        Ok(StageAcc {
            r: StageResult {
                stage,
                profile: Profile::new(bins),
                windows: Windows::new(bins, spw.round() as u64),
                bed: BedStats::default(),
                coll: CollisionStats::new(bins),
                saltations: Saltations::new(),
                log_index: 0,
                steps: 0,
                particle_seconds: 0.0,
                duration: 0.0,
                t_first: f64::NAN,
                t_last: f64::NAN,
                max_particles: 0,
                length: None,
                step_gaps: 0,
                snapshots: Vec::new(),
                trajectories: Vec::new(),
                run: *p,
                k0,
                flow: None,
                turbulence: None,
                flow_params,
                exchange: None,
                lift: lift_params.map(|lp| {
                    // the column's deviation is known exactly only when
                    // every update is logged (MODEL §17a)
                    let exact = stage != Stage::Mpt || !lp.coupled || lp.every_update_logged;
                    LiftAcc::new(bins, exact)
                }),
                graded: graded
                    .filter(|_| stage == Stage::Mpt)
                    .map(|g| g.clone().with_bins(bins)),
            },
            k0,
            last_step: None,
            tracker: match hop_datum {
                Some(datum) => SaltationTracker::new(p.d).with_datum(datum),
                None => SaltationTracker::new(p.d),
            },
            inv_d: 1.0 / p.d,
            offset: o.height_origin.offset(p.zero_level),
            wrap_l: f64::INFINITY,
            snap_steps,
            traj_from: s0,
            traj_to,
            want_traj: mpt && o.trajectory_grains > 0,
            flow_params,
            exchange: (stage == Stage::Mpt && ex_params.is_some_and(|p| p.rate_mode)).then(|| {
                let acc = ExchangeAcc::new(ex_params, k0, spw.round() as u64);
                match graded {
                    Some(g) => acc.with_class_diameters(&g.sizes.diameters, p.d),
                    None => acc,
                }
            }),
            ex_params,
            deposited: Vec::new(),
            lift_params,
            lift_pending: Vec::new(),
            lift_pending_step: 0,
        })
    }

    fn state(&mut self, s: &StateBuf) -> Result<(), String> {
        if self.want_traj {
            self.follow_trajectories(s);
        }
        if self.exchange.is_none() && self.r.stage == Stage::Mpt && s.blocked.is_some() {
            // an exchange log whose config does not say so (LOG-FORMAT.md)
            let spw = self.r.windows.steps_per_window;
            self.exchange = Some(ExchangeAcc::new(self.ex_params, self.k0, spw));
        }
        if let Some(ex) = &mut self.exchange {
            ex.state(s, &mut self.deposited);
            for &id in &self.deposited {
                self.tracker.end(id);
            }
        }
        if s.step == 0 || s.step < self.k0 {
            return Ok(());
        }
        if let Some(g) = &mut self.r.graded {
            g.add_scaled(s, self.inv_d, self.offset)?;
        }
        self.count_step(s);
        self.add_samples(s);
        if self.tracker.any_open() {
            for i in 0..s.id.len() {
                self.tracker.sample(s.id[i], s.y[i]);
            }
        }
        if self.r.length.is_none() {
            for i in 0..s.id.len() {
                let w = (s.xu[i] - s.x[i]).abs();
                if w > 1e-9 && w < self.wrap_l {
                    self.wrap_l = w;
                }
            }
        }
        if self.snap_steps.contains(&s.step) {
            self.r.snapshots.push(Snapshot {
                t: s.t,
                id: s.id.clone(),
                x: s.x.clone(),
                y: s.y.clone(),
            });
        }
        Ok(())
    }

    /// Fig. 9: every grain (up to 64) is followed over the trajectory span;
    /// the figure picks those with the most collisions in it.
    fn follow_trajectories(&mut self, s: &StateBuf) {
        if s.step <= self.traj_to && self.r.trajectories.is_empty() {
            self.r.trajectories =
                s.id.iter()
                    .take(64)
                    .map(|&id| Trajectory {
                        id,
                        ..Default::default()
                    })
                    .collect();
        }
        for tr in &mut self.r.trajectories {
            if let Some(i) = s.id.iter().position(|&x| x == tr.id) {
                tr.last_x = s.x[i];
                tr.last_xu = s.xu[i];
                if s.step >= self.traj_from && s.step <= self.traj_to {
                    tr.points.push((s.xu[i], s.y[i]));
                }
            }
        }
    }

    /// The step's counters: gaps, times, particle-seconds, multi-event steps.
    fn count_step(&mut self, s: &StateBuf) {
        if let Some(last) = self.last_step {
            if s.step > last + 1 {
                self.r.step_gaps += s.step - last - 1;
            }
        }
        self.last_step = Some(s.step);
        if self.r.steps == 0 {
            self.r.t_first = s.t;
        }
        self.r.t_last = s.t;
        self.r.steps += 1;
        self.r.max_particles = self.r.max_particles.max(s.id.len());
        self.r.particle_seconds += s.id.len() as f64 * self.r.run.dt;
        if s.multi > 0 {
            self.r.coll.steps_multi += 1;
            self.r.coll.max_multi = self.r.coll.max_multi.max(s.multi);
        }
    }

    /// Every grain's sample into the profile and its window, and with
    /// turbulence its fluctuations by height bin (MODEL §14).
    fn add_samples(&mut self, s: &StateBuf) {
        let win = self.r.windows.step(s.step - self.k0);
        let (inv_d, off) = (self.inv_d, self.offset);
        let turb = match (&self.flow_params, s.uf.is_empty() || s.vf.is_empty()) {
            (Some(fp), false) => Some((
                fp,
                self.r
                    .turbulence
                    .get_or_insert_with(|| TurbAcc::new(self.r.profile.bins)),
            )),
            _ => None,
        };
        match turb {
            None => {
                for ((&y, &u), &v) in s.y.iter().zip(&s.u).zip(&s.v) {
                    let at = self.r.profile.add(y * inv_d - off, u, v);
                    win.add_at(at, u);
                }
            }
            Some((fp, t)) => {
                for i in 0..s.y.len() {
                    let at = self.r.profile.add(s.y[i] * inv_d - off, s.u[i], s.v[i]);
                    win.add_at(at, s.u[i]);
                    t.add(fp, at, s.y[i], s.uf[i], s.vf[i]);
                }
            }
        }
        if self.lift_params.is_some() {
            self.lift_samples(s);
        }
    }

    /// The step's samples for the lift (MODEL §17a), kept until the
    /// column's message of the same step, if any, is read.
    fn lift_samples(&mut self, s: &StateBuf) {
        self.flush_lift();
        let (inv_d, off) = (self.inv_d, self.offset);
        let bins = self.r.profile.bins;
        let turbulent = s.uf.len() == s.y.len();
        self.lift_pending_step = s.step;
        self.lift_pending.extend((0..s.y.len()).map(|i| {
            let uf = if turbulent { s.uf[i] } else { 0.0 };
            (bins.locate(s.y[i] * inv_d - off), s.y[i], s.u[i], uf)
        }));
    }

    /// The held lift samples into the lift table, with the deviation in force.
    fn flush_lift(&mut self) {
        if let (Some(p), Some(acc)) = (&self.lift_params, &mut self.r.lift) {
            for (at, y, u, uf) in self.lift_pending.drain(..) {
                acc.add(p, at, y, u, uf);
            }
        }
    }

    fn in_traj(&self, step: u64) -> bool {
        self.want_traj && step >= self.traj_from && step <= self.traj_to
    }

    fn bed(&mut self, b: &BedCollision, u_star: f64) {
        if self.in_traj(b.step) {
            if let Some(tr) = self.r.trajectories.iter_mut().find(|t| t.id == b.id) {
                tr.contacts.push((b.xu, b.y));
            }
        }
        if b.step < self.k0 {
            return;
        }
        self.r.bed.add(b, u_star);
        self.tracker
            .bed_contact(b.id, b.t, b.xu, b.y, b.stopped, b.class.unwrap_or(0));
        if let Some(g) = &mut self.r.graded {
            g.bed(b.class, b.stopped);
        }
        if let Some(ex) = &mut self.exchange {
            ex.bed(b);
        }
    }

    fn pickup(&mut self, k: &Pickup) {
        if k.step >= self.k0 {
            self.r.bed.pickups += 1;
        }
        if let Some(ex) = &mut self.exchange {
            if let TrackerEffect::Start(id, t, xu, y) = ex.pickup(k) {
                self.tracker.start(id, t, xu, y, k.class.unwrap_or(0));
            }
        }
    }

    /// A particle collision; `stats`: it enters the collision statistics
    /// (else only the grains' paths and hop apexes: `--by class`, a
    /// collision with a grain of another class).
    fn collision(&mut self, c: &ParticleCollision, stats: bool) {
        if self.in_traj(c.step) {
            let l = self.r.length.as_ref().map(|x| x.0);
            for (id, x, y) in [(c.i, c.xi, c.yi), (c.j, c.xj, c.yj)] {
                if let Some(tr) = self.r.trajectories.iter_mut().find(|t| t.id == id) {
                    let mut xu = x + (tr.last_xu - tr.last_x);
                    if let Some(l) = l {
                        if xu - tr.last_xu > 0.5 * l {
                            xu -= l;
                        } else if xu - tr.last_xu < -0.5 * l {
                            xu += l;
                        }
                    }
                    tr.collisions.push((xu, y));
                }
            }
        }
        if c.step < self.k0 {
            return;
        }
        if stats {
            let (inv_d, off) = (self.inv_d, self.offset);
            self.r.coll.add(c, |y| y * inv_d - off);
            if let Some(g) = &mut self.r.graded {
                g.collision(c.class_i, c.class_j);
            }
        }
        self.tracker.collision(c.i, c.yi);
        self.tracker.collision(c.j, c.yj);
    }

    fn flow(&mut self, m: &FlowProfile) -> Result<(), String> {
        if let Some(ex) = &mut self.exchange {
            ex.flow(m);
        }
        if let Some(p) = self.lift_params {
            // MODEL §17a: the latest message at or before a sample's step
            if m.step > self.lift_pending_step {
                self.flush_lift();
            }
            if let Some(acc) = &mut self.r.lift {
                acc.flow(&p, m);
            }
            self.flush_lift();
        }
        let spw = self.r.windows.steps_per_window;
        let k0 = self.k0;
        self.r
            .flow
            .get_or_insert_with(|| FlowAcc::new(k0, spw))
            .add(m)
    }

    fn finish(mut self, log_index: usize) -> Result<StageResult, AnalysisError> {
        self.flush_lift();
        if let Some(f) = &mut self.r.flow {
            f.finish();
        }
        let spill_err = |what: String| AnalysisError::Output {
            path: "the analysis's temporary store".into(),
            what,
        };
        self.r.windows.finish().map_err(spill_err)?;
        self.tracker.done.check().map_err(spill_err)?;
        if self.r.length.is_none() && self.wrap_l.is_finite() {
            // Round to whole bed spacings (L = n_b·d).
            let nb = f64::from(crate::formulas::bed_count(self.wrap_l, self.r.run.d));
            self.r.length = Some((
                nb * self.r.run.d,
                "inferred from the first wrap of x".into(),
            ));
        }
        self.r.duration = self.r.steps as f64 * self.r.run.dt;
        self.r.exchange = self.exchange.map(ExchangeAcc::finish);
        self.r.saltations = self.tracker.done;
        self.r.log_index = log_index;
        Ok(self.r)
    }
}

/// `--by class`: the class analysed and what its one-class analysis needs.
#[derive(Debug, Clone, Copy)]
struct SelectedClass {
    class: u8,
    /// `d_i`, m: the analysis's `d`.
    diameter: f64,
    /// `(d_i + d_m')/2`, m: hop heights above a mean-size crest.
    hop_datum: f64,
    /// `n_i`, the class's bed spheres (its surface grains `n_i/A2`).
    n_bed: u32,
    /// `ξ_i` (MODEL.md §18c): the class's `θ_c,i = θ_c·ξ_i`.
    hiding: f64,
}

impl SelectedClass {
    /// A state reduced to this class's grains (a graded log's `class`
    /// names them), with the step's `blocked` and `capped` of the class
    /// (`blocked_class`, `capped_class`; absent in logs without them).
    /// Whether the class's `blocked` and `capped` are known (or not needed).
    fn keep_own(&self, s: &mut StateBuf) -> Result<bool, String> {
        if s.id.is_empty() {
            s.class = None;
        } else {
            let Some(class) = s.class.take() else {
                return Err(format!(
                    "step {}: no `class` in the state of a log with a bedload.grains record",
                    s.step
                ));
            };
            if class.len() != s.id.len() {
                return Err(format!(
                    "step {}: `class` has {} values for {} grains",
                    s.step,
                    class.len(),
                    s.id.len()
                ));
            }
            let keep = |v: &mut Vec<f64>| {
                if v.len() == class.len() {
                    let mut k = class.iter();
                    v.retain(|_| k.next() == Some(&self.class));
                }
            };
            for v in [
                &mut s.x, &mut s.xu, &mut s.y, &mut s.u, &mut s.v, &mut s.uf, &mut s.vf,
            ] {
                keep(v);
            }
            let mut k = class.iter();
            s.id.retain(|_| k.next() == Some(&self.class));
        }
        let of = |v: &Option<Vec<u32>>| {
            v.as_ref()
                .and_then(|v| v.get(usize::from(self.class)).copied())
        };
        let mut known = true;
        if s.blocked.is_some() {
            let (b, c) = (of(&s.blocked_class), of(&s.capped_class));
            known = b.is_some() && c.is_some();
            // unknown: counted as 0 (and a warning says so)
            s.blocked = Some(b.unwrap_or(0));
            s.capped = Some(c.unwrap_or(0));
        }
        s.blocked_class = None;
        s.capped_class = None;
        s.overlaps = None;
        Ok(known)
    }
}

/// The `bedload.grains` record of a log (`None` for a log of one class):
/// read up to the record or the first MPT message, whichever comes first.
///
/// # Errors
/// The file cannot be read, or the record does not parse.
pub fn read_grains(path: &Path) -> Result<Option<GrainsRecord>, AnalysisError> {
    let mut reader = LogReader::open(path)?;
    reader.skip_scene_chunks(true);
    while let Some(item) = reader.next_item()? {
        match item {
            Item::Metadata(m) if m.name == topics::META_GRAINS => {
                return Ok(Some(GrainsRecord::from_map(&m.map)?));
            }
            Item::Message(msg) if msg.channel.stage == Some(Stage::Mpt) => return Ok(None),
            _ => {}
        }
    }
    Ok(None)
}

/// A recorded `L` the analysis can use.
fn valid_length(l: Option<f64>) -> Option<f64> {
    l.filter(|l| *l > 0.0 && l.is_finite())
}

fn decode_err(topic: &str, log_time: u64, e: impl std::fmt::Display) -> AnalysisError {
    AnalysisError::Decode {
        topic: topic.to_string(),
        log_time,
        what: e.to_string(),
    }
}

/// Replays one log. `log_index` tags its saltations; `figures` enables the
/// snapshot and trajectory collection (Figs. 8–9).
pub fn analyse_log(
    path: &Path,
    log_index: usize,
    o: &Options,
    figures: bool,
) -> Result<LogResult, AnalysisError> {
    // the options checked (and the bins built) before the file is opened
    let mut replay = Replay::new(o, figures)?;
    let mut reader = LogReader::open(path)?;
    // the analysis never reads viewer frames
    reader.skip_scene_chunks(true);
    while let Some(item) = reader.next_item()? {
        match item {
            Item::Metadata(m) => replay.metadata(m)?,
            Item::Message(msg) => replay.message(&msg)?,
        }
    }
    let truncation = reader.truncation().cloned();
    let Some(run) = replay.run.take() else {
        let why = match &truncation {
            Some(t) => format!(" (the file is cut at byte {} of {})", t.offset, t.file_len),
            None => String::new(),
        };
        return Err(crate::log::run::RunRecordError::NotBedload(why).into());
    };
    let params = replay.params.expect("params are set with run");
    let mut warnings = Vec::new();
    if let Some(t) = &truncation {
        warnings.push(t.describe());
    }
    let stages = replay.finish_stages(log_index, &mut warnings)?;
    if replay.class_counts_missing {
        warnings.push(
            "--by class: the states carry no blocked_class and capped_class (a log recorded before they were written): the class's blocked and capped candidates are unknown and counted as 0".into(),
        );
    }
    let label = path
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string());
    Ok(LogResult {
        path: path.to_path_buf(),
        label,
        file_len: reader.file_len(),
        library: reader.library().map(str::to_string),
        run,
        params,
        flow_params: replay.flow_params,
        // the sizing's q_B is the mixture's, not a class's
        sizing: replay.sizing.filter(|_| o.class.is_none()),
        grains: replay.grains,
        stage_meta: replay.stage_meta,
        truncation,
        stages,
        warnings,
    })
}

/// What a replay has read so far: the run's records and a stage
/// accumulator per stage met.
struct Replay<'o> {
    o: &'o Options,
    bins: Bins,
    wanted: Vec<Stage>,
    figures: bool,
    run: Option<crate::log::metadata::RunRecord>,
    params: Option<RunParams>,
    flow_params: Option<FlowParams>,
    ex_params: Option<ExchangeParams>,
    lift_params: Option<LiftParams>,
    sizing: Option<SizingRecord>,
    stage_meta: BTreeMap<&'static str, StageRecord>,
    /// `ρ`, `s`, `g` of the logged config (checked when a graded log needs them).
    material: Option<Result<Material, GradedError>>,
    grains: Option<GrainsRecord>,
    graded: Option<GradedStage>,
    end: Option<crate::log::metadata::EndRecord>,
    /// `--by class`: the class analysed (from `bedload.grains`).
    selected: Option<SelectedClass>,
    /// `--by class`: a state without `blocked_class` and `capped_class`.
    class_counts_missing: bool,
    acc: [Option<StageAcc>; 2],
    buf: StateBuf,
}

impl<'o> Replay<'o> {
    fn new(o: &'o Options, figures: bool) -> Result<Self, AnalysisError> {
        Ok(Replay {
            o,
            bins: o.validate()?,
            wanted: if o.class.is_some() {
                vec![Stage::Mpt]
            } else {
                o.stage_list()
            },
            figures,
            run: None,
            params: None,
            flow_params: None,
            ex_params: None,
            lift_params: None,
            sizing: None,
            stage_meta: BTreeMap::new(),
            material: None,
            grains: None,
            graded: None,
            end: None,
            selected: None,
            class_counts_missing: false,
            acc: [None, None],
            buf: StateBuf::default(),
        })
    }

    /// `bedload.run` (the first one), `bedload.sizing`, `bedload.stage.*`.
    fn metadata(&mut self, m: crate::log::reader::Metadata) -> Result<(), AnalysisError> {
        if m.name == topics::META_RUN && self.run.is_none() {
            let r = check_run(Some(&m.map))?;
            let cfg: crate::config::Config = r.typed_config()?;
            let run = RunParams::from_config(&cfg)?;
            self.params = Some(run);
            let fp = FlowParams::from_config(&cfg, run);
            self.flow_params = Some(fp);
            self.lift_params = LiftParams::from_config(&cfg, fp);
            self.ex_params = ExchangeParams::from_config(&cfg);
            self.material = Some(Material::from_config(&cfg));
            self.run = Some(r);
        } else if m.name == topics::META_GRAINS {
            self.grains(GrainsRecord::from_map(&m.map)?)?;
        } else if m.name == topics::META_END {
            // MODEL §18b's counters for the graded statistics; a record that
            // does not read leaves them unknown (the analysis needs none)
            self.end = crate::log::metadata::EndRecord::from_map(&m.map).ok();
        } else if m.name == topics::META_SIZING {
            self.sizing = Some(SizingRecord::from_map(&m.map)?);
        } else if let Some(s) = Stage::from_metadata_name(&m.name) {
            self.stage_meta
                .insert(s.name(), StageRecord::from_map(&m.map)?);
        }
        Ok(())
    }

    /// `bedload.grains`: the realised sizes of the row (MODEL.md §18a) for
    /// the per-class statistics of the MPT stage.
    fn grains(&mut self, g: GrainsRecord) -> Result<(), AnalysisError> {
        let bad = |what: String| AnalysisError::Grains(what);
        let Some(material) = &self.material else {
            return Err(bad("before the bedload.run record".into()));
        };
        let material = material.clone().map_err(|e| bad(e.to_string()))?;
        let Some(classes) = &g.classes else {
            return Err(bad("no `classes`".into()));
        };
        let Some(length) = g.sizes.length else {
            return Err(bad("no `length`".into()));
        };
        let d: Vec<f64> = classes.iter().map(|c| c.diameter).collect();
        let n: Vec<u32> = classes.iter().map(|c| c.n_bed).collect();
        let sizes = RealisedSizes::new(&d, &n, length).map_err(|e| bad(e.to_string()))?;
        if self.acc[Stage::Mpt as usize].is_some() {
            return Err(bad("after the first MPT message".into()));
        }
        if let Some(c) = self.o.class {
            // `--by class`: one class's grains as a log of one class
            let i = usize::from(c);
            if i >= sizes.len() {
                return Err(AnalysisError::Options(format!(
                    "--by class: class {c} beyond the log's {} classes",
                    sizes.len()
                )));
            }
            let d_i = sizes.diameters[i];
            let hiding = match g.sizes.hiding.as_deref() {
                Some("none") => 1.0,
                _ => crate::formulas::egiazaroff_hiding(d_i / sizes.mean),
            };
            self.selected = Some(SelectedClass {
                class: c,
                diameter: d_i,
                hop_datum: 0.5 * (d_i + sizes.mean),
                n_bed: sizes.counts[i],
                hiding,
            });
            return Ok(());
        }
        self.graded = Some(GradedStage::new(sizes, material));
        self.grains = Some(g);
        Ok(())
    }

    /// A data message of a wanted stage, decoded by its channel's encoding
    /// into the stage's accumulator; viewer frames and other topics are
    /// passed over.
    fn message(&mut self, msg: &MessageRef<'_>) -> Result<(), AnalysisError> {
        let ch = msg.channel;
        let (Some(stage), kind) = (ch.stage, ch.kind) else {
            return Ok(());
        };
        if matches!(kind, TopicKind::Scene | TopicKind::Other) || !self.wanted.contains(&stage) {
            return Ok(());
        }
        let Some(p) = self.params else {
            return Err(AnalysisError::MessageBeforeRun(ch.topic.clone()));
        };
        let bad = |e: DecodeError| decode_err(&ch.topic, msg.log_time, e);
        let Some(enc) = Encoding::from_name(&ch.message_encoding) else {
            let what = format!(
                "message encoding `{}`, expected msgpack or json",
                ch.message_encoding
            );
            return Err(decode_err(&ch.topic, msg.log_time, what));
        };
        if self.o.class.is_some() && self.selected.is_none() {
            return Err(AnalysisError::Options(
                "--by class: the log has no bedload.grains record before its MPT stage: it is a log of one size class, and --by class needs a graded log (a [sediment] table of more than one class)".into(),
            ));
        }
        let sel = self.selected;
        let slot = &mut self.acc[stage as usize];
        if slot.is_none() {
            let (p, exchange) = match sel {
                // the class's grains as a log of one class of diameter d_i:
                // its Shields number and critical value (with hiding)
                Some(c) => (
                    RunParams { d: c.diameter, ..p },
                    self.ex_params.map(|mut x| {
                        x.run.d = c.diameter;
                        if let Some(r) = &mut x.pickup {
                            r.theta_c *= c.hiding;
                        }
                        x
                    }),
                ),
                None => (p, self.ex_params),
            };
            let acc = StageAcc::new(
                stage,
                self.bins,
                self.o,
                &p,
                ConfigParams {
                    flow: self.flow_params,
                    exchange,
                    lift: self.lift_params,
                    graded: self.graded.as_ref(),
                    hop_datum: sel.map(|c| c.hop_datum),
                },
                self.figures,
            )?;
            *slot = Some(acc);
        }
        let a = slot.as_mut().expect("stage accumulator just created");
        let mine = |c: Option<u8>| sel.is_none_or(|s| c == Some(s.class));
        match kind {
            TopicKind::State => {
                decode_state_as(enc, msg.data, &mut self.buf).map_err(bad)?;
                if let Some(c) = sel {
                    let counted = c
                        .keep_own(&mut self.buf)
                        .map_err(|e| decode_err(&ch.topic, msg.log_time, e))?;
                    self.class_counts_missing |= !counted;
                }
                a.state(&self.buf)
                    .map_err(|e| decode_err(&ch.topic, msg.log_time, e))?;
            }
            TopicKind::Bed => {
                let b = decode_event_as(enc, msg.data, decode_bed).map_err(bad)?;
                if mine(b.class) {
                    a.bed(&b, p.u_star);
                }
            }
            TopicKind::Pickup => {
                let k: Pickup = decode_event_as(enc, msg.data, decode_pickup).map_err(bad)?;
                if mine(k.class) {
                    a.pickup(&k);
                }
            }
            TopicKind::Collision => {
                let c = decode_event_as(enc, msg.data, decode_collision).map_err(bad)?;
                let (i, j) = (mine(c.class_i), mine(c.class_j));
                if i || j {
                    a.collision(&c, i && j);
                }
            }
            TopicKind::Flow => {
                let m: FlowProfile = decode_event_as(enc, msg.data, decode_msgpack).map_err(bad)?;
                a.flow(&m)
                    .map_err(|e| decode_err(&ch.topic, msg.log_time, e))?;
            }
            TopicKind::Scene | TopicKind::Other => {}
        }
        Ok(())
    }

    /// Each stage's result, with `L` from its stage metadata (or, for MPT,
    /// the sizing) and a warning for what is missing.
    fn finish_stages(
        &mut self,
        log_index: usize,
        warnings: &mut Vec<String>,
    ) -> Result<Vec<StageResult>, AnalysisError> {
        let mut stages = Vec::new();
        for s in Stage::ALL {
            let Some(mut a) = self.acc[s as usize].take() else {
                if self.wanted.contains(&s) {
                    warnings.push(format!("stage {} has no messages in this log", s.name()));
                }
                continue;
            };
            let l = self
                .stage_meta
                .get(s.name())
                .and_then(|r| valid_length(r.length))
                .map(|l| (l, s.metadata_name()))
                .or_else(|| {
                    (s == Stage::Mpt)
                        .then(|| self.sizing.as_ref().and_then(|r| valid_length(r.length)))
                        .flatten()
                        .map(|l| (l, topics::META_SIZING.to_string()))
                });
            if l.is_some() {
                a.r.length = l;
            }
            let n_bed = self.stage_meta.get(s.name()).and_then(|r| r.n_bed);
            let mut r = a.finish(log_index)?;
            if let (Some(g), Some(e)) = (&mut r.graded, &self.end) {
                g.counters = crate::analysis::classes::GradedCounters::of_end(&e.run);
            }
            if let Some(ex) = &mut r.exchange {
                let d = r.run.d;
                let n_bed = match self.selected {
                    Some(c) => Some(u64::from(c.n_bed)),
                    None => n_bed,
                };
                ex.n_bed = n_bed.or_else(|| {
                    r.length
                        .as_ref()
                        .map(|x| u64::from(crate::formulas::bed_count(x.0, d)))
                });
            }
            let name = s.name();
            if r.length.is_none() {
                warnings.push(format!(
                    "stage {name}: L unknown (no stage metadata, no wrap seen): q not computed"
                ));
            }
            if r.step_gaps > 0 {
                warnings.push(format!(
                    "stage {name}: {} steps missing between states",
                    r.step_gaps
                ));
            }
            if r.steps == 0 {
                warnings.push(format!(
                    "stage {name}: no samples after --skip {} s",
                    self.o.skip
                ));
            }
            stages.push(r);
        }
        Ok(stages)
    }
}
