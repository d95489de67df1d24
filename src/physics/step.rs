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

use super::bed::{bed_contact_on_segment, geometric_rebound, stochastic_rebound, Rebound};
use super::boundary::{minimum_image, wrap};
use super::collision::{collision_response, pair_contact_on_segments, tangent_angle, PairContact};
use super::flow::FluidSeen;
use super::free_flight::{rk4_step, Kinematics};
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

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Kind {
    Bed,
    Pair,
}

/// A candidate event, valid while both grains' segments are the ones it was
/// computed on (checked by version numbers).
#[derive(Debug, Clone, Copy)]
struct Candidate {
    r: f64,
    kind: Kind,
    i: u32,
    j: u32,
    version_i: u32,
    version_j: u32,
    /// Bed: centre `x` of the bed sphere touched. Pair: 1.0 for a segment overlap.
    aux: f64,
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
            .then(other.kind.cmp(&self.kind))
            .then(other.i.cmp(&self.i))
            .then(other.j.cmp(&self.j))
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
}

/// Broad phase: grains binned by their streamwise position at the start of
/// the step into periodic cells at least as wide as the reach `d + 2R`,
/// where `R` bounds how far any grain moves in the step. Two grains can
/// touch only if their cells are adjacent. A grain whose segment, after an
/// event, leaves the bound is "escaped" and checked against every grain.
#[derive(Debug, Default)]
struct CellList {
    /// 0: all pairs (too few cells, or asked for).
    n_cells: usize,
    width: f64,
    bound: f64,
    cell_of: Vec<u32>,
    starts: Vec<u32>,
    items: Vec<u32>,
    escaped: Vec<u32>,
    is_escaped: Vec<bool>,
}

impl CellList {
    fn build(&mut self, mode: BroadPhase, segments: &[Segment], length: f64, d: f64) {
        let n = segments.len();
        self.escaped.clear();
        self.is_escaped.clear();
        self.is_escaped.resize(n, false);
        let max_disp = segments
            .iter()
            .map(|s| (s.end.x - s.start.x).abs())
            .fold(0.0, f64::max);
        self.bound = 2.0 * max_disp + 0.25 * d;
        let reach = d + 2.0 * self.bound;
        let n_cells = (length / reach).floor() as usize;
        // below a few dozen grains checking every pair is cheaper than binning
        if mode == BroadPhase::AllPairs || n_cells < 3 || n < 24 {
            self.n_cells = 0;
            return;
        }
        self.n_cells = n_cells;
        self.width = length / n_cells as f64;
        self.cell_of.clear();
        self.starts.clear();
        self.starts.resize(n_cells + 1, 0);
        for s in segments {
            let c = ((wrap(s.start.x, length) / self.width) as usize).min(n_cells - 1);
            self.cell_of.push(c as u32);
            self.starts[c + 1] += 1;
        }
        for c in 0..n_cells {
            self.starts[c + 1] += self.starts[c];
        }
        self.items.clear();
        self.items.resize(n, 0);
        let mut fill = self.starts.clone();
        for (i, &c) in self.cell_of.iter().enumerate() {
            self.items[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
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
        let c = self.cell_of[p] as usize;
        for dc in [self.n_cells - 1, 0, 1] {
            let cc = (c + dc) % self.n_cells;
            out.extend_from_slice(
                &self.items[self.starts[cc] as usize..self.starts[cc + 1] as usize],
            );
        }
        out.extend_from_slice(&self.escaped);
    }
}

impl Stepper {
    /// A stepper with empty scratch space.
    pub fn new() -> Self {
        Self::default()
    }

    /// Advance `sys` by one step `Δt` (stages 1–4 of the module doc),
    /// reporting every event and the end state to `obs`.
    pub fn step<F: FluidSeen, R: Rng + ?Sized, O: Observer>(
        &mut self,
        sys: &mut System,
        p: &Params,
        flow: &F,
        rng: &mut R,
        obs: &mut O,
    ) -> Result<StepReport, StepError<O::Error>> {
        let n = sys.grains.len();
        let mut report = StepReport::default();

        // 1. free flight: tentative segments
        self.segments.clear();
        self.step_start_x.clear();
        for (i, g) in sys.grains.iter().enumerate() {
            self.segments.push(Segment {
                a: 0.0,
                start: g.kin,
                end: rk4_step(p, &flow.seen_by(i), &g.kin, p.dt),
            });
            self.step_start_x.push(g.kin.x);
        }
        self.versions.clear();
        self.versions.resize(n, 0);
        self.event_counts.clear();
        self.event_counts.resize(n, 0);
        self.resolved_counts.clear();
        self.resolved_counts.resize(n, 0);

        // 2. event search from the start of the step
        self.queue.clear();
        for i in 0..n {
            self.push_bed_candidate(p, i, 0.0);
        }
        self.cells
            .build(p.broad_phase, &self.segments, sys.length, p.diameter);
        let mut nbr = std::mem::take(&mut self.neighbours);
        for i in 0..n {
            self.cells.neighbours(i, n, &mut nbr);
            for &j in &nbr {
                if j as usize > i {
                    self.push_pair_candidate(p, sys.length, i, j as usize, 0.0);
                }
            }
        }
        self.neighbours = nbr;

        // 3. resolution in time order
        while let Some(c) = self.queue.pop() {
            let (i, j) = (c.i as usize, c.j as usize);
            let stale = self.versions[i] != c.version_i
                || (c.kind == Kind::Pair && self.versions[j] != c.version_j);
            if stale {
                continue;
            }
            let cap = p.max_events_per_grain;
            if self.resolved_counts[i] >= cap
                || (c.kind == Kind::Pair && self.resolved_counts[j] >= cap)
            {
                // a grain caught in a runaway loop: its further events in
                // this step are dropped (and the step reported)
                report.cap_hit = true;
                continue;
            }
            self.resolved_counts[i] += 1;
            if c.kind == Kind::Pair {
                self.resolved_counts[j] += 1;
            }
            match c.kind {
                Kind::Bed => {
                    self.resolve_bed_contact(sys, p, flow, rng, obs, i, c.r, c.aux)?;
                    report.bed_contacts += 1;
                    self.event_counts[i] += 1;
                    self.versions[i] += 1;
                    self.search_after_event(p, sys.length, i, None, c.r);
                }
                Kind::Pair if c.aux == 0.0 => {
                    self.resolve_collision(sys, p, flow, obs, i, j, c.r)?;
                    report.collisions += 1;
                    self.event_counts[i] += 1;
                    self.event_counts[j] += 1;
                    self.versions[i] += 1;
                    self.versions[j] += 1;
                    self.search_after_event(p, sys.length, i, Some(j), c.r);
                }
                Kind::Pair => {
                    self.correct_segment_overlap(sys.length, i, j, c.r);
                    report.segment_corrections += 1;
                    self.versions[i] += 1;
                    self.versions[j] += 1;
                    self.search_after_event(p, sys.length, i, Some(j), c.r);
                }
            }
        }
        report.multi = self.event_counts.iter().filter(|&&k| k > 1).count() as u32;

        // 4. end states, periodic wrap, invariants
        sys.step += 1;
        let t = sys.time();
        for (k, g) in sys.grains.iter_mut().enumerate() {
            let end = self.segments[k].end;
            g.xu += end.x - self.step_start_x[k];
            g.kin = Kinematics {
                x: wrap(end.x, sys.length),
                ..end
            };
            check_invariants(g, p, sys.step, t)?;
        }
        obs.state(sys, report.multi).map_err(StepError::Observer)?;
        Ok(report)
    }

    /// Push the first bed contact of grain `i` after step fraction `r0`.
    fn push_bed_candidate(&mut self, p: &Params, i: usize, r0: f64) {
        let seg = &self.segments[i];
        let a = seg.at(r0);
        if let Some((s, xk)) = bed_contact_on_segment(p.rebound, p.diameter, &a, &seg.end) {
            self.queue.push(Candidate {
                r: r0 + s * (1.0 - r0),
                kind: Kind::Bed,
                i: i as u32,
                j: i as u32,
                version_i: self.versions[i],
                version_j: self.versions[i],
                aux: xk,
            });
        }
    }

    /// Push the first contact of grains `i < j` after step fraction `r0`.
    fn push_pair_candidate(&mut self, p: &Params, length: f64, i: usize, j: usize, r0: f64) {
        let (i, j) = (i.min(j), i.max(j));
        let (si, sj) = (&self.segments[i], &self.segments[j]);
        let (ai, aj) = (si.at(r0), sj.at(r0));
        // cheap reject: streamwise gap larger than d plus both displacements
        let reach = p.diameter + (si.end.x - ai.x).abs() + (sj.end.x - aj.x).abs();
        if minimum_image(ai.x - aj.x, length).abs() > reach {
            return;
        }
        if let Some((s, kind)) =
            pair_contact_on_segments(&ai, &si.end, &aj, &sj.end, p.diameter, length)
        {
            self.queue.push(Candidate {
                r: r0 + s * (1.0 - r0),
                kind: Kind::Pair,
                i: i as u32,
                j: j as u32,
                version_i: self.versions[i],
                version_j: self.versions[j],
                aux: match kind {
                    PairContact::Collision => 0.0,
                    PairContact::SegmentOverlap => 1.0,
                },
            });
        }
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
            end: rk4_step(p, &flow.seen_by(i), &k, (1.0 - r) * p.dt),
        };
    }

    #[allow(clippy::too_many_arguments)]
    fn resolve_bed_contact<F: FluidSeen, R: Rng + ?Sized, O: Observer>(
        &mut self,
        sys: &System,
        p: &Params,
        flow: &F,
        rng: &mut R,
        obs: &mut O,
        i: usize,
        r: f64,
        bed_x: f64,
    ) -> Result<(), StepError<O::Error>> {
        let k = self.segments[i].at(r);
        let (rebound, xi): (Rebound, Option<f64>) = match p.rebound {
            ReboundModel::Stochastic => {
                let xi: f64 = rng.random();
                (stochastic_rebound(p, k.u, k.v, xi), Some(xi))
            }
            ReboundModel::Geometric => (geometric_rebound(p, &k, bed_x), None),
        };
        let t = (sys.step as f64 + r) * p.dt;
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
        })
        .map_err(StepError::Observer)?;
        let new = if rebound.continues {
            Kinematics {
                u: rebound.u_out,
                v: rebound.v_out,
                ..k
            }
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
            })
            .map_err(StepError::Observer)?;
            new
        };
        self.restart_segment(p, flow, i, r, new);
        Ok(())
    }

    /// `y = d`, raised until it just touches any grain it would overlap at
    /// step fraction `r`, repeated until free (MODEL.md §7). The result is
    /// the lowest free height at or above `d` whatever order the grains are
    /// visited in (every raise lifts it to the top of an interval that holds
    /// no free height), so only the broad-phase neighbours are visited: a
    /// grain that overlaps grain `i` at `r` is one of them.
    fn pickup_height(&mut self, p: &Params, length: f64, i: usize, x: f64, r: f64) -> f64 {
        let d = p.diameter;
        let mut y = d;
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

    #[allow(clippy::too_many_arguments)]
    fn resolve_collision<F: FluidSeen, O: Observer>(
        &mut self,
        sys: &System,
        p: &Params,
        flow: &F,
        obs: &mut O,
        i: usize,
        j: usize,
        r: f64,
    ) -> Result<(), StepError<O::Error>> {
        let (ki, kj) = (self.segments[i].at(r), self.segments[j].at(r));
        let dx = minimum_image(ki.x - kj.x, sys.length);
        let phi = tangent_angle(dx, ki.y - kj.y);
        let (vi, vj) = collision_response(
            phi,
            p.particle_tangential,
            p.particle_normal,
            Vector2::new(ki.u, ki.v),
            Vector2::new(kj.u, kj.v),
        );
        obs.particle_collision(&ParticleContact {
            t: (sys.step as f64 + r) * p.dt,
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

/// Finite state, centre above the crest level `d/2` (MODEL.md §1).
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
    if g.kin.y < 0.5 * p.diameter {
        return Err(fail(format!(
            "centre at y = {} m, below the crest level d/2 = {} m",
            g.kin.y,
            0.5 * p.diameter
        )));
    }
    Ok(())
}
