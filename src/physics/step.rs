//! One time step: the orchestrator of MODEL.md §§3–7.
//!
//! [`Stepper::step`] runs, in order:
//! 1. **free flight** (§3): every grain gets a tentative segment, its RK4 end
//!    state over `Δt`, and moves on the straight line to it;
//! 2. **event search** (§4, §5): the first bed contact of every grain and the
//!    first contact of every pair on those segments (linear interpolation,
//!    grazes included), kept in a time-ordered queue;
//! 3. **event resolution in time order** (§4, §5, §7): the earliest event is
//!    resolved (rebound by Eqs. 4–6 or stop and pick-up; collision by
//!    Eqs. 11–12), each grain involved is carried through the rest of the
//!    step by RK4 from its new state, its events are searched again from
//!    that instant, and so on until no event is left (a grain that reaches
//!    the per-grain cap has its further events in the step dropped);
//! 4. **periodic wrap** (§6) of the end states, and the invariant checks
//!    (finite state, centre above the crests).

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use nalgebra::Vector2;
use rand::{Rng, RngExt};

use super::bed::{
    bed_contact_on_segment, geometric_rebound, graded_bed_contact_on_segment,
    graded_stochastic_rebound, stochastic_rebound, Rebound,
};
use super::boundary::{minimum_image, wrap};
use super::collision::{
    collision_response, pair_contact_on_segments, tangent_angle, unequal_collision_response,
    PairContact,
};
use super::flow::FluidSeen;
use super::free_flight::rk4_step;
use super::grain::Kinematics;
use super::grain::{contact_distance, GradedCounts};
use super::observer::{BedContact, Observer, ParticleContact, PickupEvent};
use super::params::{BroadPhase, Params, ReboundModel};
use super::system::System;

/// A broken invariant: a physics bug or a parameter set outside the model's
/// reach, reported instead of silently carrying on.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invariant broken at step {step} (t = {t} s), grain {id}: {what}")]
pub struct InvariantViolation {
    /// Step at which it was found.
    pub step: u64,
    /// Time, s.
    pub t: f64,
    /// Grain id.
    pub id: u32,
    /// What was wrong, with the numbers.
    pub what: String,
}

/// Why a step failed.
#[derive(Debug, thiserror::Error)]
pub enum StepError<E> {
    /// The physics broke an invariant.
    #[error(transparent)]
    Invariant(#[from] InvariantViolation),
    /// The observer (the log) failed.
    #[error("observer failed: {0}")]
    Observer(E),
}

/// What happened in one step.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StepReport {
    /// Bed contacts resolved.
    pub bed_contacts: u32,
    /// Particle collisions resolved.
    pub collisions: u32,
    /// Grains that took part in more than one event.
    pub multi: u32,
    /// Segment overlaps removed without a collision (see [`PairContact`]).
    pub segment_corrections: u32,
    /// A grain hit the per-grain event cap and its remaining events of the
    /// step were dropped.
    pub cap_hit: bool,
}

/// The straight segment a grain moves on from step fraction `a` to 1.
#[derive(Debug, Clone, Copy)]
struct Segment {
    a: f64,
    start: Kinematics,
    end: Kinematics,
}

impl Segment {
    #[inline]
    fn at(&self, r: f64) -> Kinematics {
        let span = 1.0 - self.a;
        if r >= 1.0 || span <= 0.0 {
            return self.end;
        }
        self.start.lerp(&self.end, (r - self.a) / span)
    }
}

/// What a candidate event is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Event {
    /// Grain `i` touches the bed sphere centred at `bed_x` (§4).
    Bed { bed_x: f64 },
    /// Grains `i` and `j` collide (§5).
    Collision,
    /// Grains `i` and `j` are in contact but already separating: their
    /// segments are corrected, no collision (see [`PairContact`]).
    SegmentOverlap,
}

impl Event {
    /// Order among events at the same instant: bed contacts first.
    fn rank(self) -> u8 {
        match self {
            Event::Bed { .. } => 0,
            Event::Collision | Event::SegmentOverlap => 1,
        }
    }
    fn is_pair(self) -> bool {
        self.rank() == 1
    }
}

/// A bed contact to resolve: grain `i` at step fraction `r` on the bed
/// sphere centred at `bed_x`.
#[derive(Debug, Clone, Copy)]
struct BedHit {
    i: usize,
    r: f64,
    bed_x: f64,
    /// The grain is at the per-grain event cap: it stops at this contact
    /// (deposited, with §15's deposition) instead of rebounding.
    at_cap: bool,
}

/// A candidate event, valid while both grains' segments are the ones it was
/// computed on (checked by version numbers).
#[derive(Debug, Clone, Copy)]
struct Candidate {
    /// Step fraction of the contact.
    r: f64,
    event: Event,
    i: u32,
    /// The other grain (`i` itself for a bed contact).
    j: u32,
    version_i: u32,
    version_j: u32,
}

impl PartialEq for Candidate {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Candidate {}
impl PartialOrd for Candidate {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Candidate {
    /// Reversed so that `BinaryHeap` pops the earliest; ties: bed first, then by id.
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .r
            .total_cmp(&self.r)
            .then(other.event.rank().cmp(&self.event.rank()))
            .then(other.i.cmp(&self.i))
            .then(other.j.cmp(&self.j))
    }
}

/// The heights a grain's straight segment can touch: its centre's height
/// range widened by its radius. Two grains whose ranges are apart stay
/// apart by more than their contact distance all along their segments
/// (the vertical gap is linear in the step fraction, so it is least at an
/// end).
#[derive(Debug, Clone, Copy, Default)]
struct Heights {
    lo: f64,
    hi: f64,
}

impl Heights {
    #[inline]
    fn of(a: &Kinematics, b: &Kinematics, radius: f64) -> Self {
        Heights {
            lo: a.y.min(b.y) - radius,
            hi: a.y.max(b.y) + radius,
        }
    }

    /// The ranges overlap, with room `10⁻⁶` of their widths for the
    /// rounding of the pair test (which then finds no contact).
    #[inline]
    fn meet(&self, other: &Heights) -> bool {
        let room = 1e-6 * ((self.hi - self.lo) + (other.hi - other.lo));
        self.lo < other.hi + room && other.lo < self.hi + room
    }
}

/// Scratch space of the step loop (reused between steps, never serialised).
#[derive(Debug, Default)]
pub struct Stepper {
    segments: Vec<Segment>,
    step_start_x: Vec<f64>,
    versions: Vec<u32>,
    event_counts: Vec<u32>,
    /// Events of any kind (segment corrections too) per grain, for the cap.
    resolved_counts: Vec<u32>,
    queue: BinaryHeap<Candidate>,
    cells: CellList,
    neighbours: Vec<u32>,
    /// Each grain's start `x` and the half-width its segment can reach,
    /// and the heights it can touch, at the search from the step's start
    /// (scratch of `search_events`; the heights in an array of their own,
    /// read only for the pairs close in `x`).
    sweep: Vec<(f64, f64)>,
    heights: Vec<Heights>,
    /// The step of the system being stepped (`System::dt`), s.
    dt: f64,
    /// MODEL.md §15 (`bed.exchange = "rate"`): a stop deposits the grain
    /// at the contact instant instead of the §7 pick-up.
    pub deposit_stops: bool,
    /// Grains deposited in the current step (indices, in event order).
    deposited: Vec<u32>,
    /// Each grain's class index this step (in `sys.grains` order).
    classes: Vec<u8>,
    is_deposited: Vec<bool>,
    /// The pairs the first search found within reach whose first segments
    /// end about in contact or closer (`i < j`), and a mark per grain
    /// (scratch of the overlap count).
    close_pairs: Vec<(u32, u32)>,
    seen: Vec<u32>,
    /// What a graded bed's contacts counted so far (MODEL.md §18b; all
    /// zero on a uniform bed).
    pub graded: GradedCounts,
}

/// Broad phase: grains binned by their streamwise position at the start of
/// the step into periodic cells, each class's cells apart. `R` bounds how
/// far any grain moves in the step (the bound); grains of classes `a` and
/// `b` can touch only if their cells are at most `K_ab` apart, `K_ab` the
/// cells that cover their reach `(d_a + d_b)/2 + 2R`. One class: cells at
/// least as wide as the reach, `K = 1`. Several: cells about half as wide
/// as the smallest class's reach, so that a fine grain looks no farther
/// than its own reach with each class. A grain whose segment, after an
/// event, leaves the bound is "escaped" and checked against every grain.
#[derive(Debug, Default)]
struct CellList {
    /// 0: all pairs (too few cells, or asked for).
    n_cells: usize,
    width: f64,
    bound: f64,
    /// Classes binned apart (1 on a uniform bed).
    n_classes: usize,
    /// `K_ab` at `a · n_classes + b`.
    span: Vec<usize>,
    /// Bin (`class · n_cells + cell`) of each grain.
    bin_of: Vec<u32>,
    starts: Vec<u32>,
    fill: Vec<u32>,
    items: Vec<u32>,
    escaped: Vec<u32>,
    is_escaped: Vec<bool>,
}

/// Cells per smallest reach on a graded bed.
const GRADED_CELLS_PER_REACH: f64 = 2.0;

impl CellList {
    fn build(
        &mut self,
        mode: BroadPhase,
        segments: &[Segment],
        classes: &[u8],
        p: &Params,
        length: f64,
    ) {
        let n = segments.len();
        self.escaped.clear();
        self.is_escaped.clear();
        self.is_escaped.resize(n, false);
        // the finest class's quarter diameter of room for a segment after
        // an event (the largest would widen every class's reach by it)
        let d = p.class(0).diameter;
        let max_disp = segments
            .iter()
            .map(|s| (s.end.x - s.start.x).abs())
            .fold(0.0, f64::max);
        self.bound = 2.0 * max_disp + 0.25 * d;
        let n_classes = p.classes.len();
        let reach = |a: usize, b: usize| {
            contact_distance(p.class(a as u8).diameter, p.class(b as u8).diameter)
                + 2.0 * self.bound
        };
        let n_cells = if n_classes == 1 {
            (length / reach(0, 0)).floor() as usize
        } else {
            (length * GRADED_CELLS_PER_REACH / reach(0, 0)).floor() as usize
        };
        // below a few dozen grains checking every pair is cheaper than binning
        if mode == BroadPhase::AllPairs || n_cells < 3 || n < 24 {
            self.n_cells = 0;
            return;
        }
        let width = length / n_cells as f64;
        self.span.clear();
        for a in 0..n_classes {
            for b in 0..n_classes {
                self.span.push(if n_classes == 1 {
                    1
                } else {
                    // the fewest cells k with k · width ≥ reach
                    let r = reach(a, b);
                    let mut k = (r / width).ceil().max(1.0) as usize;
                    while k > 1 && (k - 1) as f64 * width >= r {
                        k -= 1;
                    }
                    while (k as f64) * width < r {
                        k += 1;
                    }
                    k
                });
            }
        }
        let widest = self.span.iter().copied().max().unwrap_or(1);
        if n_cells < 2 * widest + 1 {
            self.n_cells = 0;
            return;
        }
        self.n_cells = n_cells;
        self.width = width;
        self.n_classes = n_classes;
        let bins = n_cells * n_classes;
        self.bin_of.clear();
        self.starts.clear();
        self.starts.resize(bins + 1, 0);
        for (s, &class) in segments.iter().zip(classes) {
            let c = ((wrap(s.start.x, length) / self.width) as usize).min(n_cells - 1);
            // class-major: one class's cells side by side
            let bin = usize::from(class) * n_cells + c;
            self.bin_of.push(bin as u32);
            self.starts[bin + 1] += 1;
        }
        for b in 0..bins {
            self.starts[b + 1] += self.starts[b];
        }
        self.items.clear();
        self.items.resize(n, 0);
        self.fill.clear();
        self.fill.extend_from_slice(&self.starts);
        for (i, &b) in self.bin_of.iter().enumerate() {
            self.items[self.fill[b as usize] as usize] = i as u32;
            self.fill[b as usize] += 1;
        }
    }

    /// Mark grain `i` escaped if its segment left `x_start ± bound`.
    fn check_escape(&mut self, i: usize, seg: &Segment, x_start: f64) {
        if self.n_cells == 0 || self.is_escaped[i] {
            return;
        }
        let off = (seg.end.x - x_start)
            .abs()
            .max((seg.start.x - x_start).abs());
        if off > self.bound {
            self.is_escaped[i] = true;
            self.escaped.push(i as u32);
        }
    }

    /// The grains that may touch grain `p` (may include `p` and repeats).
    fn neighbours(&self, p: usize, n: usize, out: &mut Vec<u32>) {
        out.clear();
        if self.n_cells == 0 || self.is_escaped[p] {
            out.extend(0..n as u32);
            return;
        }
        let (nc, n_cells) = (self.n_classes, self.n_cells);
        let bin = self.bin_of[p] as usize;
        let (class, c) = (bin / n_cells, bin % n_cells);
        let cells = |other: usize, from: usize, to: usize| {
            let base = other * n_cells;
            &self.items[self.starts[base + from] as usize..self.starts[base + to] as usize]
        };
        for other in 0..nc {
            let k = self.span[class * nc + other];
            // cells c − k … c + k, the lowest first (across x = L in two runs)
            if c >= k && c + k < n_cells {
                out.extend_from_slice(cells(other, c - k, c + k + 1));
            } else if c < k {
                out.extend_from_slice(cells(other, n_cells + c - k, n_cells));
                out.extend_from_slice(cells(other, 0, c + k + 1));
            } else {
                out.extend_from_slice(cells(other, c - k, n_cells));
                out.extend_from_slice(cells(other, 0, c + k + 1 - n_cells));
            }
        }
        out.extend_from_slice(&self.escaped);
    }
}

impl Stepper {
    /// A stepper with empty scratch space.
    pub fn new() -> Self {
        Self::default()
    }

    /// Advance `sys` by one step `sys.dt` (stages 1–4 of the module doc),
    /// reporting every event and the end state to `obs`.
    pub fn step<F: FluidSeen, R: Rng + ?Sized, O: Observer>(
        &mut self,
        sys: &mut System,
        p: &Params,
        flow: &F,
        rng: &mut R,
        obs: &mut O,
    ) -> Result<StepReport, StepError<O::Error>> {
        let report = self.advance(sys, p, flow, rng, obs)?;
        obs.state(sys, report.multi).map_err(StepError::Observer)?;
        Ok(report)
    }

    /// [`Stepper::step`] without the end state's report: the motion and
    /// events of the step (stages 1–4). With [`Stepper::deposit_stops`] the
    /// grains deposited in the step are still in `sys`, at their contact
    /// state, listed by [`Stepper::deposited`] (MODEL.md §15 removes them).
    pub fn advance<F: FluidSeen, R: Rng + ?Sized, O: Observer>(
        &mut self,
        sys: &mut System,
        p: &Params,
        flow: &F,
        rng: &mut R,
        obs: &mut O,
    ) -> Result<StepReport, StepError<O::Error>> {
        self.free_flight(sys, p, flow);
        self.bounded_travel(sys, p)?;
        self.classes_of(sys);
        self.search_events(sys, p);
        let mut report = self.resolve_events(sys, p, flow, rng, obs)?;
        report.multi = self.event_counts.iter().filter(|&&k| k > 1).count() as u32;
        self.wrap_and_check(sys, p)?;
        if p.bed.row().is_some() {
            let pairs = self.overlapping_pairs(sys, p);
            self.graded.overlap_pairs += pairs;
            obs.overlaps(u32::try_from(pairs).unwrap_or(u32::MAX))
                .map_err(StepError::Observer)?;
        }
        Ok(report)
    }

    /// The pairs of grains (not deposited) closer than their contact
    /// distance at the end of the step (MODEL.md §18b: unequal grains can
    /// meet while their velocities already separate). A pair of grains
    /// that had no event ends where their first segments end: it is among
    /// the pairs the first search found within reach and about in contact
    /// there. A pair with a grain whose segment changed is among that
    /// grain's cell neighbours (which cover its motion, or every grain once
    /// it escaped the bound).
    fn overlapping_pairs(&mut self, sys: &System, p: &Params) -> u64 {
        let overlap = |i: usize, j: usize| {
            let (gi, gj) = (&sys.grains[i], &sys.grains[j]);
            let d = contact_distance(p.class(gi.class).diameter, p.class(gj.class).diameter);
            let dy = gi.kin.y - gj.kin.y;
            if dy * dy >= d * d {
                return 0; // apart in height alone
            }
            let dx = minimum_image(gi.kin.x - gj.kin.x, sys.length);
            u64::from(dx * dx + dy * dy < d * d)
        };
        let n = sys.grains.len();
        let (versions, deposited) = (&self.versions, &self.is_deposited);
        let unchanged = |i: usize| versions[i] == 0 && !deposited[i];
        let mut count = 0;
        for &(i, j) in &self.close_pairs {
            let (i, j) = (i as usize, j as usize);
            if unchanged(i) && unchanged(j) {
                count += overlap(i, j);
            }
        }
        let mut nbr = std::mem::take(&mut self.neighbours);
        let seen = &mut self.seen;
        seen.clear();
        seen.resize(n, u32::MAX);
        for c in (0..n).filter(|&c| versions[c] > 0 && !deposited[c]) {
            self.cells.neighbours(c, n, &mut nbr);
            for &q in &nbr {
                let q = q as usize;
                // each pair once: with an unchanged grain, or the other
                // changed grain after `c`
                if q == c || deposited[q] || (versions[q] > 0 && q < c) || seen[q] == c as u32 {
                    continue;
                }
                seen[q] = c as u32;
                count += overlap(c, q);
            }
        }
        self.neighbours = nbr;
        count
    }

    /// The indices (in `sys.grains`, ascending) of the grains deposited in
    /// the last step (MODEL.md §15; empty without [`Stepper::deposit_stops`]).
    pub fn deposited(&mut self) -> &[u32] {
        self.deposited.sort_unstable();
        &self.deposited
    }

    /// 1. Free flight (§3): every grain's tentative segment, its RK4 end
    ///    state over the step; per-grain counters reset.
    fn free_flight<F: FluidSeen>(&mut self, sys: &System, p: &Params, flow: &F) {
        let n = sys.grains.len();

        self.segments.clear();
        self.step_start_x.clear();
        for (i, g) in sys.grains.iter().enumerate() {
            self.segments.push(Segment {
                a: 0.0,
                start: g.kin,
                end: rk4_step(p.class(g.class), &flow.seen_by(i), &g.kin, sys.dt),
            });
            self.step_start_x.push(g.kin.x);
        }
        self.dt = sys.dt;
        self.versions.clear();
        self.versions.resize(n, 0);
        self.event_counts.clear();
        self.event_counts.resize(n, 0);
        self.resolved_counts.clear();
        self.resolved_counts.resize(n, 0);
        self.deposited.clear();
        self.is_deposited.clear();
        self.is_deposited.resize(n, false);
    }

    /// A grain carried farther in one step than
    /// [`crate::limits::MAX_STEP_TRAVEL_D`] × 10 diameters stops the run:
    /// the step's contact search would pass every bed sphere on the way and
    /// not finish in any useful time (Δt far too long for this flow).
    fn bounded_travel(&self, sys: &System, p: &Params) -> Result<(), InvariantViolation> {
        let most = 10.0 * crate::limits::MAX_STEP_TRAVEL_D * p.bed.sphere_diameter();
        for (g, seg) in sys.grains.iter().zip(&self.segments) {
            let travel = (seg.end.x - seg.start.x).abs();
            if travel > most {
                return Err(InvariantViolation {
                    step: sys.step,
                    t: sys.time(),
                    id: g.id,
                    what: format!(
                        "carried {travel:.3e} m in one step, more than {most} m ({} bed diameters): Δt is far too long for this flow",
                        10.0 * crate::limits::MAX_STEP_TRAVEL_D
                    ),
                });
            }
        }
        Ok(())
    }

    /// The classes of the step's grains, kept beside their segments.
    fn classes_of(&mut self, sys: &System) {
        self.classes.clear();
        self.classes.extend(sys.grains.iter().map(|g| g.class));
    }

    /// 2. Event search (§4, §5) from the start of the step: every grain's
    ///    first bed contact and every neighbouring pair's first contact.
    fn search_events(&mut self, sys: &System, p: &Params) {
        let n = sys.grains.len();
        self.queue.clear();
        for i in 0..n {
            self.push_bed_candidate(p, i, 0.0);
        }
        self.cells
            .build(p.broad_phase, &self.segments, &self.classes, p, sys.length);
        // each grain's start and the half-width of what its segment can
        // reach, `|Δx| + d/2`, and the heights it can reach, its segment's
        // `y` range widened by `d/2`: a pair whose start gap exceeds the
        // two half-widths, or whose height ranges are apart (with room for
        // rounding), fails the cheap reject of `push_pair_candidate`,
        // which is not called for it
        let mut sweep = std::mem::take(&mut self.sweep);
        let mut heights = std::mem::take(&mut self.heights);
        sweep.resize(n, (0.0, 0.0));
        heights.resize(n, Heights::default());
        for (((s, &c), reach), h) in self
            .segments
            .iter()
            .zip(&self.classes)
            .zip(sweep.iter_mut())
            .zip(heights.iter_mut())
        {
            let half = 0.5 * p.class(c).diameter;
            *reach = (s.start.x, (s.end.x - s.start.x).abs() + half);
            *h = Heights::of(&s.start, &s.end, half);
        }
        let length = sys.length;
        self.close_pairs.clear();
        // only a graded bed counts overlaps (MODEL.md §18b)
        let counts_overlaps = p.bed.row().is_some();
        let mut nbr = std::mem::take(&mut self.neighbours);
        for i in 0..n {
            self.cells.neighbours(i, n, &mut nbr);
            let (xi, wi) = sweep[i];
            for &j in &nbr {
                let j = j as usize;
                if j > i {
                    let (xj, wj) = sweep[j];
                    if minimum_image(xi - xj, length).abs() > (wi + wj) * (1.0 + 1e-9)
                        || !heights[i].meet(&heights[j])
                    {
                        continue;
                    }
                    if counts_overlaps && self.may_overlap_at_end(p, length, i, j) {
                        self.close_pairs.push((i as u32, j as u32));
                    }
                    self.push_pair_candidate(p, length, i, j, 0.0);
                }
            }
        }
        self.neighbours = nbr;
        self.sweep = sweep;
        self.heights = heights;
    }

    /// 3. Resolution in time order (§4, §5, §7): the earliest valid event is
    ///    resolved, the grains it changed are searched again from its
    ///    instant, until the queue is empty; a grain at the per-grain event
    ///    cap has its further events of the step dropped.
    fn resolve_events<F: FluidSeen, R: Rng + ?Sized, O: Observer>(
        &mut self,
        sys: &System,
        p: &Params,
        flow: &F,
        rng: &mut R,
        obs: &mut O,
    ) -> Result<StepReport, StepError<O::Error>> {
        let mut report = StepReport::default();
        while let Some(c) = self.queue.pop() {
            let (i, j) = (c.i as usize, c.j as usize);
            let pair = c.event.is_pair();
            if self.versions[i] != c.version_i || (pair && self.versions[j] != c.version_j) {
                continue; // computed on a segment that has changed since
            }
            let cap = p.max_events_per_grain;
            let at_cap = self.resolved_counts[i] >= cap || (pair && self.resolved_counts[j] >= cap);
            if at_cap {
                // a grain caught in a runaway loop: its further events in
                // this step are dropped (and the step reported); with
                // deposition, one whose next event is a bed contact (a fine
                // grain pinched between the bed and a coarse one) is
                // deposited there rather than carried into the bed
                report.cap_hit = true;
                if !(self.deposit_stops && matches!(c.event, Event::Bed { .. })) {
                    continue;
                }
            }
            let other = pair.then_some(j);
            for g in std::iter::once(i).chain(other) {
                self.resolved_counts[g] += 1;
                self.versions[g] += 1;
            }
            match c.event {
                Event::Bed { bed_x } => {
                    let hit = BedHit {
                        i,
                        r: c.r,
                        bed_x,
                        at_cap,
                    };
                    self.resolve_bed_contact(sys, p, flow, rng, obs, hit)?;
                    report.bed_contacts += 1;
                    self.event_counts[i] += 1;
                }
                Event::Collision => {
                    self.resolve_collision(sys, p, flow, obs, &c)?;
                    report.collisions += 1;
                    self.event_counts[i] += 1;
                    self.event_counts[j] += 1;
                }
                Event::SegmentOverlap => {
                    self.correct_segment_overlap(sys.length, i, j, c.r);
                    report.segment_corrections += 1;
                }
            }
            if !self.is_deposited[i] {
                self.search_after_event(p, sys.length, i, other, c.r);
            }
        }
        Ok(report)
    }

    /// 4. Periodic wrap (§6) of the end states, the step counted, and the
    ///    invariant checks (finite state, centre above the crests).
    fn wrap_and_check(&mut self, sys: &mut System, p: &Params) -> Result<(), InvariantViolation> {
        sys.step += 1;
        let t = sys.time();
        for (k, g) in sys.grains.iter_mut().enumerate() {
            let end = self.segments[k].end;
            g.xu += end.x - self.step_start_x[k];
            g.kin = Kinematics {
                x: wrap(end.x, sys.length),
                ..end
            };
            if !self.is_deposited[k] {
                check_invariants(g, p, sys.step, t)?;
            }
        }
        Ok(())
    }

    /// Push the first bed contact of grain `i` after step fraction `r0`.
    fn push_bed_candidate(&mut self, p: &Params, i: usize, r0: f64) {
        if self.is_deposited[i] {
            return;
        }
        let seg = &self.segments[i];
        let a = seg.at(r0);
        let grain_d = p.class(self.classes[i]).diameter;
        let hit = match p.bed.row() {
            None => bed_contact_on_segment(p.rebound, &p.bed, grain_d, &a, &seg.end),
            Some(row) => graded_bed_contact_on_segment(
                p.rebound,
                row,
                p.bed.sphere_diameter(),
                grain_d,
                &a,
                &seg.end,
            )
            .map(|(s, _, xk)| (s, xk)),
        };
        if let Some((s, xk)) = hit {
            self.queue.push(Candidate {
                r: r0 + s * (1.0 - r0),
                event: Event::Bed { bed_x: xk },
                i: i as u32,
                j: i as u32,
                version_i: self.versions[i],
                version_j: self.versions[i],
            });
        }
    }

    /// Push the first contact of grains `i < j` after step fraction `r0`.
    fn push_pair_candidate(&mut self, p: &Params, length: f64, i: usize, j: usize, r0: f64) {
        let (i, j) = (i.min(j), i.max(j));
        if self.is_deposited[i] || self.is_deposited[j] {
            return; // a deposited grain takes no further part in the step
        }
        let (si, sj) = (&self.segments[i], &self.segments[j]);
        let (ai, aj) = (si.at(r0), sj.at(r0));
        let (di, dj) = (
            p.class(self.classes[i]).diameter,
            p.class(self.classes[j]).diameter,
        );
        let touch = contact_distance(di, dj);
        // cheap reject: streamwise gap larger than the contact distance plus
        // both displacements
        let reach = touch + (si.end.x - ai.x).abs() + (sj.end.x - aj.x).abs();
        if minimum_image(ai.x - aj.x, length).abs() > reach {
            return;
        }
        // or heights apart by more than the contact distance all along
        let (hi, hj) = (
            Heights::of(&ai, &si.end, 0.5 * di),
            Heights::of(&aj, &sj.end, 0.5 * dj),
        );
        if !hi.meet(&hj) {
            return;
        }
        if let Some((s, kind)) = pair_contact_on_segments(&ai, &si.end, &aj, &sj.end, touch, length)
        {
            self.queue.push(Candidate {
                r: r0 + s * (1.0 - r0),
                event: match kind {
                    PairContact::Collision => Event::Collision,
                    PairContact::SegmentOverlap => Event::SegmentOverlap,
                },
                i: i as u32,
                j: j as u32,
                version_i: self.versions[i],
                version_j: self.versions[j],
            });
        }
    }

    /// Whether grains `i` and `j` may overlap where their first segments
    /// end: closer than their contact distance, with room `10⁻⁶` of its
    /// square for the rounding of the wrapped end positions the overlap
    /// count compares (pairs farther apart are not counted there).
    #[inline]
    fn may_overlap_at_end(&self, p: &Params, length: f64, i: usize, j: usize) -> bool {
        let (ei, ej) = (&self.segments[i].end, &self.segments[j].end);
        let d = contact_distance(
            p.class(self.classes[i]).diameter,
            p.class(self.classes[j]).diameter,
        );
        let dx = minimum_image(ei.x - ej.x, length);
        let dy = ei.y - ej.y;
        dx * dx + dy * dy < d * d * (1.0 + 1e-6)
    }

    /// Search again the events of the grains whose segments changed at `r0`.
    fn search_after_event(&mut self, p: &Params, length: f64, i: usize, j: Option<usize>, r0: f64) {
        let n = self.segments.len();
        for changed in std::iter::once(i).chain(j) {
            self.cells
                .check_escape(changed, &self.segments[changed], self.step_start_x[changed]);
        }
        let mut nbr = std::mem::take(&mut self.neighbours);
        for changed in std::iter::once(i).chain(j) {
            self.push_bed_candidate(p, changed, r0);
            self.cells.neighbours(changed, n, &mut nbr);
            for &q in &nbr {
                let q = q as usize;
                if q == changed || (Some(q) == j && changed == i) {
                    continue; // the pair (i, j) is pushed once, below
                }
                self.push_pair_candidate(p, length, changed, q, r0);
            }
        }
        self.neighbours = nbr;
        if let Some(j) = j {
            self.push_pair_candidate(p, length, i, j, r0);
        }
    }

    /// Give grain `i` a new state at step fraction `r` and carry it through
    /// the rest of the step by RK4.
    fn restart_segment<F: FluidSeen>(
        &mut self,
        p: &Params,
        flow: &F,
        i: usize,
        r: f64,
        k: Kinematics,
    ) {
        self.segments[i] = Segment {
            a: r,
            start: k,
            end: rk4_step(
                p.class(self.classes[i]),
                &flow.seen_by(i),
                &k,
                (1.0 - r) * self.dt,
            ),
        };
    }

    fn resolve_bed_contact<F: FluidSeen, R: Rng + ?Sized, O: Observer>(
        &mut self,
        sys: &System,
        p: &Params,
        flow: &F,
        rng: &mut R,
        obs: &mut O,
        hit: BedHit,
    ) -> Result<(), StepError<O::Error>> {
        let BedHit {
            i,
            r,
            bed_x,
            at_cap,
        } = hit;
        let k = self.segments[i].at(r);
        let class = p.class(self.classes[i]);
        let (mut hidden, mut sphere) = (false, None);
        let (rebound, xi): (Rebound, Option<f64>) = match (p.rebound, p.bed.row()) {
            _ if at_cap => {
                // no draw: the stop is not a rebound; the angles logged are
                // the true tangent's, as in geometric mode
                let r = geometric_rebound(p, class, &k, bed_x);
                (
                    Rebound {
                        continues: false,
                        ..r
                    },
                    None,
                )
            }
            (ReboundModel::Stochastic, None) => {
                let xi: f64 = rng.random();
                (stochastic_rebound(p, class, k.u, k.v, xi), Some(xi))
            }
            (ReboundModel::Stochastic, Some(row)) => {
                // MODEL §18b: the ray construction over the owner of the contact
                let xi: f64 = rng.random();
                let owner = row.envelope(k.x, class.diameter);
                sphere = Some(owner.owner as u32);
                if k.y < owner.height * (1.0 - 1e-12) {
                    self.graded.contacts_inside_envelope[usize::from(self.classes[i])] += 1;
                }
                let r;
                (r, hidden) =
                    graded_stochastic_rebound(p, class, row, owner.owner, owner.owner_x, &k, xi);
                self.graded.rebound_hidden_arc += u64::from(hidden);
                (r, Some(xi))
            }
            (ReboundModel::Geometric, _) => (geometric_rebound(p, class, &k, bed_x), None),
        };
        // MODEL §18b: the sphere contacted is the owner of the contact's x
        if let (None, Some(row)) = (sphere, p.bed.row()) {
            sphere = Some(row.envelope(k.x, class.diameter).owner as u32);
        }
        let t = (sys.step as f64 + r) * sys.dt;
        let step = sys.step + 1;
        let g = &sys.grains[i];
        let xu = g.xu + (k.x - self.step_start_x[i]);
        obs.bed_contact(&BedContact {
            t,
            step,
            id: g.id,
            x: wrap(k.x, sys.length),
            xu,
            y: k.y,
            u_in: k.u,
            v_in: k.v,
            u_out: rebound.u_out,
            v_out: rebound.v_out,
            theta_in: rebound.theta_in,
            alpha: rebound.alpha,
            xi,
            stopped: !rebound.continues,
            class: self.classes[i],
            sphere,
            hidden,
        })
        .map_err(StepError::Observer)?;
        let new = if rebound.continues {
            Kinematics {
                u: rebound.u_out,
                v: rebound.v_out,
                ..k
            }
        } else if self.deposit_stops {
            // §15: deposited at the contact instant; it rests there for the
            // rest of the step, takes part in no further event, and leaves
            // the system after the step
            self.segments[i] = Segment {
                a: r,
                start: k,
                end: k,
            };
            self.is_deposited[i] = true;
            self.deposited.push(i as u32);
            return Ok(());
        } else {
            // §7: picked up at once where it stopped, at y = d, raised above
            // any grain it would overlap
            let y = self.pickup_height(p, sys.length, i, k.x, r);
            let new = Kinematics {
                x: k.x,
                y,
                u: p.pickup_u,
                v: p.pickup_v,
            };
            obs.pickup(&PickupEvent {
                t,
                step,
                id: g.id,
                x: wrap(k.x, sys.length),
                xu,
                y,
                u: new.u,
                v: new.v,
                entrainment: false,
                class: self.classes[i],
            })
            .map_err(StepError::Observer)?;
            new
        };
        self.restart_segment(p, flow, i, r, new);
        Ok(())
    }

    /// `y = d` (the contact distance of the grain and a bed sphere), raised
    /// until it just touches any grain it would overlap at
    /// step fraction `r`, repeated until free (MODEL.md §7). The result is
    /// the lowest free height at or above `d` whatever order the grains are
    /// visited in (every raise lifts it to the top of an interval that holds
    /// no free height), so only the broad-phase neighbours are visited: a
    /// grain that overlaps grain `i` at `r` is one of them.
    fn pickup_height(&mut self, p: &Params, length: f64, i: usize, x: f64, r: f64) -> f64 {
        let d_i = p.class(self.classes[i]).diameter;
        let mut y = contact_distance(d_i, p.bed.sphere_diameter());
        let n = self.segments.len();
        let mut nbr = std::mem::take(&mut self.neighbours);
        self.cells.neighbours(i, n, &mut nbr);
        // each raise puts the grain above another one, so n passes suffice
        for _ in 0..=n {
            let mut moved = false;
            for &q in &nbr {
                let q = q as usize;
                if q == i {
                    continue;
                }
                let kq = self.segments[q].at(r);
                let d = contact_distance(d_i, p.class(self.classes[q]).diameter);
                let dx = minimum_image(x - kq.x, length);
                let dy = y - kq.y;
                if dx * dx + dy * dy < d * d {
                    y = kq.y + (d * d - dx * dx).sqrt();
                    moved = true;
                }
            }
            if !moved {
                break;
            }
        }
        self.neighbours = nbr;
        y
    }

    fn resolve_collision<F: FluidSeen, O: Observer>(
        &mut self,
        sys: &System,
        p: &Params,
        flow: &F,
        obs: &mut O,
        c: &Candidate,
    ) -> Result<(), StepError<O::Error>> {
        let (i, j, r) = (c.i as usize, c.j as usize, c.r);
        let (ki, kj) = (self.segments[i].at(r), self.segments[j].at(r));
        let dx = minimum_image(ki.x - kj.x, sys.length);
        let phi = tangent_angle(dx, ki.y - kj.y);
        let (ci, cj) = (self.classes[i], self.classes[j]);
        let (vi, vj) = if ci == cj {
            collision_response(
                phi,
                p.particle_tangential,
                p.particle_normal,
                Vector2::new(ki.u, ki.v),
                Vector2::new(kj.u, kj.v),
            )
        } else {
            // MODEL §18b: the centre-of-mass velocity kept, masses ∝ d³
            unequal_collision_response(
                phi,
                p.particle_tangential,
                p.particle_normal,
                (p.class(ci).volume, p.class(cj).volume),
                Vector2::new(ki.u, ki.v),
                Vector2::new(kj.u, kj.v),
            )
        };
        obs.particle_collision(&ParticleContact {
            t: (sys.step as f64 + r) * sys.dt,
            step: sys.step + 1,
            r_c: r,
            phi,
            i: sys.grains[i].id,
            j: sys.grains[j].id,
            pos_i: [wrap(ki.x, sys.length), ki.y],
            pos_j: [wrap(kj.x, sys.length), kj.y],
            vel_i_in: [ki.u, ki.v],
            vel_j_in: [kj.u, kj.v],
            vel_i_out: [vi.x, vi.y],
            vel_j_out: [vj.x, vj.y],
            class_i: ci,
            class_j: cj,
        })
        .map_err(StepError::Observer)?;
        self.restart_segment(
            p,
            flow,
            i,
            r,
            Kinematics {
                u: vi.x,
                v: vi.y,
                ..ki
            },
        );
        self.restart_segment(
            p,
            flow,
            j,
            r,
            Kinematics {
                u: vj.x,
                v: vj.y,
                ..kj
            },
        );
        Ok(())
    }

    /// Remove the approaching normal part of the remaining relative
    /// displacement of a pair in contact whose velocities already separate
    /// (see [`PairContact::SegmentOverlap`]). The pair's mean displacement and
    /// all velocities are unchanged.
    fn correct_segment_overlap(&mut self, length: f64, i: usize, j: usize, r: f64) {
        let (ki, kj) = (self.segments[i].at(r), self.segments[j].at(r));
        let (ei, ej) = (self.segments[i].end, self.segments[j].end);
        let nx = minimum_image(ki.x - kj.x, length);
        let ny = ki.y - kj.y;
        let norm = (nx * nx + ny * ny).sqrt();
        if norm > 0.0 {
            let (nx, ny) = (nx / norm, ny / norm);
            let dn = ((ei.x - ki.x) - (ej.x - kj.x)) * nx + ((ei.y - ki.y) - (ej.y - kj.y)) * ny;
            if dn < 0.0 {
                // a hair more than the approaching part, so round-off cannot
                // leave the pair closing in
                let h = 0.5 * dn * (1.0 + 1e-9);
                self.segments[i].end.x -= h * nx;
                self.segments[i].end.y -= h * ny;
                self.segments[j].end.x += h * nx;
                self.segments[j].end.y += h * ny;
            }
        }
        self.segments[i].start = ki;
        self.segments[i].a = r;
        self.segments[j].start = kj;
        self.segments[j].a = r;
    }
}

/// Finite state, centre above the crest level (MODEL.md §1: `d/2`).
fn check_invariants(
    g: &super::system::Grain,
    p: &Params,
    step: u64,
    t: f64,
) -> Result<(), InvariantViolation> {
    let fail = |what: String| InvariantViolation {
        step,
        t,
        id: g.id,
        what,
    };
    if !g.kin.is_finite() || !g.xu.is_finite() {
        return Err(fail(format!("non-finite state {:?}", g.kin)));
    }
    if g.kin.y < p.bed.crest() {
        return Err(fail(format!(
            "centre at y = {} m, below the crest level d/2 = {} m",
            g.kin.y,
            p.bed.crest()
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    //! Deterministic event-loop cases, with drag and gravity switched off so
    //! that every segment is a straight line and the answers are closed
    //! forms. Tolerances: 1e-12 relative to the quantities' scale (a few
    //! root-finding and lerp round-offs).
    use super::*;
    use crate::physics::system::Grain;
    use crate::plan::Plan;

    const D: f64 = 0.005;
    const DT: f64 = 0.002;
    const V0: f64 = 1.0;
    const TOL: f64 = 1e-12;

    /// Still fluid.
    struct Still;
    impl crate::physics::flow::Flow for Still {
        fn velocity(&self, _: f64) -> f64 {
            0.0
        }
    }
    impl FluidSeen for Still {
        type Seen<'a> = &'a Still;
        fn seen_by(&self, _: usize) -> &Still {
            self
        }
    }

    use crate::physics::observer::Recorded as Log;

    /// Ballistic grains (no drag, no gravity), every coefficient the tests
    /// depend on set here.
    fn params(rebound: ReboundModel) -> Params {
        use crate::physics::grain::{Bed, ClassTable, GrainClass, GrainMaterial};
        let mut p = crate::config::Config::paper().params();
        let mut class = GrainClass::new(
            D,
            &GrainMaterial {
                density_ratio: p.density_ratio,
                added_mass: p.added_mass,
                drag_coefficient_inf: 0.4,
                kinematic_viscosity: p.kinematic_viscosity,
                gravity: p.gravity,
                sin_slope: 0.0,
                protrusion_per_d: 0.1,
                lift_coefficient: None,
            },
        );
        class.motion.drag_factor = 0.0;
        class.motion.gravity_x = 0.0;
        class.motion.gravity_y = 0.0;
        p.classes = ClassTable::single(class);
        p.bed = Bed::uniform(D);
        p.rebound = rebound;
        p.bed_tangential = 0.75;
        p.bed_normal = 0.75;
        p.particle_tangential = 0.8;
        p.particle_normal = 0.8;
        p.pickup_u = 0.0;
        p.pickup_v = 0.1;
        p.max_events_per_grain = 100;
        p.broad_phase = BroadPhase::AllPairs;
        p
    }

    fn grain(id: u32, x: f64, y: f64, u: f64, v: f64) -> Grain {
        Grain::new(id, Kinematics { x, y, u, v })
    }

    fn system(length: f64, grains: Vec<Grain>) -> System {
        System {
            step: 0,
            dt: DT,
            length,
            grains,
        }
    }

    fn step(sys: &mut System, p: &Params) -> (StepReport, Log) {
        let mut log = Log::default();
        let mut rng = rand_pcg::Pcg64::new(1, 1);
        let r = Stepper::new()
            .step(sys, p, &Still, &mut rng, &mut log)
            .unwrap();
        (r, log)
    }

    fn close(a: f64, b: f64, scale: f64) -> bool {
        (a - b).abs() <= TOL * scale
    }

    #[test]
    fn a_grain_dropped_onto_a_crest_rebounds_as_eq_4_says() {
        // centre above the crest of the bed sphere at x = 0, falling at V0:
        // it reaches y = d at r = 0.4, leaves with v = f·V0 (α = 0)
        let p = params(ReboundModel::Geometric);
        let mut sys = system(20.0 * D, vec![grain(0, 0.0, D + 0.4 * V0 * DT, 0.0, -V0)]);
        let (r, log) = step(&mut sys, &p);
        assert_eq!((r.bed_contacts, r.collisions, r.multi), (1, 0, 0));
        let e = &log.bed[0];
        assert!(close(e.t, 0.4 * DT, DT), "t = {}", e.t);
        assert_eq!((e.step, e.id, e.stopped), (1, 0, false));
        assert!(close(e.y, D, D) && close(e.x, 0.0, D));
        assert_eq!((e.u_in, e.alpha), (0.0, 0.0));
        assert!(close(e.v_in, -V0, V0));
        assert!(close(e.theta_in, std::f64::consts::FRAC_PI_2, 1.0));
        assert!(close(e.u_out, 0.0, V0) && close(e.v_out, 0.75 * V0, V0));
        let k = sys.grains[0].kin;
        assert!(close(k.y, D + 0.75 * V0 * 0.6 * DT, D), "y = {}", k.y);
        assert!(close(k.v, 0.75 * V0, V0) && close(k.x, 0.0, D));
        assert_eq!((log.states, sys.step), (1, 1));
    }

    #[test]
    fn a_grain_too_slow_after_the_bed_stops_and_is_picked_up() {
        // v_out = 0.75·0.01 m/s fails Eq. 6: deposition, then pick-up at y = d
        let p = params(ReboundModel::Geometric);
        let v = 0.01;
        let mut sys = system(20.0 * D, vec![grain(0, 0.0, D + 0.5 * v * DT, 0.0, -v)]);
        let (_, log) = step(&mut sys, &p);
        assert!(log.bed[0].stopped);
        let pk = &log.pickups[0];
        assert!(close(pk.t, log.bed[0].t, DT));
        assert_eq!((pk.y, pk.u, pk.v), (D, p.pickup_u, p.pickup_v));
        let k = sys.grains[0].kin;
        assert!(close(k.y, D + p.pickup_v * 0.5 * DT, D), "y = {}", k.y);
    }

    #[test]
    fn with_deposit_stops_a_stopped_grain_is_deposited_at_the_contact_instant() {
        // MODEL §15: the same slow grain deposits instead: no pick-up; it
        // rests at the contact for the rest of the step and takes part in
        // no further event, while a second grain that would have hit it
        // at r = 0.8 flies on
        let p = params(ReboundModel::Geometric);
        let v = 0.01;
        let slow = grain(0, 0.0, D + 0.5 * v * DT, 0.0, -v);
        // grain 1 moves left at V0 at y = 1.5 d, clear of the bed, and
        // would touch grain 0 resting at (0, d) at r = 0.8 (dx = √3/2·d)
        let reach = 0.75_f64.sqrt() * D;
        let fast = grain(1, reach + 0.8 * V0 * DT, 1.5 * D, -V0, 0.0);
        let mut sys = system(20.0 * D, vec![slow, fast]);
        let mut log = Log::default();
        let mut stepper = Stepper::new();
        stepper.deposit_stops = true;
        let mut rng = rand_pcg::Pcg64::new(1, 1);
        let r = stepper
            .advance(&mut sys, &p, &Still, &mut rng, &mut log)
            .unwrap();
        assert_eq!(log.bed.len(), 1);
        assert!(log.bed[0].stopped && log.pickups.is_empty());
        assert_eq!(
            (r.collisions, log.pairs.len()),
            (0, 0),
            "no event with a deposited grain"
        );
        assert_eq!(stepper.deposited(), &[0]);
        // at its contact state, not raised
        let k = sys.grains[0].kin;
        assert!(close(k.y, D, D) && close(k.x, 0.0, D), "{k:?}");
        assert!(close(sys.grains[0].xu, log.bed[0].xu, D));
        // the other grain went on in free flight
        let x1 = reach - 0.2 * V0 * DT;
        assert!(close(sys.grains[1].kin.x, x1, D), "{:?}", sys.grains[1].kin);
        // without the option the same step picks the grain up and no grain
        // is listed (so the comparison can fail)
        let mut sys = system(20.0 * D, vec![slow, fast]);
        let mut stepper = Stepper::new();
        stepper
            .advance(&mut sys, &p, &Still, &mut rng, &mut Log::default())
            .unwrap();
        assert!(stepper.deposited().is_empty());
    }

    #[test]
    fn a_head_on_pair_exchanges_momentum_by_eq_12() {
        // surface gap 0.8·V0·Δt closing at 2·V0: contact at r = 0.4
        let p = params(ReboundModel::Stochastic);
        let (x1, y) = (20.0 * D, 5.0 * D);
        let x2 = x1 + D + 0.8 * V0 * DT;
        let mut sys = system(
            100.0 * D,
            vec![grain(0, x1, y, V0, 0.0), grain(1, x2, y, -V0, 0.0)],
        );
        let (r, log) = step(&mut sys, &p);
        assert_eq!((r.bed_contacts, r.collisions), (0, 1));
        let c = &log.pairs[0];
        assert_eq!((c.i, c.j, c.step), (0, 1, 1));
        assert!(close(c.r_c, 0.4, 1.0) && close(c.t, 0.4 * DT, DT));
        assert!(close(c.pos_j[0] - c.pos_i[0], D, D));
        // the normal (x) components reverse with f_p, nothing else changes
        assert!(close(c.vel_i_out[0], -0.8 * V0, V0), "{:?}", c.vel_i_out);
        assert!(close(c.vel_j_out[0], 0.8 * V0, V0), "{:?}", c.vel_j_out);
        assert!(close(c.vel_i_out[1], 0.0, V0) && close(c.vel_j_out[1], 0.0, V0));
        let (a, b) = (sys.grains[0].kin, sys.grains[1].kin);
        assert!(close(a.u + b.u, 0.0, V0), "momentum");
        assert!(close(a.x, x1 + V0 * 0.4 * DT - 0.8 * V0 * 0.6 * DT, D));
        assert!(close(b.x, x2 - V0 * 0.4 * DT + 0.8 * V0 * 0.6 * DT, D));
    }

    /// Grain 0 runs into grain 1 at r = 0.2, which then runs into grain 2 at
    /// r = 0.5 (at 0.9·V0, the speed the first collision gives it).
    fn chain() -> (System, [f64; 3]) {
        let y = 5.0 * D;
        let x0 = 20.0 * D;
        let x1 = x0 + D + 0.2 * V0 * DT;
        let x2 = x1 + D + 0.9 * V0 * 0.3 * DT;
        let g = vec![
            grain(0, x0, y, V0, 0.0),
            grain(1, x1, y, 0.0, 0.0),
            grain(2, x2, y, 0.0, 0.0),
        ];
        (system(100.0 * D, g), [x0, x1, x2])
    }

    #[test]
    fn a_three_body_chain_resolves_in_time_order_within_one_step() {
        let p = params(ReboundModel::Stochastic);
        let (mut sys, _) = chain();
        let (r, log) = step(&mut sys, &p);
        assert_eq!((r.collisions, r.multi, r.cap_hit), (2, 1, false));
        let (c1, c2) = (&log.pairs[0], &log.pairs[1]);
        assert_eq!(((c1.i, c1.j), (c2.i, c2.j)), ((0, 1), (1, 2)));
        assert!(
            close(c1.r_c, 0.2, 1.0) && close(c2.r_c, 0.5, 1.0),
            "{} {}",
            c1.r_c,
            c2.r_c
        );
        // head-on with f_p = 0.8: (1 ∓ f)/2 of the incoming speed
        let u: Vec<f64> = sys.grains.iter().map(|g| g.kin.u).collect();
        for (got, want) in u.iter().zip([0.1, 0.09, 0.81]) {
            assert!(close(*got, want * V0, V0), "{u:?}");
        }
        assert!(close(u.iter().sum::<f64>(), V0, V0), "momentum");
    }

    #[test]
    fn the_overlap_count_is_every_pair_closer_than_its_contact_distance() {
        use rand::{RngExt, SeedableRng};
        let cfg = crate::config::Config::build("graded", None, &[]).unwrap();
        let plan = cfg.run_plan();
        let g = plan.sediment.as_ref().unwrap();
        for rebound in [ReboundModel::Stochastic, ReboundModel::Geometric] {
            let mut p = plan.params.graded(g, g.bed_row(0.3));
            p.rebound = rebound;
            let row = p.bed.row().unwrap().clone();
            let length = row.length();
            let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
            // a crowded layer of fine and coarse grains, some overlapping
            let grains = (0..200)
                .map(|id| {
                    let class = u8::from(rng.random::<f64>() < 0.3);
                    let x = rng.random::<f64>() * length;
                    let y = row.envelope(x, p.class(class).diameter).height
                        + 1e-4
                        + 0.02 * rng.random::<f64>();
                    let (u, v) = (1.5 * rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5);
                    let mut grain = grain(id, x, y, u, v);
                    grain.class = class;
                    grain
                })
                .collect();
            let mut sys = system(length, grains);
            let mut stepper = Stepper::new();
            let mut log = Log::default();
            let (mut total, mut before) = (0, 0);
            for _ in 0..60 {
                stepper
                    .step(&mut sys, &p, &Still, &mut rng, &mut log)
                    .unwrap();
                let counted = stepper.graded.overlap_pairs - before;
                before = stepper.graded.overlap_pairs;
                let gs = &sys.grains;
                let mut every = 0;
                for i in 0..gs.len() {
                    for j in i + 1..gs.len() {
                        let d = contact_distance(
                            p.class(gs[i].class).diameter,
                            p.class(gs[j].class).diameter,
                        );
                        let dx = minimum_image(gs[i].kin.x - gs[j].kin.x, length);
                        let dy = gs[i].kin.y - gs[j].kin.y;
                        every += u64::from(dx * dx + dy * dy < d * d);
                    }
                }
                assert_eq!(counted, every, "{rebound:?} step {}", sys.step);
                total += every;
            }
            assert!(total > 20, "{rebound:?}: {total}");
        }
    }

    #[test]
    fn the_per_grain_event_cap_drops_the_rest_of_the_step() {
        let mut p = params(ReboundModel::Stochastic);
        p.max_events_per_grain = 1;
        let (mut sys, [_, _, x2]) = chain();
        let (r, log) = step(&mut sys, &p);
        assert_eq!((r.collisions, r.cap_hit), (1, true));
        assert_eq!((log.pairs[0].i, log.pairs[0].j), (0, 1));
        // grain 2 was never hit
        assert_eq!(sys.grains[2].kin.u, 0.0);
        assert_eq!(sys.grains[2].kin.x, x2);
    }

    #[test]
    fn with_deposit_stops_a_grain_at_the_cap_is_deposited_at_its_next_bed_contact() {
        // a grain at the event cap whose next event is a bed contact (a fine
        // grain pinched between the bed and a coarse one) stops there, with
        // no draw, instead of being carried into the bed
        let mut p = params(ReboundModel::Stochastic);
        p.max_events_per_grain = 0;
        let v = 0.5;
        let falling = grain(0, 0.0, D + 0.5 * v * DT, 0.0, -v);
        let mut sys = system(20.0 * D, vec![falling]);
        let mut log = Log::default();
        let mut stepper = Stepper::new();
        stepper.deposit_stops = true;
        let mut rng = rand_pcg::Pcg64::new(1, 1);
        let r = stepper
            .advance(&mut sys, &p, &Still, &mut rng, &mut log)
            .unwrap();
        assert!(r.cap_hit);
        assert_eq!(log.bed.len(), 1);
        assert!(log.bed[0].stopped && log.bed[0].xi.is_none());
        assert_eq!(stepper.deposited(), &[0]);
        let k = sys.grains[0].kin;
        assert!(close(k.y, D, D), "{k:?}");
        assert_eq!(
            rng.random::<f64>(),
            rand_pcg::Pcg64::new(1, 1).random::<f64>(),
            "no draw"
        );
        // without deposition the event is dropped and the grain goes on
        // below the crest (so the comparison can fail)
        let mut sys = system(20.0 * D, vec![falling]);
        let mut log = Log::default();
        let r = Stepper::new().advance(&mut sys, &p, &Still, &mut rng, &mut log);
        assert!(log.bed.is_empty(), "{r:?}");
    }

    #[test]
    fn a_pair_meets_across_the_periodic_boundary() {
        let p = params(ReboundModel::Stochastic);
        let l = 10.0 * D;
        let y = 5.0 * D;
        let xa = l - 0.5 * D - 0.4 * V0 * DT;
        let xb = 0.5 * D + 0.4 * V0 * DT;
        let mut sys = system(l, vec![grain(0, xa, y, V0, 0.0), grain(1, xb, y, -V0, 0.0)]);
        let (r, log) = step(&mut sys, &p);
        assert_eq!(r.collisions, 1);
        let c = &log.pairs[0];
        assert!(close(c.r_c, 0.4, 1.0), "r_c = {}", c.r_c);
        // logged positions are wrapped into [0, L): a at the end, b at the start
        assert!(close(c.pos_i[0], l - 0.5 * D, D), "{:?}", c.pos_i);
        assert!(close(c.pos_j[0], 0.5 * D, D), "{:?}", c.pos_j);
        assert!(close(c.vel_i_out[0], -0.8 * V0, V0) && close(c.vel_j_out[0], 0.8 * V0, V0));
        for g in &sys.grains {
            assert!((0.0..l).contains(&g.kin.x), "x = {} not wrapped", g.kin.x);
        }
    }

    /// The first bed contact of one paper grain in one step of the paper's
    /// log law, with or without §17a's lift, and the grain's start state.
    fn paper_contact(lift: bool) -> (BedContact, Kinematics, Params, crate::formulas::LogLaw) {
        let mut cfg = crate::config::Config::paper();
        if lift {
            cfg.flow.lift = crate::config::LiftModel::WibergSmith;
            cfg.flow.lift_coefficient = Some(0.2);
        }
        let (p, flow) = (crate::plan::Plan::params(&cfg), cfg.flow());
        let d = p.diameter();
        // over the crest at x = 0.5 d past a sphere, coming down at 0.4 m/s
        let start = Kinematics {
            x: 0.3 * d,
            y: d + 0.0004,
            u: 0.6,
            v: -0.4,
        };
        let mut sys = System {
            step: 0,
            dt: cfg.time.dt,
            length: 47.0 * d,
            grains: vec![Grain::new(0, start)],
        };
        let mut log = Log::default();
        let mut rng = rand_pcg::Pcg64::new(1, 1);
        Stepper::new()
            .step(&mut sys, &p, &flow, &mut rng, &mut log)
            .unwrap();
        (log.bed[0], start, p, flow)
    }

    #[test]
    fn a_lift_runs_bed_contact_lies_on_the_segment_to_the_lift_rk4_end() {
        // MODEL §17a: the event search evaluates no force; it finds the
        // contact on the straight segment to the step's RK4 end, which has
        // the lift in every stage: so the contact instant and point are
        // those of that segment, not of the segment without lift
        let (e, start, p, flow) = paper_contact(true);
        let c = p.class(0);
        assert!(c.lift_factor.is_some());
        let dt = crate::config::Config::paper().time.dt;
        let end = rk4_step(c, &flow, &start, dt);
        let r = e.t / dt;
        assert!(r > 0.0 && r < 1.0, "r = {r}");
        let x = start.x + r * (end.x - start.x);
        let y = start.y + r * (end.y - start.y);
        assert!(
            (e.xu - x).abs() < 1e-12 && (e.y - y).abs() < 1e-12,
            "{e:?} vs ({x}, {y})"
        );
        // the contact is at distance d from a bed sphere's centre
        let d = p.diameter();
        let xk = (e.xu / d).round() * d;
        let dist = ((e.xu - xk).powi(2) + e.y * e.y).sqrt();
        assert!((dist - d).abs() < 1e-12 * d, "{dist} vs {d}");
        // without lift the same grain meets the bed elsewhere, later
        let (e0, ..) = paper_contact(false);
        assert!(c.lift_factor.unwrap() > 0.0);
        assert!(
            e0.t > e.t + 1e-7 || e0.t < e.t - 1e-7 || (e0.y - e.y).abs() > 1e-9,
            "{e0:?} {e:?}"
        );
        let lifted = end.v - rk4_step(&p0_class(&p), &flow, &start, dt).v;
        assert!(
            lifted.abs() > 1e-3,
            "the lift moves the step's end: {lifted}"
        );
    }

    /// The class of `p` with the lift taken away.
    fn p0_class(p: &Params) -> crate::physics::grain::GrainClass {
        let mut c = *p.class(0);
        c.lift_factor = None;
        c
    }

    proptest::proptest! {
        /// The pair search's cheap reject in height: two segments whose
        /// height ranges, widened by the radii, are apart (just beyond the
        /// rounding room included) have no contact by the full pair test;
        /// ranges that overlap (`gap < 0`) are not rejected.
        #[test]
        fn segments_apart_in_height_have_no_contact(
            x in 0.0f64..0.3, gap_x in -0.012f64..0.012,
            dxi in -0.004f64..0.004, dxj in -0.004f64..0.004,
            yi in 0.0f64..0.02, dyi in -0.003f64..0.003, dyj in -0.003f64..0.003,
            di in 0.001f64..0.01, dj in 0.001f64..0.01,
            gap in proptest::prop_oneof![0.0f64..2e-5, -0.5f64..0.0],
            above in proptest::bool::ANY,
            ui in -2.0f64..2.0, vi in -2.0f64..2.0, uj in -2.0f64..2.0, vj in -2.0f64..2.0,
        ) {
            let length = 0.3;
            let touch = contact_distance(di, dj);
            let ai = Kinematics { x, y: yi, u: ui, v: vi };
            let bi = Kinematics { x: x + dxi, y: yi + dyi, u: ui, v: vi };
            let ri = Heights::of(&ai, &bi, 0.5 * di);
            // j's lowest (highest) centre `touch·(1 + gap)` beyond i's range
            let yj = if above {
                ri.hi + 0.5 * dj + gap * touch - dyj.min(0.0)
            } else {
                ri.lo - 0.5 * dj - gap * touch - dyj.max(0.0)
            };
            let xj = wrap(x + gap_x, length);
            let aj = Kinematics { x: xj, y: yj, u: uj, v: vj };
            let bj = Kinematics { x: xj + dxj, y: yj + dyj, u: uj, v: vj };
            let rj = Heights::of(&aj, &bj, 0.5 * dj);
            proptest::prop_assert!(gap > 0.0 || ri.meet(&rj));
            if !ri.meet(&rj) {
                let hit = pair_contact_on_segments(&ai, &bi, &aj, &bj, touch, length);
                proptest::prop_assert!(hit.is_none(), "{ri:?} {rj:?}: {hit:?}");
            }
        }
    }
}
