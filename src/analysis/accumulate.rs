//! Streaming per-bin accumulators (MODEL.md §11): counts and sums of `u`,
//! `u²`, `v`, `v²` per height bin, and the same per averaging window.
//!
//! Everything here is a sum, so accumulators of several logs (or windows)
//! merge by adding, and the memory is fixed by the number of bins.

use crate::analysis::spill::{Rec, Spill};

/// Height bins `[lo + i·w, lo + (i+1)·w)`, `i = 0..n`, in units of `d`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bins {
    /// Lower edge of the range.
    pub lo: f64,
    /// Bin width.
    pub width: f64,
    /// Number of bins.
    pub n: usize,
    inv_width: f64,
}

impl Bins {
    /// Bins of `width` from `lo` to `hi`; `hi − lo` must be a whole number of
    /// widths (within 1e-9 relative).
    pub fn new(lo: f64, hi: f64, width: f64) -> Result<Bins, String> {
        if !(lo.is_finite() && hi.is_finite() && width.is_finite()) {
            return Err("bin range and width must be finite".into());
        }
        if width <= 0.0 {
            return Err(format!("bin width must be positive, got {width}"));
        }
        if hi <= lo {
            return Err(format!("range {lo}:{hi} is empty"));
        }
        let k = (hi - lo) / width;
        let n = k.round();
        if (k - n).abs() > 1e-9 * k.max(1.0) || n < 1.0 {
            return Err(format!(
                "range {lo}:{hi} is not a whole number of bins of width {width} ({k} bins)"
            ));
        }
        if n > 1e6 {
            return Err(format!("{n} bins are too many (at most 1e6)"));
        }
        Ok(Bins {
            lo,
            width,
            n: n as usize,
            inv_width: 1.0 / width,
        })
    }

    /// Upper edge of the range.
    pub fn hi(&self) -> f64 {
        self.lo + self.n as f64 * self.width
    }
    /// Lower edge of bin `i`.
    pub fn edge(&self, i: usize) -> f64 {
        self.lo + i as f64 * self.width
    }
    /// Centre of bin `i`.
    pub fn centre(&self, i: usize) -> f64 {
        self.lo + (i as f64 + 0.5) * self.width
    }

    /// Where `h` falls: `Ok(i)` inside, `Err(false)` below, `Err(true)` above
    /// (a NaN counts as above).
    #[inline]
    pub fn locate(&self, h: f64) -> Result<usize, bool> {
        let f = ((h - self.lo) * self.inv_width).floor();
        if f >= 0.0 && f < self.n as f64 {
            Ok(f as usize)
        } else {
            // NaN counts as above.
            Err(f >= 0.0 || f.is_nan())
        }
    }
}

/// Counts and velocity sums per height bin.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    /// The bins.
    pub bins: Bins,
    /// Samples per bin.
    pub count: Vec<u64>,
    /// Σu per bin, m/s.
    pub su: Vec<f64>,
    /// Σu² per bin.
    pub suu: Vec<f64>,
    /// Σv per bin, m/s.
    pub sv: Vec<f64>,
    /// Σv² per bin.
    pub svv: Vec<f64>,
    /// Samples below the range.
    pub below: u64,
    /// Samples above the range.
    pub above: u64,
    /// All samples (inside and outside the range).
    pub total: u64,
    /// Σu over all samples.
    pub sum_u: f64,
    /// Σu² over all samples.
    pub sum_uu: f64,
    /// Σv over all samples.
    pub sum_v: f64,
    /// Σ height over all samples (in d, shifted origin).
    pub sum_h: f64,
    /// Largest height of any sample (in d, shifted origin).
    pub max_h: f64,
}

impl Profile {
    /// An empty profile on `bins`.
    pub fn new(bins: Bins) -> Profile {
        Profile {
            bins,
            count: vec![0; bins.n],
            su: vec![0.0; bins.n],
            suu: vec![0.0; bins.n],
            sv: vec![0.0; bins.n],
            svv: vec![0.0; bins.n],
            below: 0,
            above: 0,
            total: 0,
            sum_u: 0.0,
            sum_uu: 0.0,
            sum_v: 0.0,
            sum_h: 0.0,
            max_h: f64::NEG_INFINITY,
        }
    }

    /// Adds one sample at height `h` (in d) with velocity `(u, v)`; returns
    /// its bin (as [`Bins::locate`]).
    #[inline]
    pub fn add(&mut self, h: f64, u: f64, v: f64) -> Result<usize, bool> {
        self.total += 1;
        self.sum_u += u;
        self.sum_uu += u * u;
        self.sum_v += v;
        self.sum_h += h;
        if h > self.max_h {
            self.max_h = h;
        }
        let at = self.bins.locate(h);
        match at {
            Ok(i) => {
                self.count[i] += 1;
                self.su[i] += u;
                self.suu[i] += u * u;
                self.sv[i] += v;
                self.svv[i] += v * v;
            }
            Err(false) => self.below += 1,
            Err(true) => self.above += 1,
        }
        at
    }

    /// Adds another profile on the same bins.
    pub fn merge(&mut self, o: &Profile) {
        assert_eq!(self.bins, o.bins, "profiles on different bins");
        for i in 0..self.bins.n {
            self.count[i] += o.count[i];
            self.su[i] += o.su[i];
            self.suu[i] += o.suu[i];
            self.sv[i] += o.sv[i];
            self.svv[i] += o.svv[i];
        }
        self.below += o.below;
        self.above += o.above;
        self.total += o.total;
        self.sum_u += o.sum_u;
        self.sum_uu += o.sum_uu;
        self.sum_v += o.sum_v;
        self.sum_h += o.sum_h;
        self.max_h = self.max_h.max(o.max_h);
    }

    /// Existence probability of bin `i`: samples in it / all samples / width (per d).
    pub fn p(&self, i: usize) -> f64 {
        if self.total == 0 {
            return f64::NAN;
        }
        self.count[i] as f64 / self.total as f64 / self.bins.width
    }
    /// Fraction of samples outside the range.
    pub fn outside_fraction(&self) -> f64 {
        if self.total == 0 {
            return f64::NAN;
        }
        (self.below + self.above) as f64 / self.total as f64
    }
    /// Mean `u` in bin `i` (NaN when empty).
    pub fn mean_u(&self, i: usize) -> f64 {
        mean(self.su[i], self.count[i])
    }
    /// Mean `v` in bin `i`.
    pub fn mean_v(&self, i: usize) -> f64 {
        mean(self.sv[i], self.count[i])
    }
    /// Standard deviation of `u` in bin `i` (population, ddof = 0).
    pub fn std_u(&self, i: usize) -> f64 {
        std(self.su[i], self.suu[i], self.count[i])
    }
    /// Standard deviation of `v` in bin `i` (population, ddof = 0).
    pub fn std_v(&self, i: usize) -> f64 {
        std(self.sv[i], self.svv[i], self.count[i])
    }
    /// Mean `u` over all samples.
    pub fn mean_u_all(&self) -> f64 {
        mean(self.sum_u, self.total)
    }

    /// `u` at height `h` by linear interpolation of the bin means between
    /// the centres of the two bins around `h`; `None` when `h` is outside the
    /// centres' range or either bin is empty.
    pub fn u_at(&self, h: f64) -> Option<f64> {
        let b = &self.bins;
        if b.n == 0 {
            return None;
        }
        let f = (h - b.lo) / b.width - 0.5;
        if f < 0.0 || f > (b.n - 1) as f64 {
            return None;
        }
        let i = (f.floor() as usize).min(b.n.saturating_sub(2));
        if b.n == 1 {
            return (self.count[0] > 0).then(|| self.mean_u(0));
        }
        let w = f - i as f64;
        let (a, c) = (self.mean_u(i), self.mean_u(i + 1));
        if w == 0.0 && self.count[i] > 0 {
            return Some(a);
        }
        if w == 1.0 && self.count[i + 1] > 0 {
            return Some(c);
        }
        if self.count[i] == 0 || self.count[i + 1] == 0 {
            return None;
        }
        Some(a + w * (c - a))
    }
}

/// `s / n`, NaN when `n = 0`.
pub fn mean(s: f64, n: u64) -> f64 {
    if n == 0 {
        f64::NAN
    } else {
        s / n as f64
    }
}

/// Population standard deviation from sums, NaN when `n = 0`.
pub fn std(s: f64, ss: f64, n: u64) -> f64 {
    if n == 0 {
        return f64::NAN;
    }
    let m = s / n as f64;
    (ss / n as f64 - m * m).max(0.0).sqrt()
}

/// A window's accumulator: counts and Σu per bin.
#[derive(Debug, Clone, PartialEq)]
pub struct WindowAcc {
    /// Window index from the start of the analysed interval.
    pub index: u64,
    /// Steps in the window.
    pub steps: u64,
    /// Samples per bin.
    pub count: Vec<u64>,
    /// Σu per bin.
    pub su: Vec<f64>,
    /// All samples.
    pub total: u64,
    /// Σu over all samples.
    pub sum_u: f64,
}

/// The scalars of one closed window (kept in memory, 48 bytes a window).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowRow {
    /// Window index from the start of the analysed interval.
    pub index: u64,
    /// Steps in the window.
    pub steps: u64,
    /// All samples.
    pub total: u64,
    /// Σu over all samples.
    pub sum_u: f64,
    /// L1 distance of its `p` to the previous window's, when both are
    /// complete and consecutive.
    pub l1_to_previous: Option<f64>,
}

/// Per-window accumulators of `T_a`, in time order. Only the open window and
/// the previous one are held as bins; a closed window keeps its scalars
/// (`WindowRow`) in memory and its per-bin counts and Σu in a `Spill`
/// store (one record of `n × 16` bytes per window, read back by
/// [`Windows::for_each_bins`]), so memory stays flat in the log's length.
#[derive(Debug, Clone, PartialEq)]
pub struct Windows {
    /// Bins (the same as the stage's profile).
    pub bins: Bins,
    /// Steps per window.
    pub steps_per_window: u64,
    /// The closed windows (all of them after [`Windows::finish`]).
    pub rows: Vec<WindowRow>,
    bin_store: Spill,
    open: Option<WindowAcc>,
    prev: Option<WindowAcc>,
}

impl Windows {
    /// An empty series.
    pub fn new(bins: Bins, steps_per_window: u64) -> Windows {
        Windows {
            bins,
            steps_per_window,
            rows: Vec::new(),
            bin_store: Spill::new(),
            open: None,
            prev: None,
        }
    }

    /// Starts the step with index `k` counted from the first analysed step,
    /// returning the window to add its samples to.
    #[inline]
    pub fn step(&mut self, k: u64) -> &mut WindowAcc {
        let w = k / self.steps_per_window;
        if self.open.as_ref().map(|x| x.index) != Some(w) {
            let spare = self.close();
            let mut acc = spare.unwrap_or_else(|| WindowAcc {
                index: 0,
                steps: 0,
                count: vec![0; self.bins.n],
                su: vec![0.0; self.bins.n],
                total: 0,
                sum_u: 0.0,
            });
            acc.index = w;
            acc.steps = 0;
            acc.count.fill(0);
            acc.su.fill(0.0);
            acc.total = 0;
            acc.sum_u = 0.0;
            self.open = Some(acc);
        }
        let last = self.open.as_mut().expect("window just opened");
        last.steps += 1;
        last
    }

    /// Closes the open window (its row, its bins to the store); it becomes
    /// the previous window, and the one before is returned for reuse.
    fn close(&mut self) -> Option<WindowAcc> {
        let x = self.open.take()?;
        let spw = self.steps_per_window;
        let l1 = match &self.prev {
            Some(p) if x.steps == spw && p.steps == spw && p.index + 1 == x.index => {
                Some(l1_distance(&p.count, p.total, &x.count, x.total))
            }
            _ => None,
        };
        self.rows.push(WindowRow {
            index: x.index,
            steps: x.steps,
            total: x.total,
            sum_u: x.sum_u,
            l1_to_previous: l1,
        });
        let mut rec = Vec::with_capacity(16 * self.bins.n);
        for (c, s) in x.count.iter().zip(&x.su) {
            rec.extend_from_slice(&c.to_le_bytes());
            rec.extend_from_slice(&s.to_le_bytes());
        }
        self.bin_store.push(&rec);
        self.prev.replace(x)
    }

    /// Closes the last window; call once at the end of the replay.
    pub fn finish(&mut self) -> Result<(), String> {
        self.close();
        self.prev = None;
        self.bin_store.check()
    }

    /// Calls `f(row, counts, Σu)` for every closed window, in order.
    pub fn for_each_bins(
        &self,
        mut f: impl FnMut(&WindowRow, &[u64], &[f64]) -> Result<(), String>,
    ) -> Result<(), String> {
        let n = self.bins.n;
        let mut count = vec![0u64; n];
        let mut su = vec![0.0f64; n];
        let mut k = 0usize;
        self.bin_store.for_each_block(16 * n, |b| {
            for r in b.chunks_exact(16 * n) {
                let mut c = Rec::new(r);
                for (ci, si) in count.iter_mut().zip(su.iter_mut()) {
                    *ci = c.u64();
                    *si = c.f64();
                }
                let row = self
                    .rows
                    .get(k)
                    .ok_or_else(|| "window store longer than its rows".to_string())?;
                f(row, &count, &su)?;
                k += 1;
            }
            Ok(())
        })
    }

    /// Closed windows that are complete.
    pub fn complete(&self) -> usize {
        self.rows
            .iter()
            .filter(|x| x.steps == self.steps_per_window)
            .count()
    }
}

impl WindowAcc {
    /// Adds a sample.
    #[inline]
    pub fn add(&mut self, bins: &Bins, h: f64, u: f64) {
        self.total += 1;
        self.sum_u += u;
        if let Ok(i) = bins.locate(h) {
            self.count[i] += 1;
            self.su[i] += u;
        }
    }

    /// Adds a sample already located by [`Profile::add`].
    #[inline]
    pub fn add_at(&mut self, at: Result<usize, bool>, u: f64) {
        self.total += 1;
        self.sum_u += u;
        if let Ok(i) = at {
            self.count[i] += 1;
            self.su[i] += u;
        }
    }

    /// Existence probability of bin `i` within the window.
    pub fn p(&self, bins: &Bins, i: usize) -> f64 {
        if self.total == 0 {
            return f64::NAN;
        }
        self.count[i] as f64 / self.total as f64 / bins.width
    }
}

/// L1 distance `Σ |p_a − p_b|·Δ` of two probability profiles given as counts
/// (0 for identical, 2 for disjoint).
pub fn l1_distance(a: &[u64], ta: u64, b: &[u64], tb: u64) -> f64 {
    if ta == 0 || tb == 0 {
        return f64::NAN;
    }
    a.iter()
        .zip(b)
        .map(|(&x, &y)| (x as f64 / ta as f64 - y as f64 / tb as f64).abs())
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_locate_edges() {
        let b = Bins::new(0.0, 12.0, 0.25).unwrap();
        assert_eq!(b.n, 48);
        assert_eq!(b.locate(0.0), Ok(0));
        assert_eq!(b.locate(0.2499), Ok(0));
        assert_eq!(b.locate(0.25), Ok(1));
        assert_eq!(b.locate(11.99), Ok(47));
        assert_eq!(b.locate(12.0), Err(true));
        assert_eq!(b.locate(-0.01), Err(false));
        assert_eq!(b.locate(f64::NAN), Err(true));
        assert!(Bins::new(0.0, 12.0, 0.7).is_err());
        assert!(Bins::new(0.0, 12.0, 0.0).is_err());
        assert!(Bins::new(1.0, 1.0, 0.1).is_err());
        assert!(Bins::new(0.0, 1.0, 0.1).is_ok());
    }

    #[test]
    fn profile_interpolates_between_centres() {
        let b = Bins::new(0.0, 3.0, 1.0).unwrap();
        let mut p = Profile::new(b);
        assert_eq!(p.add(0.5, 1.0, 0.0), Ok(0));
        assert_eq!(p.add(1.5, 3.0, 0.0), Ok(1));
        assert_eq!(p.add(1.5, 5.0, 0.0), Ok(1));
        assert_eq!(p.mean_u(1), 4.0);
        assert_eq!(p.u_at(1.0), Some(2.5));
        assert_eq!(p.u_at(0.5), Some(1.0));
        assert_eq!(p.u_at(1.5), Some(4.0));
        assert_eq!(p.u_at(2.0), None); // bin 2 empty
        assert_eq!(p.u_at(0.2), None); // below the first centre
        assert_eq!(p.std_u(1), 1.0);
    }

    #[test]
    fn windows_split_by_steps() {
        let b = Bins::new(0.0, 2.0, 1.0).unwrap();
        let mut w = Windows::new(b, 3);
        for k in 0..7 {
            w.step(k).add(&b, if k < 3 { 0.5 } else { 1.5 }, 1.0);
        }
        w.finish().unwrap();
        assert_eq!(w.rows.len(), 3);
        assert_eq!(
            w.rows.iter().map(|x| x.steps).collect::<Vec<_>>(),
            [3, 3, 1]
        );
        assert_eq!(w.complete(), 2);
        assert_eq!(
            w.rows.iter().map(|x| x.l1_to_previous).collect::<Vec<_>>(),
            [None, Some(2.0), None]
        );
        let mut seen = Vec::new();
        w.for_each_bins(|r, c, s| {
            seen.push((r.index, c.to_vec(), s.to_vec()));
            Ok(())
        })
        .unwrap();
        assert_eq!(
            seen,
            [
                (0, vec![3, 0], vec![3.0, 0.0]),
                (1, vec![0, 3], vec![0.0, 3.0]),
                (2, vec![0, 1], vec![0.0, 1.0])
            ]
        );
        assert_eq!(l1_distance(&[1, 0], 1, &[0, 1], 1), 2.0);
        assert_eq!(l1_distance(&[2, 2], 4, &[1, 1], 2), 0.0);
    }
}
