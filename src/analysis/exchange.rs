//! MODEL.md §16: the statistics of a changing set of grains (§15,
//! `bed.exchange = "rate"`), from the log alone.
//!
//! A log is an exchange log when its config says `bed.exchange = "rate"` or
//! its MPT `State` messages carry `blocked` (LOG-FORMAT.md); only then is an
//! [`ExchangeAcc`] made, so the outputs of other logs do not change.
//!
//! - Per analysed step `k`: `N_k` (the state's grains), `Σ_i u_i` (so
//!   `q_k = A3·d²·Σ_i u_i/L`), the step's `blocked` and `capped` counts and
//!   the fluid Shields number `θ_f` the step's entrainment saw (§15: clear
//!   water `u*²/((s − 1)·g·d)`; coupled `τ_w/(ρ·(s − 1)·g·d)` of the last
//!   `/mpt/flow` update made after a step `≤ k − 1`), with the pick-up
//!   formula at that `θ_f` when the config gives its coefficients.
//! - Entrainments: `/mpt/pickup` messages with `cause = "entrainment"`.
//!   Depositions: stops (`stopped = true`) that no pick-up of the same grain
//!   follows before the step's `State`.
//! - Lives: a grain's life runs from its entrainment (or, for a grain
//!   already moving, from the last state before the span, `t = (k0 − 1)·Δt`)
//!   to its deposition (or the span's last state). A life is complete when
//!   its entrainment (step ≥ `k0`) and deposition are both inside the span;
//!   a life shorter than one saltation is a complete life whose deposition is
//!   its first bed contact. Every life overlapping the span, clipped to it,
//!   enters the two identities of §16.

use std::collections::HashMap;

use serde::Serialize;

use crate::analysis::decode::StateBuf;
use crate::analysis::RunParams;
use crate::config::{Config, ExchangeMode};
use crate::formulas::{self, PickupRate, TransportFormula, A2};
use crate::log::messages::{BedCollision, FlowProfile, Pickup, PickupCause};

/// The config values §16 needs (from the logged config, read as JSON so
/// that the keys of §15 are read whatever the config's typed form).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExchangeParams {
    /// Whether the config says `bed.exchange = "rate"`.
    pub rate_mode: bool,
    /// The run's `d` and `u*` (the analyser's one record of them).
    pub run: RunParams,
    /// `s = σ/ρ`.
    pub density_ratio: f64,
    /// `g`, m/s².
    pub gravity: f64,
    /// `ρ`, kg/m³.
    pub density: f64,
    /// The pick-up formula's coefficients (`exchange.f0`, `k_p`, `theta_c`,
    /// `m`), when the config has them.
    pub pickup: Option<PickupRate>,
}

impl ExchangeParams {
    /// From the logged config (read as `Config`); `None` if a value the
    /// statistics need is not a positive finite number.
    pub fn from_config(c: &Config) -> Option<ExchangeParams> {
        let pos = |v: f64| (v > 0.0 && v.is_finite()).then_some(v);
        let x = &c.exchange;
        Some(ExchangeParams {
            rate_mode: c.bed.exchange == ExchangeMode::Rate,
            run: RunParams::from_config(c).ok()?,
            density_ratio: pos(c.particle.density_ratio - 1.0).map(|_| c.particle.density_ratio)?,
            gravity: pos(c.fluid.gravity)?,
            density: pos(c.fluid.density)?,
            pickup: Some(x.pickup_rate()),
        })
    }

    /// `θ = u*²/((s − 1)·g·d)` of the clear-water flow (MODEL.md §15).
    pub fn theta_clear(&self) -> f64 {
        formulas::shields_number(
            self.run.u_star,
            self.density_ratio,
            self.gravity,
            self.run.d,
        )
    }

    /// `θ_f = τ_w/(ρ·(s − 1)·g·d)` (MODEL.md §15, coupled): the Shields
    /// number of the shear velocity `sqrt(τ_w/ρ)`.
    pub fn theta_of_tau(&self, tau_w: f64) -> f64 {
        let u = (tau_w.max(0.0) / self.density).sqrt();
        formulas::shields_number(u, self.density_ratio, self.gravity, self.run.d)
    }

    /// The pick-up rate per surface grain at `θ_f`, 1/s (MODEL.md §15).
    pub fn p_s(&self, theta_f: f64) -> Option<f64> {
        self.pickup
            .map(|p| p.per_grain(theta_f, self.density_ratio, self.gravity, self.run.d))
    }

    /// `sqrt((s − 1)·g·d³)`, m²/s.
    pub fn q_scale(&self) -> f64 {
        formulas::transport_scale(self.density_ratio, self.gravity, self.run.d)
    }
}

/// One averaging window of the exchange series.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ExWindow {
    /// Window index (0 from `k0`).
    pub index: u64,
    /// Steps in it.
    pub steps: u64,
    /// `Σ_k N_k`.
    pub sum_n: u64,
    /// `Σ_k Σ_i u_i`, m/s.
    pub sum_u: f64,
    /// `Σ_k θ_f`.
    pub sum_theta: f64,
    /// Entrainments made.
    pub entrainments: u64,
    /// Depositions.
    pub depositions: u64,
    /// Blocked candidates.
    pub blocked: u64,
    /// Capped candidates.
    pub capped: u64,
}

/// A complete life (entrained and deposited inside the span).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Life {
    /// Grain id.
    pub id: u32,
    /// Entrainment time, s.
    pub t_entrained: f64,
    /// Deposition (stop) time, s.
    pub t_deposited: f64,
    /// Step length `Λ = xu(stop) − xu(entrainment)`, m.
    pub step_length: f64,
    /// Bed contacts in the life (the last is the stop).
    pub contacts: u32,
    /// The grain's size class (MODEL.md §18; 0 with one class).
    pub class: u8,
}

impl Life {
    /// Residence time `T_r`, s.
    pub fn residence(&self) -> f64 {
        self.t_deposited - self.t_entrained
    }
    /// Shorter than one saltation: deposited at its first bed contact.
    pub fn short(&self) -> bool {
        self.contacts <= 1
    }
}

#[derive(Debug, Clone, Copy)]
struct Open {
    t0: f64,
    xu0: f64,
    /// `(d_i/d)²` of the grain's class (1 with one class): its advance's
    /// weight in the transport, whose `A3·d²/L` is the log's `d`.
    weight: f64,
    /// Entrained inside the span (else cut by its start).
    entrained: bool,
    /// The grain's class (graded logs; else 0).
    class: u8,
    contacts: u32,
    last_t: f64,
    last_xu: f64,
}

/// The §16 counts of one size class of a graded log (MODEL.md §18d): the
/// one-class counts split by the class the events and the state name.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ClassExchange {
    /// Entrainments made of the class.
    pub entrainments: u64,
    /// Depositions of the class.
    pub depositions: u64,
    /// Candidates of the class blocked (`State.blocked_class`).
    pub blocked: u64,
    /// Candidates of the class capped (`State.capped_class`).
    pub capped: u64,
}

/// The accumulated §16 statistics of one MPT stage of one log.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ExchangeResult {
    /// The config values.
    pub params: Option<ExchangeParams>,
    /// Analysed steps.
    pub steps: u64,
    /// `Σ N_k`, `Σ N_k²`.
    pub sum_n: u64,
    /// `Σ N_k²`.
    pub sum_nn: f64,
    /// Steps by `N` (index `N`).
    pub n_hist: Vec<u64>,
    /// `Σ_k Σ_i u_i`, m/s.
    pub sum_u: f64,
    /// `Σ_k (Σ_i u_i)²`, m²/s².
    pub sum_uu: f64,
    /// `Σ_k θ_f`.
    pub sum_theta: f64,
    /// Steps whose `θ_f` came from a `/mpt/flow` update (coupled).
    pub steps_coupled: u64,
    /// `Σ_k p_s(θ_f)`, 1/s (when the formula's inputs are known).
    pub sum_p_s: Option<f64>,
    /// Entrainments made (pick-ups with `cause = "entrainment"`).
    pub entrainments: u64,
    /// Depositions.
    pub depositions: u64,
    /// Blocked candidates (`State.blocked`).
    pub blocked: u64,
    /// Capped candidates (`State.capped`).
    pub capped: u64,
    /// Per-window series.
    pub windows: Vec<ExWindow>,
    /// Complete lives, in deposition order.
    pub lives: Vec<Life>,
    /// Lives cut by the span's start only (moving at its start, deposited inside).
    pub cut_start: u64,
    /// Lives cut by the span's end only (entrained inside, moving at its end).
    pub cut_end: u64,
    /// Lives cut by both ends.
    pub cut_both: u64,
    /// `Σ_lives` time inside the span, s.
    pub sum_time_inside: f64,
    /// `Σ_lives` advance of `xu` inside the span, m.
    pub sum_advance_inside: f64,
    /// Grains met in a state with no life open (not in the state before the
    /// span and not entrained: a log missing messages).
    pub unexplained: u64,
    /// `n_b` (the stage metadata's `n_bed`, else `L/d`).
    pub n_bed: Option<u64>,
    /// Per size class, in class order (graded logs only, else empty).
    pub classes: Vec<ClassExchange>,
    /// Analysed states of a graded log without `blocked_class` and
    /// `capped_class` (then the per-class blocked fraction is unknown).
    pub states_without_class_counts: u64,
}

impl ExchangeResult {
    /// Adds another log's statistics (pooling: sums, the N histogram and
    /// the lives; the per-window series are per log and left out).
    pub fn merge(&mut self, o: &ExchangeResult) {
        self.windows.clear();
        self.steps += o.steps;
        self.sum_n += o.sum_n;
        self.sum_nn += o.sum_nn;
        if self.n_hist.len() < o.n_hist.len() {
            self.n_hist.resize(o.n_hist.len(), 0);
        }
        for (a, b) in self.n_hist.iter_mut().zip(&o.n_hist) {
            *a += b;
        }
        self.sum_u += o.sum_u;
        self.sum_uu += o.sum_uu;
        self.sum_theta += o.sum_theta;
        self.steps_coupled += o.steps_coupled;
        self.sum_p_s = self.sum_p_s.zip(o.sum_p_s).map(|(a, b)| a + b);
        self.entrainments += o.entrainments;
        self.depositions += o.depositions;
        self.blocked += o.blocked;
        self.capped += o.capped;
        self.lives.extend_from_slice(&o.lives);
        self.cut_start += o.cut_start;
        self.cut_end += o.cut_end;
        self.cut_both += o.cut_both;
        self.sum_time_inside += o.sum_time_inside;
        self.sum_advance_inside += o.sum_advance_inside;
        self.unexplained += o.unexplained;
        if self.n_bed != o.n_bed {
            self.n_bed = None;
        }
        if self.classes.len() == o.classes.len() {
            for (a, b) in self.classes.iter_mut().zip(&o.classes) {
                a.entrainments += b.entrainments;
                a.depositions += b.depositions;
                a.blocked += b.blocked;
                a.capped += b.capped;
            }
        } else {
            self.classes.clear();
        }
        self.states_without_class_counts += o.states_without_class_counts;
    }
}

/// The accumulator, kept by the MPT stage of an exchange log.
#[derive(Debug, Clone)]
pub struct ExchangeAcc {
    /// What is accumulated.
    pub s: ExchangeResult,
    params: Option<ExchangeParams>,
    k0: u64,
    spw: u64,
    begun: bool,
    pre_t: f64,
    pre_ids: Vec<u32>,
    pre_xu: Vec<f64>,
    have_pre: bool,
    open: HashMap<u32, Open>,
    /// Stops of the step not yet followed by a pick-up: `(id, t, xu, class)`.
    pending: Vec<(u32, f64, f64, u8)>,
    /// `(step, τ_w)` of the latest and the one before of `/mpt/flow`.
    tau: [Option<(u64, f64)>; 2],
    /// Per class, `(d_i/d)²` (graded logs only): the weights of the grains'
    /// velocities and advances in the transport rate.
    weights: Option<Vec<f64>>,
}

/// What a deposition or entrainment does to the saltation tracker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TrackerEffect {
    /// Nothing.
    None,
    /// A saltation starts (entrainment) at `(t, xu, y)`.
    Start(u32, f64, f64, f64),
}

impl ExchangeAcc {
    /// A new accumulator: first analysed step `k0`, `spw` steps per window.
    pub fn new(params: Option<ExchangeParams>, k0: u64, spw: u64) -> ExchangeAcc {
        ExchangeAcc {
            s: ExchangeResult {
                params,
                sum_p_s: params.and_then(|p| p.pickup).map(|_| 0.0),
                ..Default::default()
            },
            params,
            k0,
            spw: spw.max(1),
            begun: false,
            pre_t: f64::NAN,
            pre_ids: Vec::new(),
            pre_xu: Vec::new(),
            have_pre: false,
            open: HashMap::new(),
            pending: Vec::new(),
            tau: [None, None],
            weights: None,
        }
    }

    /// A graded log (MODEL.md §18d): the transport rate sums each grain's
    /// `A3·d_i²·u/L`, its class's diameter in `diameters`, against the
    /// log's `d`.
    pub fn with_class_diameters(mut self, diameters: &[f64], d: f64) -> ExchangeAcc {
        self.weights = Some(diameters.iter().map(|&di| (di / d) * (di / d)).collect());
        self.s.classes = vec![ClassExchange::default(); diameters.len()];
        self
    }

    /// The per-class counts of class `c` (graded logs; `None` otherwise or
    /// for a class index beyond the record's classes).
    fn class_mut(&mut self, c: Option<u8>) -> Option<&mut ClassExchange> {
        self.s.classes.get_mut(usize::from(c?))
    }

    /// The span starts: every grain of the last state before it opens a
    /// life cut by the start.
    fn begin(&mut self) {
        if self.begun {
            return;
        }
        self.begun = true;
        if self.have_pre {
            for (&id, &xu) in self.pre_ids.iter().zip(&self.pre_xu) {
                self.open.insert(id, cut_open(self.pre_t, xu));
            }
        }
    }

    fn window(&mut self, step: u64) -> &mut ExWindow {
        let w = (step - self.k0) / self.spw;
        while self.s.windows.last().is_none_or(|x| x.index < w) {
            let index = self.s.windows.last().map_or(0, |x| x.index + 1);
            self.s.windows.push(ExWindow {
                index,
                ..Default::default()
            });
        }
        self.s.windows.last_mut().expect("a window")
    }

    /// A bed contact of a step `≥ k0`.
    pub fn bed(&mut self, b: &BedCollision) {
        if b.step < self.k0 {
            return;
        }
        self.begin();
        if let Some(o) = self.open.get_mut(&b.id) {
            o.contacts += 1;
        }
        if b.stopped {
            self.pending.push((b.id, b.t, b.xu, b.class.unwrap_or(0)));
        }
    }

    /// A pick-up of a step `≥ k0`: an entrainment opens a life (and a
    /// saltation); a rebound pick-up cancels the grain's pending deposition.
    pub fn pickup(&mut self, p: &Pickup) -> TrackerEffect {
        if p.step < self.k0 {
            return TrackerEffect::None;
        }
        self.begin();
        match p.cause {
            Some(PickupCause::Entrainment) => {
                self.s.entrainments += 1;
                self.window(p.step).entrainments += 1;
                if let Some(c) = self.class_mut(p.class) {
                    c.entrainments += 1;
                }
                self.open.insert(
                    p.id,
                    Open {
                        t0: p.t,
                        xu0: p.xu,
                        weight: 1.0,
                        entrained: true,
                        class: p.class.unwrap_or(0),
                        contacts: 0,
                        last_t: p.t,
                        last_xu: p.xu,
                    },
                );
                TrackerEffect::Start(p.id, p.t, p.xu, p.y)
            }
            Some(PickupCause::Rebound) | None => {
                self.pending.retain(|x| x.0 != p.id);
                TrackerEffect::None
            }
        }
    }

    /// A `/mpt/flow` update.
    pub fn flow(&mut self, m: &FlowProfile) {
        self.tau = [Some((m.step, m.tau_wall)), self.tau[0]];
    }

    /// A state: before the span it is kept (the lives cut by the start
    /// open from the last one); inside, the step's statistics. Returns the
    /// grains deposited in the step (their saltation tracking ends).
    pub fn state(&mut self, st: &StateBuf, deposited: &mut Vec<u32>) {
        deposited.clear();
        if st.step < self.k0 {
            self.pre_t = st.t;
            self.pre_ids.clone_from(&st.id);
            self.pre_xu.clone_from(&st.xu);
            self.have_pre = true;
            return;
        }
        self.begin();
        // the step's depositions
        for (id, t, xu, class) in std::mem::take(&mut self.pending) {
            self.s.depositions += 1;
            self.window(st.step).depositions += 1;
            if let Some(c) = self.class_mut(Some(class)) {
                c.depositions += 1;
            }
            deposited.push(id);
            if let Some(o) = self.open.remove(&id) {
                self.s.sum_time_inside += t - o.t0;
                self.s.sum_advance_inside += (xu - o.xu0) * o.weight;
                if o.entrained {
                    self.s.lives.push(Life {
                        id,
                        t_entrained: o.t0,
                        t_deposited: t,
                        step_length: xu - o.xu0,
                        contacts: o.contacts,
                        class: o.class,
                    });
                } else {
                    self.s.cut_start += 1;
                }
            }
        }
        // the step's grains
        let n = st.id.len();
        let mut su = 0.0;
        for i in 0..n {
            // a graded log: each grain's u weighted by (d_i/d)², so that
            // q = A3·d²·Σu/L is A3·Σ d_i²·u_i/L (MODEL.md §18d)
            let weight = match (&self.weights, &st.class) {
                (Some(w), Some(c)) => c
                    .get(i)
                    .and_then(|&k| w.get(usize::from(k)))
                    .copied()
                    .unwrap_or(1.0),
                _ => 1.0,
            };
            if self.weights.is_some() {
                su += st.u[i] * weight;
            } else {
                su += st.u[i];
            }
            match self.open.get_mut(&st.id[i]) {
                Some(o) => {
                    o.last_t = st.t;
                    o.last_xu = st.xu[i];
                    o.weight = weight;
                }
                None => {
                    self.s.unexplained += 1;
                    let mut o = cut_open(st.t, st.xu[i]);
                    o.last_t = st.t;
                    o.weight = weight;
                    self.open.insert(st.id[i], o);
                }
            }
        }
        // θ_f of the step's entrainment: the last update after a step ≤ k − 1
        let tau = self
            .tau
            .iter()
            .flatten()
            .find(|(j, _)| *j < st.step)
            .map(|x| x.1);
        let (theta, p_s) = match self.params {
            Some(p) => {
                let th = tau.map_or_else(|| p.theta_clear(), |t| p.theta_of_tau(t));
                (th, p.p_s(th))
            }
            None => (f64::NAN, None),
        };
        if tau.is_some() {
            self.s.steps_coupled += 1;
        }
        let (b, c) = (st.blocked.unwrap_or(0), st.capped.unwrap_or(0));
        if !self.s.classes.is_empty() {
            // the candidates not made, by class (MODEL.md §18c)
            match (&st.blocked_class, &st.capped_class) {
                (Some(bc), Some(cc)) => {
                    for (k, x) in self.s.classes.iter_mut().enumerate() {
                        x.blocked += u64::from(bc.get(k).copied().unwrap_or(0));
                        x.capped += u64::from(cc.get(k).copied().unwrap_or(0));
                    }
                }
                _ => self.s.states_without_class_counts += 1,
            }
        }
        let s = &mut self.s;
        s.steps += 1;
        s.sum_n += n as u64;
        s.sum_nn += (n * n) as f64;
        if s.n_hist.len() <= n {
            s.n_hist.resize(n + 1, 0);
        }
        s.n_hist[n] += 1;
        s.sum_u += su;
        s.sum_uu += su * su;
        s.sum_theta += theta;
        if let (Some(acc), Some(p)) = (s.sum_p_s.as_mut(), p_s) {
            *acc += p;
        }
        s.blocked += u64::from(b);
        s.capped += u64::from(c);
        let w = self.window(st.step);
        w.steps += 1;
        w.sum_n += n as u64;
        w.sum_u += su;
        w.sum_theta += theta;
        w.blocked += u64::from(b);
        w.capped += u64::from(c);
    }

    /// The end of the log: the lives still open are cut by the span's end.
    pub fn finish(mut self) -> ExchangeResult {
        let mut open: Vec<(u32, Open)> = self.open.drain().collect();
        open.sort_by_key(|x| x.0);
        for (_, o) in open {
            self.s.sum_time_inside += o.last_t - o.t0;
            self.s.sum_advance_inside += (o.last_xu - o.xu0) * o.weight;
            if o.entrained {
                self.s.cut_end += 1;
            } else {
                self.s.cut_both += 1;
            }
        }
        self.s
    }
}

fn cut_open(t: f64, xu: f64) -> Open {
    Open {
        t0: t,
        xu0: xu,
        weight: 1.0,
        entrained: false,
        class: 0,
        contacts: 0,
        last_t: t,
        last_xu: xu,
    }
}

/// Mean, standard deviation (ddof = 0) and variance-to-mean ratio of `N`.
pub fn n_moments(s: &ExchangeResult) -> (f64, f64, f64) {
    if s.steps == 0 {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let k = s.steps as f64;
    let m = s.sum_n as f64 / k;
    let var = (s.sum_nn / k - m * m).max(0.0);
    (m, var.sqrt(), var / m)
}

/// Both sides of an identity and their ratio (left/right).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sides {
    /// Left side.
    pub left: Option<f64>,
    /// Right side.
    pub right: Option<f64>,
    /// left / right.
    pub ratio: Option<f64>,
}

fn num(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

impl Sides {
    fn of(l: f64, r: f64) -> Sides {
        Sides {
            left: num(l),
            right: num(r),
            ratio: num(l / r),
        }
    }
}

/// Mean and median.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanMedian {
    /// Mean.
    pub mean: Option<f64>,
    /// Median.
    pub median: Option<f64>,
}

fn mean_median(mut v: Vec<f64>) -> MeanMedian {
    let (m, med, _) = crate::analysis::saltation::mean_median_max(&mut v);
    MeanMedian {
        mean: num(m),
        median: num(med),
    }
}

/// `q*` against one formula.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct AgainstFormula {
    /// The formula.
    pub formula: &'static str,
    /// Its `q*` at the flow's `θ`.
    pub q_star: Option<f64>,
    /// Measured `q*` / formula's.
    pub ratio: Option<f64>,
}

/// The §16 scalars of a stage (`summary.json`'s `exchange`).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ExchangeSummary {
    /// Analysed steps.
    pub steps: u64,
    /// `T_span`, s.
    pub duration_s: Option<f64>,
    /// Mean `N`.
    pub n_mean: Option<f64>,
    /// Standard deviation of `N_k` (ddof = 0).
    pub n_sd: Option<f64>,
    /// Variance-to-mean ratio of `N_k`.
    pub n_variance_to_mean: Option<f64>,
    /// Least and largest `N_k`.
    pub n_min: Option<u64>,
    /// Largest `N_k`.
    pub n_max: Option<u64>,
    /// Mean `q_k`, m²/s.
    pub q_mean: Option<f64>,
    /// Standard deviation of `q_k`, m²/s.
    pub q_sd: Option<f64>,
    /// `q* = ⟨q⟩/sqrt((s − 1)·g·d³)`.
    pub q_star: Option<f64>,
    /// The flow's `θ = u*²/((s − 1)·g·d)`.
    pub theta: Option<f64>,
    /// `q*` against the three formulas at `θ`.
    pub formulas: Vec<AgainstFormula>,
    /// Entrainments made.
    pub entrainments: u64,
    /// Blocked candidates.
    pub blocked: u64,
    /// Capped candidates.
    pub capped: u64,
    /// Depositions.
    pub depositions: u64,
    /// Per second: entrainments, blocked, capped, depositions.
    pub per_s: [Option<f64>; 4],
    /// The same per second per metre of bed.
    pub per_s_per_m: [Option<f64>; 4],
    /// Fraction of candidates blocked.
    pub blocked_fraction: Option<f64>,
    /// (entrainments + blocked + capped)/(T·n_b/A2), 1/s.
    pub candidate_rate_per_surface_grain: Option<f64>,
    /// entrainments/(T·n_b/A2), 1/s.
    pub entrainment_rate_per_surface_grain: Option<f64>,
    /// Mean of `p_s(θ_f)` over the steps, 1/s (formula's inputs known).
    pub formula_rate_per_surface_grain: Option<f64>,
    /// candidate rate / formula rate.
    pub candidate_over_formula: Option<f64>,
    /// `n_b` used.
    pub n_bed: Option<u64>,
    /// Mean `θ_f` over the steps.
    pub theta_f_mean: Option<f64>,
    /// `exchange.theta_c` of the config.
    pub theta_c: Option<f64>,
    /// Steps whose `θ_f` came from the coupled column.
    pub steps_theta_f_coupled: u64,
    /// Complete lives.
    pub lives_complete: usize,
    /// Of them, shorter than one saltation.
    pub lives_short: usize,
    /// Lives cut by the span's start only, end only, both.
    pub lives_cut_start: u64,
    /// Cut by the end only.
    pub lives_cut_end: u64,
    /// Cut by both ends.
    pub lives_cut_both: u64,
    /// Residence time `T_r`, s (complete lives).
    pub residence_s: MeanMedian,
    /// Step length `Λ`, in d (complete lives).
    pub step_length_d: MeanMedian,
    /// The same, lives shorter than one saltation excluded.
    pub residence_s_without_short: MeanMedian,
    /// The same.
    pub step_length_d_without_short: MeanMedian,
    /// Little's law over clipped lives: `⟨N⟩·T_span` (particle-seconds)
    /// against `Σ_lives` time inside the span, s.
    pub little_clipped: Sides,
    /// Transport identity over clipped lives: `⟨q⟩·T_span` against
    /// `(A3·d²/L)·Σ_lives` advance inside the span, m².
    pub transport_clipped: Sides,
    /// `⟨N⟩` against (entrainments per second)·⟨T_r⟩ (complete lives).
    pub little_complete: Sides,
    /// `⟨q⟩` against (entrainments per second)·⟨Λ⟩·A3·d²/L (complete lives).
    pub transport_complete: Sides,
    /// Grains met with no life open (should be 0).
    pub unexplained_grains: u64,
}

/// The §16 summary of `s` with `L` and `n_b` when known.
pub fn summary(s: &ExchangeResult, dt: f64, length: Option<f64>) -> ExchangeSummary {
    let n_bed = s.n_bed;
    let t = s.steps as f64 * dt;
    let (n_mean, n_sd, vmr) = n_moments(s);
    let p = s.params;
    let d = p.map_or(f64::NAN, |p| p.run.d);
    let l = length.unwrap_or(f64::NAN);
    let qk = formulas::transport_rate(d, 1.0, l);
    let q_mean = qk * s.sum_u / s.steps as f64;
    let q_var = qk * qk * (s.sum_uu / s.steps as f64) - q_mean * q_mean;
    let q_star = p.map_or(f64::NAN, |p| q_mean / p.q_scale());
    let theta = p.map_or(f64::NAN, |p| p.theta_clear());
    let formulas = TransportFormula::ALL
        .iter()
        .map(|f| {
            let v = f.dimensionless_rate(theta);
            AgainstFormula {
                formula: f.name(),
                q_star: num(v),
                ratio: num(q_star / v),
            }
        })
        .collect();
    let counts = [s.entrainments, s.blocked, s.capped, s.depositions];
    let per_s = counts.map(|c| num(c as f64 / t));
    let per_s_per_m = counts.map(|c| num(c as f64 / t / l));
    let surface = n_bed.map_or(f64::NAN, |n| n as f64 / A2);
    let cand = (s.entrainments + s.blocked + s.capped) as f64 / (t * surface);
    let formula = s.sum_p_s.map_or(f64::NAN, |x| x / s.steps as f64);
    let ent_rate = s.entrainments as f64 / t;
    let res = |f: &dyn Fn(&Life) -> bool| {
        mean_median(
            s.lives
                .iter()
                .filter(|x| f(x))
                .map(Life::residence)
                .collect(),
        )
    };
    let len = |f: &dyn Fn(&Life) -> bool| {
        mean_median(
            s.lives
                .iter()
                .filter(|x| f(x))
                .map(|x| x.step_length / d)
                .collect(),
        )
    };
    let all = |_: &Life| true;
    let long = |x: &Life| !x.short();
    let tr_mean = mean_median(s.lives.iter().map(Life::residence).collect()).mean;
    let lam_mean = mean_median(s.lives.iter().map(|x| x.step_length).collect()).mean;
    ExchangeSummary {
        steps: s.steps,
        duration_s: num(t),
        n_mean: num(n_mean),
        n_sd: num(n_sd),
        n_variance_to_mean: num(vmr),
        n_min: s.n_hist.iter().position(|&c| c > 0).map(|x| x as u64),
        n_max: s.n_hist.iter().rposition(|&c| c > 0).map(|x| x as u64),
        q_mean: num(q_mean),
        q_sd: num(q_var.max(0.0).sqrt()),
        q_star: num(q_star),
        theta: num(theta),
        formulas,
        entrainments: s.entrainments,
        blocked: s.blocked,
        capped: s.capped,
        depositions: s.depositions,
        per_s,
        per_s_per_m,
        blocked_fraction: num(s.blocked as f64 / (s.entrainments + s.blocked + s.capped) as f64),
        candidate_rate_per_surface_grain: num(cand),
        entrainment_rate_per_surface_grain: num(s.entrainments as f64 / (t * surface)),
        formula_rate_per_surface_grain: num(formula),
        candidate_over_formula: num(cand / formula),
        n_bed,
        theta_f_mean: num(s.sum_theta / s.steps as f64),
        theta_c: p.and_then(|p| p.pickup).map(|x| x.theta_c),
        steps_theta_f_coupled: s.steps_coupled,
        lives_complete: s.lives.len(),
        lives_short: s.lives.iter().filter(|x| x.short()).count(),
        lives_cut_start: s.cut_start,
        lives_cut_end: s.cut_end,
        lives_cut_both: s.cut_both,
        residence_s: res(&all),
        step_length_d: len(&all),
        residence_s_without_short: res(&long),
        step_length_d_without_short: len(&long),
        little_clipped: Sides::of(s.sum_n as f64 * dt, s.sum_time_inside),
        transport_clipped: Sides::of(q_mean * t, qk * s.sum_advance_inside),
        little_complete: Sides::of(n_mean, ent_rate * tr_mean.unwrap_or(f64::NAN)),
        transport_complete: Sides::of(q_mean, ent_rate * lam_mean.unwrap_or(f64::NAN) * qk),
        unexplained_grains: s.unexplained,
    }
}

/// The §16 exchange statistics of one size class of a graded log
/// (MODEL.md §18d; `summary.json`'s `graded.classes[i]` and the `classes`
/// table): the one-class definitions over the class's events and lives.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct ClassExchangeSummary {
    /// Entrainments of the class.
    pub entrainments: Option<u64>,
    /// Candidates of the class blocked (`null` when the log does not give
    /// them by class).
    pub blocked: Option<u64>,
    /// Candidates of the class capped (as `blocked`).
    pub capped: Option<u64>,
    /// Depositions of the class.
    pub depositions: Option<u64>,
    /// Entrainments per second, 1/s.
    pub entrained_per_s: Option<f64>,
    /// blocked/(entrainments + blocked + capped) of the class.
    pub blocked_fraction: Option<f64>,
    /// Depositions per second, 1/s.
    pub deposited_per_s: Option<f64>,
    /// Complete lives of the class.
    pub lives: Option<usize>,
    /// Residence time `T_r` of its complete lives, mean, s.
    pub residence_mean_s: Option<f64>,
    /// The same, median, s.
    pub residence_median_s: Option<f64>,
    /// Step length `Λ` of its complete lives, mean, in the class's `d_i`.
    pub step_length_mean_d: Option<f64>,
    /// The same, median, in `d_i`.
    pub step_length_median_d: Option<f64>,
}

/// The exchange statistics of class `class` (diameter `d_i`, m) of a
/// graded stage over `s.steps` steps of `dt` (all `None` when `s` has no
/// per-class counts or no such class).
pub fn class_summary(s: &ExchangeResult, class: usize, d_i: f64, dt: f64) -> ClassExchangeSummary {
    let Some(c) = s.classes.get(class) else {
        return ClassExchangeSummary::default();
    };
    let t = s.steps as f64 * dt;
    let known = s.states_without_class_counts == 0;
    let lives: Vec<&Life> = s
        .lives
        .iter()
        .filter(|l| usize::from(l.class) == class)
        .collect();
    let res = mean_median(lives.iter().map(|l| l.residence()).collect());
    let len = mean_median(lives.iter().map(|l| l.step_length / d_i).collect());
    let candidates = (c.entrainments + c.blocked + c.capped) as f64;
    ClassExchangeSummary {
        entrainments: Some(c.entrainments),
        blocked: known.then_some(c.blocked),
        capped: known.then_some(c.capped),
        depositions: Some(c.depositions),
        entrained_per_s: num(c.entrainments as f64 / t),
        blocked_fraction: if known {
            num(c.blocked as f64 / candidates)
        } else {
            None
        },
        deposited_per_s: num(c.depositions as f64 / t),
        lives: Some(lives.len()),
        residence_mean_s: res.mean,
        residence_median_s: res.median,
        step_length_mean_d: len.mean,
        step_length_median_d: len.median,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> ExchangeParams {
        ExchangeParams::from_config(&Config::preset("exchange").unwrap()).unwrap()
    }

    fn state(k: u64, ids: &[u32]) -> StateBuf {
        StateBuf {
            t: k as f64 * 0.01,
            step: k,
            id: ids.to_vec(),
            x: vec![0.0; ids.len()],
            xu: vec![0.0; ids.len()],
            y: vec![0.004; ids.len()],
            u: vec![0.5; ids.len()],
            v: vec![0.0; ids.len()],
            blocked: Some(0),
            capped: Some(0),
            ..StateBuf::default()
        }
    }

    fn entrained(step: u64, t: f64, id: u32, xu: f64, class: u8) -> Pickup {
        Pickup {
            t,
            step,
            id,
            x: xu,
            xu,
            y: 0.004,
            u: 0.1,
            v: 0.1,
            cause: Some(PickupCause::Entrainment),
            class: Some(class),
        }
    }

    fn contact(step: u64, t: f64, id: u32, xu: f64, class: u8, stopped: bool) -> BedCollision {
        BedCollision {
            t,
            step,
            id,
            x: xu,
            xu,
            y: 0.004,
            u_in: 0.5,
            v_in: -0.1,
            u_out: 0.4,
            v_out: 0.1,
            theta_in: 0.2,
            alpha: 0.0,
            xi: Some(0.5),
            stopped,
            class: Some(class),
            sphere: Some(0),
            hidden: Some(false),
        }
    }

    /// A graded state: ids with their classes, and the step's blocked and
    /// capped candidates by class (`None`: not logged).
    fn graded_state(
        k: u64,
        grains: &[(u32, u8)],
        by_class: Option<([u32; 2], [u32; 2])>,
    ) -> StateBuf {
        let ids: Vec<u32> = grains.iter().map(|g| g.0).collect();
        let mut s = state(k, &ids);
        s.class = Some(grains.iter().map(|g| g.1).collect());
        if let Some((b, c)) = by_class {
            s.blocked = Some(b.iter().sum());
            s.capped = Some(c.iter().sum());
            s.blocked_class = Some(b.to_vec());
            s.capped_class = Some(c.to_vec());
        }
        s
    }

    /// Two classes, 2 and 8 mm, over four steps of 0.01 s: class 0 has
    /// three lives, class 1 one; each class's counts and lives are its own.
    fn two_class_run(by_class: bool) -> ExchangeResult {
        let d = [0.002, 0.008];
        let mut a = ExchangeAcc::new(Some(params()), 1, 100).with_class_diameters(&d, 0.005);
        let mut dep = Vec::new();
        let bc = |b: [u32; 2], c: [u32; 2]| by_class.then_some((b, c));
        a.state(&graded_state(0, &[], bc([0, 0], [0, 0])), &mut dep);
        // step 1: grain 0 (class 0) and grain 1 (class 1) entrained
        a.pickup(&entrained(1, 0.005, 0, 0.0, 0));
        a.pickup(&entrained(1, 0.005, 1, 0.1, 1));
        a.state(
            &graded_state(1, &[(0, 0), (1, 1)], bc([2, 3], [0, 0])),
            &mut dep,
        );
        // step 2: grains 2 and 3 (class 0) entrained; grain 0 rebounds
        a.bed(&contact(2, 0.015, 0, 0.02, 0, false));
        a.pickup(&entrained(2, 0.011, 3, 0.3, 0));
        a.pickup(&entrained(2, 0.012, 2, 0.2, 0));
        let all = [(0, 0), (1, 1), (2, 0), (3, 0)];
        a.state(&graded_state(2, &all, bc([0, 1], [0, 1])), &mut dep);
        // step 3: grain 0 deposited 0.04 m on, grain 3 0.002 m on
        a.bed(&contact(3, 0.021, 3, 0.302, 0, true));
        a.bed(&contact(3, 0.025, 0, 0.04, 0, true));
        a.state(
            &graded_state(3, &[(1, 1), (2, 0)], bc([0, 0], [1, 0])),
            &mut dep,
        );
        assert_eq!(dep, [3, 0]);
        // step 4: grain 2 deposited 0.012 m on, grain 1 0.016 m on
        a.bed(&contact(4, 0.034, 2, 0.212, 0, true));
        a.bed(&contact(4, 0.035, 1, 0.116, 1, true));
        a.state(&graded_state(4, &[], bc([0, 0], [0, 0])), &mut dep);
        a.finish()
    }

    #[test]
    fn exchange_statistics_split_by_class() {
        let s = two_class_run(true);
        assert_eq!(s.steps, 4);
        assert_eq!((s.entrainments, s.depositions, s.lives.len()), (4, 4, 4));
        let close = |a: Option<f64>, b: f64, what: &str| {
            let a = a.unwrap_or_else(|| panic!("{what}: none"));
            assert!((a - b).abs() <= 1e-12 * b.abs(), "{what}: {a} against {b}");
        };
        // class 0: 3 made, 2 blocked, 1 capped over T = 0.04 s: 75/s, 2/6;
        // residences 0.020, 0.010, 0.022 s (mean 0.052/3, median 0.020);
        // steps 0.04, 0.002, 0.012 m over 2 mm: 20, 1, 6 d_0 (mean 9, median 6)
        let c0 = class_summary(&s, 0, 0.002, 0.01);
        assert_eq!(
            (c0.entrainments, c0.blocked, c0.capped),
            (Some(3), Some(2), Some(1))
        );
        assert_eq!((c0.depositions, c0.lives), (Some(3), Some(3)));
        close(c0.entrained_per_s, 75.0, "entrained/s 0");
        close(c0.deposited_per_s, 75.0, "deposited/s 0");
        close(c0.blocked_fraction, 2.0 / 6.0, "blocked fraction 0");
        close(c0.residence_mean_s, 0.052 / 3.0, "residence mean 0");
        close(c0.residence_median_s, 0.020, "residence median 0");
        close(c0.step_length_mean_d, 9.0, "step mean 0");
        close(c0.step_length_median_d, 6.0, "step median 0");
        // class 1: 1 made, 4 blocked, 1 capped: 25/s, 4/6; one life of
        // 0.030 s and 0.016 m = 2 d_1
        let c1 = class_summary(&s, 1, 0.008, 0.01);
        assert_eq!(
            (c1.entrainments, c1.blocked, c1.capped),
            (Some(1), Some(4), Some(1))
        );
        close(c1.entrained_per_s, 25.0, "entrained/s 1");
        close(c1.deposited_per_s, 25.0, "deposited/s 1");
        close(c1.blocked_fraction, 4.0 / 6.0, "blocked fraction 1");
        close(c1.residence_mean_s, 0.030, "residence 1");
        close(c1.residence_median_s, 0.030, "residence median 1");
        close(c1.step_length_mean_d, 2.0, "step 1");
        assert_eq!(c1.lives, Some(1));
        // no such class
        assert_eq!(
            class_summary(&s, 2, 0.01, 0.01),
            ClassExchangeSummary::default()
        );
        // pooling two logs adds the counts
        let mut p = s.clone();
        p.merge(&s);
        let c = class_summary(&p, 1, 0.008, 0.01);
        assert_eq!(
            (c.entrainments, c.blocked, c.lives),
            (Some(2), Some(8), Some(2))
        );
        close(c.blocked_fraction, 4.0 / 6.0, "pooled blocked fraction 1");
    }

    #[test]
    fn a_log_without_the_class_counts_has_no_blocked_fraction_by_class() {
        let s = two_class_run(false);
        assert_eq!(s.states_without_class_counts, 4);
        let c = class_summary(&s, 0, 0.002, 0.01);
        assert_eq!(
            (c.blocked, c.capped, c.blocked_fraction),
            (None, None, None)
        );
        // the rest does not need them
        assert_eq!(c.entrainments, Some(3));
        assert_eq!(c.lives, Some(3));
        // a one-class log has no per-class counts at all
        let one = ExchangeAcc::new(Some(params()), 1, 100).finish();
        assert!(one.classes.is_empty());
    }

    #[test]
    fn config_keys_and_the_paper_pick_up_rate() {
        let p = params();
        assert!(p.rate_mode);
        // MODEL.md §15: θ_f = 0.2143, p_s = 0.2359 /s in clear water
        assert!(
            (p.theta_clear() - 0.2143).abs() < 1e-4,
            "{}",
            p.theta_clear()
        );
        let ps = p.p_s(p.theta_clear()).unwrap();
        assert!((ps - 0.2359).abs() < 1e-4, "{ps}");
        // τ_w = ρu*² gives the clear-water θ
        assert!((p.theta_of_tau(1000.0 * 0.116f64.powi(2)) - p.theta_clear()).abs() < 1e-12);
        let mut c = Config::paper();
        let q = ExchangeParams::from_config(&c).unwrap();
        assert!(!q.rate_mode);
        // the [exchange] table is in every config (the preset's values)
        assert_eq!(q.pickup.map(|r| r.f0), Some(0.03));
        c.particle.diameter = 0.0;
        assert!(ExchangeParams::from_config(&c).is_none());
    }

    #[test]
    fn theta_f_of_each_step_is_the_last_update_before_it() {
        let p = params();
        let mut a = ExchangeAcc::new(Some(p), 1, 10);
        let mut dep = Vec::new();
        let flow = |step: u64, tau: f64| FlowProfile {
            step,
            t: step as f64 * 0.01,
            tau_wall: tau,
            ..FlowProfile::default()
        };
        let (t0, t2) = (13.456, 6.0);
        a.flow(&flow(0, t0));
        a.state(&state(0, &[0]), &mut dep);
        a.state(&state(1, &[0]), &mut dep); // τ of step 0
        a.flow(&flow(2, t2)); // written in step 2, before its state
        a.state(&state(2, &[0]), &mut dep); // still τ of step 0
        a.state(&state(3, &[0]), &mut dep); // τ of step 2
        let s = a.finish();
        let want = 2.0 * p.theta_of_tau(t0) + p.theta_of_tau(t2);
        assert!(
            (s.sum_theta - want).abs() < 1e-12,
            "{} vs {want}",
            s.sum_theta
        );
        assert_eq!(s.steps_coupled, 3);
        let ps = 2.0 * p.p_s(p.theta_of_tau(t0)).unwrap() + p.p_s(p.theta_of_tau(t2)).unwrap();
        assert!((s.sum_p_s.unwrap() - ps).abs() < 1e-12);
        let sum = summary(&s, 0.01, Some(0.1));
        assert!((sum.formula_rate_per_surface_grain.unwrap() - ps / 3.0).abs() < 1e-12);
        assert_eq!(sum.steps_theta_f_coupled, 3);
    }
}
