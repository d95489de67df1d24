//! Saltations (MODEL.md §11): for each particle, from one bed contact to its
//! next. The first, partial saltation of each particle (before its first
//! analysed contact) is not counted, nor the last one still open when the log
//! ends. A contact that ends in a stop ends its saltation (flagged
//! `ended_in_stop`); the particle is picked up at that contact, so the next
//! saltation starts there.
//!
//! - length: `xu` at the end contact minus `xu` at the start contact;
//! - height: the highest centre `y` over the end-of-step samples inside the
//!   saltation and its event points (its two bed contacts and any particle
//!   collisions), minus `d`;
//! - duration: end contact `t` minus start contact `t`.
//!
//! Events of a step come before the step's state in the log, so an
//! end-of-step sample always belongs to the saltation opened by the last
//! contact before it.

use std::collections::HashMap;

use crate::analysis::spill::{Rec, Spill};

/// Bytes of one saltation record in a [`Saltations`] store.
const REC: usize = 48;

/// Below this many values, statistics collect them and sort (as always);
/// above, the median is found by an exact radix selection over the store.
const SORT_LIMIT: u64 = 1 << 16;

/// Complete saltations of one stage (one or several logs, in order), kept as
/// compact fixed-size records in `Spill` stores: memory does not grow with
/// the number of saltations. Statistics are exact (the median by an exact
/// selection, [`Saltations::mean_median_max`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Saltations {
    segments: Vec<Spill>,
    len: u64,
    ended_in_stop: u64,
}

impl Saltations {
    /// An empty store.
    pub fn new() -> Saltations {
        Saltations::default()
    }
    /// Saltations stored.
    pub fn len(&self) -> usize {
        self.len as usize
    }
    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// Saltations that ended in a stop.
    pub fn ended_in_stop(&self) -> usize {
        self.ended_in_stop as usize
    }
    /// Appends one.
    pub fn push(&mut self, s: &Saltation) {
        if self.segments.is_empty() {
            self.segments.push(Spill::new());
        }
        let mut r = [0u8; REC];
        r[0..4].copy_from_slice(&s.particle.to_le_bytes());
        r[4..8].copy_from_slice(&s.collisions.to_le_bytes());
        r[8..16].copy_from_slice(&s.t_start.to_le_bytes());
        r[16..24].copy_from_slice(&s.t_end.to_le_bytes());
        r[24..32].copy_from_slice(&s.length.to_le_bytes());
        r[32..40].copy_from_slice(&s.height.to_le_bytes());
        r[40] = s.ended_in_stop as u8 | (s.started_after_stop as u8) << 1;
        r[41] = s.class;
        self.segments.last_mut().expect("a segment").push(&r);
        self.len += 1;
        self.ended_in_stop += s.ended_in_stop as u64;
    }
    /// Appends the saltations of another store (shared, not copied).
    pub fn extend(&mut self, o: &Saltations) {
        self.segments.extend(o.segments.iter().cloned());
        self.len += o.len;
        self.ended_in_stop += o.ended_in_stop;
    }
    /// The first write error of the temporary store, if any.
    pub fn check(&self) -> Result<(), String> {
        self.segments.iter().try_for_each(Spill::check)
    }
    /// Calls `f` on every saltation, in order.
    pub fn try_for_each(
        &self,
        mut f: impl FnMut(&Saltation) -> Result<(), String>,
    ) -> Result<(), String> {
        for seg in &self.segments {
            seg.for_each_block(REC, |b| {
                for r in b.chunks_exact(REC) {
                    let mut c = Rec::new(r);
                    let particle = c.u32();
                    let collisions = c.u32();
                    let (t_start, t_end, length, height) = (c.f64(), c.f64(), c.f64(), c.f64());
                    let flags = c.u8();
                    let class = c.u8();
                    f(&Saltation {
                        particle,
                        t_start,
                        t_end,
                        length,
                        height,
                        ended_in_stop: flags & 1 != 0,
                        started_after_stop: flags & 2 != 0,
                        collisions,
                        class,
                    })?;
                }
                Ok(())
            })?;
        }
        Ok(())
    }
    /// Calls `f` on every saltation (a read error of the temporary file
    /// panics; [`Saltations::try_for_each`] reports it instead).
    pub fn for_each(&self, mut f: impl FnMut(&Saltation)) {
        self.try_for_each(|s| {
            f(s);
            Ok(())
        })
        .expect("reading the saltation store")
    }
    /// All saltations in memory (for tests and small stores).
    pub fn to_vec(&self) -> Vec<Saltation> {
        let mut v = Vec::with_capacity(self.len());
        self.for_each(|s| v.push(s.clone()));
        v
    }
    /// Mean, median and maximum of `f` over the saltations (NaN when none),
    /// as `mean_median_max` of all the values. Up to `SORT_LIMIT` values
    /// are collected and sorted; above, the mean is summed in file order and
    /// the median selected exactly, 16 bits of its `total_cmp` key per pass
    /// over the store (8 passes), in fixed memory.
    pub fn mean_median_max(&self, f: impl Fn(&Saltation) -> f64) -> (f64, f64, f64) {
        if self.len <= SORT_LIMIT {
            let mut v = Vec::with_capacity(self.len());
            self.for_each(|s| v.push(f(s)));
            return mean_median_max(&mut v);
        }
        let (mut sum, mut max) = (0.0, f64::NEG_INFINITY);
        let mut first = true;
        self.for_each(|s| {
            let x = f(s);
            sum += x;
            if first || x.total_cmp(&max).is_gt() {
                max = x;
                first = false;
            }
        });
        let n = self.len;
        let ranks = [(n - 1) / 2, n / 2];
        let v = select_ranks(&ranks, |g: &mut dyn FnMut(f64)| self.for_each(|s| g(f(s))));
        (sum / n as f64, 0.5 * (v[0] + v[1]), max)
    }
}

/// `total_cmp` order as an unsigned key.
fn order_key(x: f64) -> u64 {
    let b = x.to_bits();
    if b >> 63 == 1 {
        !b
    } else {
        b | 1 << 63
    }
}

fn from_order_key(k: u64) -> f64 {
    f64::from_bits(if k >> 63 == 1 { k & !(1 << 63) } else { !k })
}

/// The values of ranks `ranks` (0-based, in `total_cmp` order) of the values
/// that `each` produces, exactly, by a radix selection: four passes of 16 bits
/// of the order key, all ranks in the same passes.
pub fn select_ranks(ranks: &[u64], each: impl Fn(&mut dyn FnMut(f64))) -> Vec<f64> {
    let mut prefix = vec![0u64; ranks.len()];
    let mut k: Vec<u64> = ranks.to_vec();
    let mut hist = vec![vec![0u64; 1 << 16]; ranks.len()];
    for pass in 0..4u32 {
        let shift = 48 - 16 * pass;
        let high = if pass == 0 { 0 } else { !0u64 << (shift + 16) };
        for h in hist.iter_mut() {
            h.fill(0);
        }
        each(&mut |x| {
            let key = order_key(x);
            for (h, &p) in hist.iter_mut().zip(&prefix) {
                if key & high == p {
                    h[((key >> shift) & 0xFFFF) as usize] += 1;
                }
            }
        });
        for ((h, p), k) in hist.iter().zip(prefix.iter_mut()).zip(k.iter_mut()) {
            let mut below = 0u64;
            for (b, &c) in h.iter().enumerate() {
                if *k < below + c {
                    *k -= below;
                    *p |= (b as u64) << shift;
                    break;
                }
                below += c;
            }
        }
    }
    prefix.into_iter().map(from_order_key).collect()
}

/// One complete saltation.
#[derive(Debug, Clone, PartialEq)]
pub struct Saltation {
    /// Particle id.
    pub particle: u32,
    /// Start contact time, s.
    pub t_start: f64,
    /// End contact time, s.
    pub t_end: f64,
    /// Length in units of d.
    pub length: f64,
    /// Height (highest centre minus d) in units of d.
    pub height: f64,
    /// Whether the end contact was a stop.
    pub ended_in_stop: bool,
    /// Whether the saltation started from a stop (a pick-up).
    pub started_after_stop: bool,
    /// Particle collisions during the saltation.
    pub collisions: u32,
    /// The grain's size class (MODEL.md §18; 0 with one class).
    pub class: u8,
}

impl Saltation {
    /// Duration, s.
    pub fn duration(&self) -> f64 {
        self.t_end - self.t_start
    }
}

#[derive(Debug, Clone)]
struct Open {
    t0: f64,
    xu0: f64,
    max_y: f64,
    after_stop: bool,
    collisions: u32,
    class: u8,
}

/// Ids below this are kept in a vector (fast path of the per-sample update).
const DENSE_IDS: u32 = 4096;

/// Per-particle saltation tracker.
#[derive(Debug, Clone)]
pub struct SaltationTracker {
    d: f64,
    /// The centre height the saltation height is measured from, in d
    /// (1 with one class: §11's `max y − d`).
    datum: f64,
    dense: Vec<Option<Open>>,
    sparse: HashMap<u32, Open>,
    n_open: usize,
    /// Complete saltations, in the order they ended.
    pub done: Saltations,
}

impl SaltationTracker {
    /// A tracker for grains of diameter `d` (m).
    pub fn new(d: f64) -> SaltationTracker {
        SaltationTracker {
            d,
            datum: 1.0,
            dense: Vec::new(),
            sparse: HashMap::new(),
            n_open: 0,
            done: Saltations::new(),
        }
    }

    /// Heights measured from the centre height `datum` (m) instead of `d`:
    /// `(max y − datum)/d` (MODEL.md §18d: the grains of one class of a
    /// mixture, `datum = (d_i + d_m')/2`, `d = d_i`).
    pub fn with_datum(mut self, datum: f64) -> SaltationTracker {
        self.datum = datum / self.d;
        self
    }

    #[inline]
    fn get_mut(&mut self, id: u32) -> Option<&mut Open> {
        if id < DENSE_IDS {
            self.dense.get_mut(id as usize).and_then(Option::as_mut)
        } else {
            self.sparse.get_mut(&id)
        }
    }

    fn insert(&mut self, id: u32, o: Open) -> Option<Open> {
        let old = if id < DENSE_IDS {
            let i = id as usize;
            if self.dense.len() <= i {
                self.dense.resize(i + 1, None);
            }
            self.dense[i].replace(o)
        } else {
            self.sparse.insert(id, o)
        };
        if old.is_none() {
            self.n_open += 1;
        }
        old
    }

    /// A bed contact of particle `id` (of size class `class`, 0 with one
    /// class) at time `t`, centre `(xu, y)`.
    pub fn bed_contact(&mut self, id: u32, t: f64, xu: f64, y: f64, stopped: bool, class: u8) {
        let (d, datum) = (self.d, self.datum);
        let new = Open {
            t0: t,
            xu0: xu,
            max_y: y,
            after_stop: stopped,
            collisions: 0,
            class,
        };
        if let Some(o) = self.insert(id, new) {
            let max_y = o.max_y.max(y);
            self.done.push(&Saltation {
                particle: id,
                t_start: o.t0,
                t_end: t,
                length: (xu - o.xu0) / d,
                height: max_y / d - datum,
                ended_in_stop: stopped,
                started_after_stop: o.after_stop,
                collisions: o.collisions,
                class: o.class,
            });
        }
    }

    /// A saltation starts without a bed contact: a grain entrained from the
    /// bed (MODEL.md §15–§16) starts one at its pick-up, as a §7 pick-up
    /// does (flagged `started_after_stop`: it starts from rest).
    pub fn start(&mut self, id: u32, t: f64, xu: f64, y: f64, class: u8) {
        self.insert(
            id,
            Open {
                t0: t,
                xu0: xu,
                max_y: y,
                after_stop: true,
                collisions: 0,
                class,
            },
        );
    }

    /// A deposited grain (MODEL.md §15): the saltation its stop opened is
    /// dropped (the grain has left the flow).
    pub fn end(&mut self, id: u32) {
        let old = if id < DENSE_IDS {
            self.dense.get_mut(id as usize).and_then(Option::take)
        } else {
            self.sparse.remove(&id)
        };
        if old.is_some() {
            self.n_open -= 1;
        }
    }

    /// A particle collision point of particle `id` at height `y`.
    pub fn collision(&mut self, id: u32, y: f64) {
        if let Some(o) = self.get_mut(id) {
            o.max_y = o.max_y.max(y);
            o.collisions += 1;
        }
    }

    /// An end-of-step sample of particle `id` at height `y`.
    #[inline]
    pub fn sample(&mut self, id: u32, y: f64) {
        if let Some(o) = self.get_mut(id) {
            if y > o.max_y {
                o.max_y = y;
            }
        }
    }

    /// Whether any particle has an open saltation (cheap check for the hot loop).
    pub fn any_open(&self) -> bool {
        self.n_open > 0
    }
}

/// Mean, median and maximum of a list (NaN for an empty one).
pub fn mean_median_max(v: &mut [f64]) -> (f64, f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let mean = v.iter().sum::<f64>() / n as f64;
    let median = if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    };
    (mean, median, v[n - 1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contact_to_contact() {
        let d = 0.004;
        let mut s = SaltationTracker::new(d);
        s.sample(1, 0.01); // before any contact: partial, ignored
        s.bed_contact(1, 1.0, 0.0, 0.9 * d, false, 0);
        s.sample(1, 2.0 * d);
        s.collision(1, 3.0 * d);
        s.sample(1, 2.5 * d);
        s.bed_contact(1, 1.5, 10.0 * d, 0.95 * d, true, 0);
        s.bed_contact(1, 1.7, 12.0 * d, 0.9 * d, false, 0);
        assert_eq!(s.done.len(), 2);
        let done = s.done.to_vec();
        let a = &done[0];
        assert!((a.length - 10.0).abs() < 1e-12);
        assert!((a.height - 2.0).abs() < 1e-12);
        assert_eq!(a.collisions, 1);
        assert!(a.ended_in_stop);
        assert!((a.duration() - 0.5).abs() < 1e-12);
        let b = &done[1];
        assert!(b.started_after_stop);
        assert!((b.height - (-0.05)).abs() < 1e-12);
    }

    #[test]
    fn large_ids_take_the_sparse_path() {
        let d = 0.004;
        let mut s = SaltationTracker::new(d);
        for id in [3u32, 5_000_000] {
            s.bed_contact(id, 1.0, 0.0, 0.9 * d, false, 0);
            s.sample(id, 3.0 * d);
            s.bed_contact(id, 1.2, 4.0 * d, 0.9 * d, false, 0);
        }
        assert!(s.any_open());
        assert_eq!(s.done.len(), 2);
        let done = s.done.to_vec();
        assert_eq!(done[0].height, done[1].height);
        assert!((done[1].height - 2.0).abs() < 1e-12);
        assert_eq!(done[1].particle, 5_000_000);
    }

    #[test]
    fn median_of_even_and_odd() {
        assert_eq!(mean_median_max(&mut [3.0, 1.0, 2.0]), (2.0, 2.0, 3.0));
        assert_eq!(mean_median_max(&mut [4.0, 1.0, 2.0, 3.0]), (2.5, 2.5, 4.0));
        assert!(mean_median_max(&mut []).0.is_nan());
    }

    #[test]
    fn radix_selection_is_exact() {
        let mut x = 12345u64;
        let mut v: Vec<f64> = (0..5001)
            .map(|i| {
                x = x
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let r = (x >> 11) as f64 / (1u64 << 53) as f64;
                if i % 7 == 0 {
                    -r * 3.0
                } else if i % 11 == 0 {
                    2.5
                } else {
                    r * 40.0
                }
            })
            .collect();
        let ranks = [0u64, 1, 2500, 2501, 5000];
        let got = select_ranks(&ranks, |g: &mut dyn FnMut(f64)| {
            v.iter().for_each(|&y| g(y))
        });
        v.sort_by(f64::total_cmp);
        for (r, g) in ranks.iter().zip(got) {
            assert_eq!(g.to_bits(), v[*r as usize].to_bits(), "rank {r}");
        }
    }

    #[test]
    fn store_statistics_match_sorting_above_the_sort_limit() {
        let n = SORT_LIMIT as usize + 1001;
        let mut st = Saltations::new();
        let mut vals = Vec::with_capacity(n);
        for i in 0..n {
            let h = ((i * 7919) % 10007) as f64 * 0.001 - 1.0;
            vals.push(h);
            st.push(&Saltation {
                particle: i as u32,
                t_start: 0.0,
                t_end: 1.0,
                length: 1.0,
                height: h,
                ended_in_stop: i % 3 == 0,
                started_after_stop: false,
                collisions: 0,
                class: (i % 5) as u8,
            });
        }
        assert_eq!(st.len(), n);
        assert_eq!(st.ended_in_stop(), n.div_ceil(3));
        let (m, med, max) = st.mean_median_max(|s| s.height);
        let (m0, med0, max0) = mean_median_max(&mut vals);
        assert_eq!((med, max), (med0, max0));
        assert!((m - m0).abs() < 1e-9);
    }
}
