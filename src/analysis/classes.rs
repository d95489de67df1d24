//! The MPT stage of a graded log per size class (MODEL.md §18d): the
//! time-mean count `⟨N_i⟩` and transport rate `q_i` of each class after
//! `--skip`, and from them, with [`super::graded`]'s functions, the shares,
//! the fractional rates `W_i*` against Wilcock & Crowe's and the
//! equal-mobility ratio, at the nominal `u*` and (coupled logs) at
//! `sqrt(τ_w/ρ)` from the column's mean wall stress.
//!
//! Only a log with a `bedload.grains` record (more than one class) has
//! them; with one class nothing here is made and every output is the
//! one-class analysis's.

use serde::Serialize;

use crate::analysis::accumulate::{Bins, Profile};
use crate::analysis::exchange::{class_summary, ClassExchangeSummary};
use crate::analysis::graded::{fractional_transport, FractionalTransport, Material, RealisedSizes};
use crate::analysis::replay::StageResult;
use crate::analysis::saltation::Saltation;
use crate::log::messages::State;

/// The per-class sums of a graded MPT stage.
#[derive(Debug, Clone, PartialEq)]
pub struct GradedStage {
    /// The row's realised sizes (`bedload.grains`).
    pub sizes: RealisedSizes,
    /// `ρ`, `s`, `g` of the logged config.
    pub material: Material,
    /// Samples of each class (grain × analysed state).
    pub samples: Vec<u64>,
    /// `Σ u` over each class's samples, m/s.
    pub sum_u: Vec<f64>,
    /// `bedload.end`'s counters of MODEL.md §18b (set after the replay).
    pub counters: GradedCounters,
    /// Bed contacts of each class (the events' `class`).
    pub impacts: Vec<u64>,
    /// Of them, stops.
    pub stops: Vec<u64>,
    /// Particle collisions per pair of classes `(i, j)`, `i ≤ j`, at
    /// `i·n + j` (`n` classes).
    pub pairs: Vec<u64>,
    /// Each class's samples by height bin (heights in the log's `d`, the
    /// stage's bins and origin): `p(y)` and `u(y)` per class.
    pub profiles: Vec<Profile>,
}

/// `bedload.end`'s counters of a graded run (MODEL.md §18b), each `None`
/// when the log lacks it (a run cut short, an older log).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct GradedCounters {
    /// Stochastic rebounds on a hidden arc.
    pub rebound_hidden_arc: Option<u64>,
    /// Bed contacts made from inside the envelope, all classes.
    pub contacts_inside_envelope: Option<u64>,
    /// The same per class, in class order.
    pub contacts_inside_envelope_by_class: Option<Vec<u64>>,
    /// Pairs of grains overlapping at a step's end, summed over the steps.
    pub overlap_pairs: Option<u64>,
}

impl GradedCounters {
    /// The counters of a `bedload.end` record.
    pub fn of_end(e: &crate::log::metadata::EndFields) -> GradedCounters {
        let by = e.contacts_inside_envelope.as_ref().map(|c| c.0.clone());
        GradedCounters {
            rebound_hidden_arc: e.rebound_hidden_arc,
            contacts_inside_envelope: by.as_ref().map(|v| v.iter().sum()),
            contacts_inside_envelope_by_class: by,
            overlap_pairs: e.overlap_pairs,
        }
    }

    /// Adds another log's counters (`None` unless both have one).
    pub fn merge(&mut self, o: &GradedCounters) {
        let add = |a: Option<u64>, b: Option<u64>| a.zip(b).map(|(a, b)| a + b);
        self.rebound_hidden_arc = add(self.rebound_hidden_arc, o.rebound_hidden_arc);
        self.contacts_inside_envelope =
            add(self.contacts_inside_envelope, o.contacts_inside_envelope);
        self.overlap_pairs = add(self.overlap_pairs, o.overlap_pairs);
        self.contacts_inside_envelope_by_class = match (
            self.contacts_inside_envelope_by_class.take(),
            &o.contacts_inside_envelope_by_class,
        ) {
            (Some(a), Some(b)) if a.len() == b.len() => {
                Some(a.iter().zip(b).map(|(x, y)| x + y).collect())
            }
            _ => None,
        };
    }
}

impl GradedStage {
    /// Empty sums over the classes of `sizes`.
    pub fn new(sizes: RealisedSizes, material: Material) -> GradedStage {
        let n = sizes.len();
        GradedStage {
            sizes,
            material,
            samples: vec![0; n],
            sum_u: vec![0.0; n],
            counters: GradedCounters::default(),
            impacts: vec![0; n],
            stops: vec![0; n],
            pairs: vec![0; n * n],
            profiles: Vec::new(),
        }
    }

    /// The per-class profiles over `bins` (made empty).
    pub fn with_bins(mut self, bins: Bins) -> GradedStage {
        self.profiles = vec![Profile::new(bins); self.samples.len()];
        self
    }

    /// The number of classes.
    pub fn classes(&self) -> usize {
        self.samples.len()
    }

    /// A bed contact of an analysed step (a class index beyond the
    /// record's, or none, is not counted).
    pub fn bed(&mut self, class: Option<u8>, stopped: bool) {
        if let Some(c) = class.map(usize::from).filter(|&c| c < self.impacts.len()) {
            self.impacts[c] += 1;
            self.stops[c] += u64::from(stopped);
        }
    }

    /// A particle collision of an analysed step between grains of classes
    /// `a` and `b` (in either order).
    pub fn collision(&mut self, a: Option<u8>, b: Option<u8>) {
        let n = self.classes();
        if let (Some(a), Some(b)) = (a, b) {
            let (i, j) = (usize::from(a.min(b)), usize::from(a.max(b)));
            if j < n {
                self.pairs[i * n + j] += 1;
            }
        }
    }

    /// Collisions per pair `(i, j)`, `i ≤ j`, in order.
    pub fn pair_counts(&self) -> Vec<(usize, usize, u64)> {
        let n = self.classes();
        (0..n)
            .flat_map(|i| (i..n).map(move |j| (i, j)))
            .map(|(i, j)| (i, j, self.pairs[i * n + j]))
            .collect()
    }

    /// One analysed state's grains by class.
    ///
    /// # Errors
    /// A state with grains but no `class`, `class` not one per grain, or a
    /// class index beyond the record's classes.
    pub fn add(&mut self, s: &State) -> Result<(), String> {
        self.add_scaled(s, f64::NAN, 0.0)
    }

    /// [`GradedStage::add`], and each grain's sample into its class's
    /// profile at height `y·inv_d − offset` (when the profiles are made).
    ///
    /// # Errors
    /// As [`GradedStage::add`].
    pub fn add_scaled(&mut self, s: &State, inv_d: f64, offset: f64) -> Result<(), String> {
        if s.id.is_empty() {
            return Ok(());
        }
        let Some(class) = &s.class else {
            return Err(format!(
                "step {}: no `class` in the state of a log with a bedload.grains record",
                s.step
            ));
        };
        if class.len() != s.u.len() {
            return Err(format!(
                "step {}: `class` has {} values for {} grains",
                s.step,
                class.len(),
                s.u.len()
            ));
        }
        let n = self.samples.len();
        for (&c, &u) in class.iter().zip(&s.u) {
            let c = usize::from(c);
            if c >= n {
                return Err(format!(
                    "step {}: class index {c} beyond the {n} classes of bedload.grains",
                    s.step
                ));
            }
            self.samples[c] += 1;
            self.sum_u[c] += u;
        }
        if !self.profiles.is_empty() {
            for ((&c, &y), (&u, &v)) in class.iter().zip(&s.y).zip(s.u.iter().zip(&s.v)) {
                let _ = self.profiles[usize::from(c)].add(y * inv_d - offset, u, v);
            }
        }
        Ok(())
    }

    /// Adds another log's sums (the same row).
    pub fn merge(&mut self, o: &GradedStage) {
        for (a, b) in self.samples.iter_mut().zip(&o.samples) {
            *a += b;
        }
        for (a, b) in self.sum_u.iter_mut().zip(&o.sum_u) {
            *a += b;
        }
        self.counters.merge(&o.counters);
        for (a, b) in self
            .impacts
            .iter_mut()
            .zip(&o.impacts)
            .chain(self.stops.iter_mut().zip(&o.stops))
            .chain(self.pairs.iter_mut().zip(&o.pairs))
        {
            *a += b;
        }
        for (a, b) in self.profiles.iter_mut().zip(&o.profiles) {
            a.merge(b);
        }
    }

    /// `⟨N_i⟩ = samples_i/steps` over `steps` analysed steps.
    pub fn n_mean(&self, steps: u64) -> Vec<f64> {
        self.samples
            .iter()
            .map(|&c| c as f64 / steps as f64)
            .collect()
    }

    /// `q_i = A3·d_i²·(Σ_(grains of i) u)/L` averaged over `steps` steps,
    /// m²/s (MODEL.md §18d), `L` the stage's length.
    pub fn q(&self, steps: u64, length: f64) -> Vec<f64> {
        self.sizes
            .diameters
            .iter()
            .zip(&self.sum_u)
            .map(|(&d, &s)| crate::formulas::transport_rate(d, s / steps as f64, length))
            .collect()
    }
}

/// The hops of one size class (MODEL.md §18d, §11's saltations of the
/// class's grains): lengths in the class's `d_i`, heights of the grain's
/// underside above a mean-size crest, `(apex − (d_i + d_m')/2)/d_i`
/// (negative for a small grain that never rises above a mean-size
/// crest: kept in the mean, and counted), and the class's bed contacts.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct ClassHops {
    /// Complete hops of the class.
    pub hop_count: u64,
    /// Mean hop length, in `d_i`.
    pub hop_length_mean_d: Option<f64>,
    /// Mean hop height above a mean-size crest, in `d_i`.
    pub hop_height_mean_d: Option<f64>,
    /// Hops whose height is negative.
    pub hop_height_negative: u64,
    /// Mean hop duration, s.
    pub hop_duration_mean_s: Option<f64>,
    /// Bed contacts of the class's grains.
    pub impacts: u64,
    /// Of them, stops.
    pub stops: u64,
}

/// A hop's length and height in the class's own diameter (MODEL.md §18d):
/// `s` is a saltation of the replay (length and height in the log's `d`,
/// the height `apex/d − 1`), `d_i` its class's diameter and `d_mr` the
/// row's `d_m'` (all m). Returns `(length/d_i, (apex − (d_i + d_m')/2)/d_i)`.
pub fn hop_in_class_units(s: &Saltation, d: f64, d_i: f64, d_mr: f64) -> (f64, f64) {
    let apex = (s.height + 1.0) * d;
    (s.length * d / d_i, (apex - 0.5 * (d_i + d_mr)) / d_i)
}

/// Sums of the hops of each class, one pass over the saltations.
#[derive(Debug, Clone, Copy, Default)]
struct HopSums {
    count: u64,
    length: f64,
    height: f64,
    negative: u64,
    duration: f64,
}

/// Each class's hops (`impacts` and `stops` left 0) from the stage's
/// saltations, `d` the log's diameter, `sizes` the row's.
pub fn hops_by_class(
    saltations: &crate::analysis::Saltations,
    d: f64,
    sizes: &RealisedSizes,
) -> Vec<ClassHops> {
    let n = sizes.len();
    let mut sums = vec![HopSums::default(); n];
    saltations.for_each(|s| {
        let c = usize::from(s.class);
        if c >= n {
            return;
        }
        let (len, h) = hop_in_class_units(s, d, sizes.diameters[c], sizes.mean);
        let x = &mut sums[c];
        x.count += 1;
        x.length += len;
        x.height += h;
        x.negative += u64::from(h < 0.0);
        x.duration += s.duration();
    });
    let fin = |x: f64| x.is_finite().then_some(x);
    sums.iter()
        .map(|x| {
            let k = x.count as f64;
            ClassHops {
                hop_count: x.count,
                hop_length_mean_d: fin(x.length / k),
                hop_height_mean_d: fin(x.height / k),
                hop_height_negative: x.negative,
                hop_duration_mean_s: fin(x.duration / k),
                impacts: 0,
                stops: 0,
            }
        })
        .collect()
}

/// Collisions of one pair of classes (`graded.collisions_by_pair`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PairCollisions {
    /// The finer class of the pair.
    pub i: usize,
    /// The coarser (or the same) class.
    pub j: usize,
    /// Collisions between a grain of `i` and one of `j`.
    pub count: u64,
    /// The same per second of the analysed span, 1/s.
    pub per_s: Option<f64>,
}

/// One class of [`GradedSummary`] (a row of the `classes` table).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClassSummary {
    /// Class index.
    pub class: usize,
    /// `d_i`, m.
    pub diameter_m: f64,
    /// `d_i/d_m'`.
    pub size_ratio: f64,
    /// `F_i'`.
    pub fraction: f64,
    /// `⟨N_i⟩`.
    pub n_mean: f64,
    /// `q_i`, m²/s.
    pub q: f64,
    /// `p_i = q_i/Σq`.
    pub share: f64,
    /// `p_i/F_i'`.
    pub share_over_fraction: f64,
    /// The model's `W_i*` at the nominal `u*`.
    pub w_star: f64,
    /// Wilcock & Crowe's `φ = τ/τ_ri` at `ρu*²`.
    pub wc_phi: f64,
    /// Wilcock & Crowe's `W*` at `φ`.
    pub wc_w_star: f64,
    /// Wilcock & Crowe's `p_i/F_i'` at the same stress.
    pub wc_share_over_fraction: f64,
    /// The model's `W_i*` over Wilcock & Crowe's.
    pub w_star_over_wc: f64,
    /// Coupled: the model's `W_i*` at `sqrt(τ_w/ρ)`.
    pub w_star_coupled: Option<f64>,
    /// Coupled: Wilcock & Crowe's `φ` at `τ_w`.
    pub wc_phi_coupled: Option<f64>,
    /// Coupled: Wilcock & Crowe's `W*` at `τ_w`.
    pub wc_w_star_coupled: Option<f64>,
    /// Coupled: the ratio of the two.
    pub w_star_over_wc_coupled: Option<f64>,
    /// MODEL.md §16 per class: entrainment, blocking, deposition, lives.
    #[serde(flatten)]
    pub exchange: ClassExchangeSummary,
    /// The class's hops, impacts and stops.
    #[serde(flatten)]
    pub hops: ClassHops,
}

/// The `graded` object of a stage in `summary.json` (MODEL.md §18d).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GradedSummary {
    /// `d_m'`, m.
    pub d_m_realised: f64,
    /// `d_g'` (Wilcock & Crowe's `d_sm`), m.
    pub d_g_realised: f64,
    /// `F_s'`.
    pub sand_fraction: f64,
    /// `Σ q_i`, m²/s (the stage's `q`).
    pub total_q: f64,
    /// The nominal `u*`, m/s.
    pub u_star: f64,
    /// Wilcock & Crowe's `τ_rm`, Pa.
    pub tau_rm: f64,
    /// `ρu*²/τ_rm`.
    pub tau_over_tau_rm: f64,
    /// The model's equal-mobility ratio `Σ p_i·d_i/d_m'`.
    pub equal_mobility_ratio: Option<f64>,
    /// Wilcock & Crowe's at `ρu*²`.
    pub wc_equal_mobility_ratio: Option<f64>,
    /// Coupled: `sqrt(τ_w/ρ)` of the column's mean wall stress, m/s.
    pub u_star_coupled: Option<f64>,
    /// Coupled: `τ_w/τ_rm`.
    pub tau_over_tau_rm_coupled: Option<f64>,
    /// Coupled: Wilcock & Crowe's equal-mobility ratio at `τ_w`.
    pub wc_equal_mobility_ratio_coupled: Option<f64>,
    /// Per class, in class order.
    pub classes: Vec<ClassSummary>,
    /// `bedload.end`'s counters (MODEL.md §18b).
    pub counters: GradedCounters,
    /// Particle collisions per pair of classes, `i ≤ j`.
    pub collisions_by_pair: Vec<PairCollisions>,
}

/// The coupled shear velocity `sqrt(τ_w/ρ)` of a stage's column (mean
/// `tau_wall` of its flow messages after `--skip`), if it has one.
fn coupled_u_star(r: &StageResult, material: &Material) -> Option<f64> {
    let f = r.flow.as_ref().filter(|f| f.messages > 0)?;
    let u = (f.mean_stresses().0 / material.density).sqrt();
    (u > 0.0 && u.is_finite()).then_some(u)
}

/// The per-class statistics of a stage, `None` for a one-class stage, or
/// when no step was analysed or `L` is unknown.
pub fn summary(r: &StageResult) -> Option<GradedSummary> {
    let g = r.graded.as_ref()?;
    let (length, _) = r.length.as_ref()?;
    if r.steps == 0 {
        return None;
    }
    let n = g.n_mean(r.steps);
    let q = g.q(r.steps, *length);
    let nominal = fractional_transport(&g.sizes, &q, r.run.u_star, &g.material).ok()?;
    let coupled: Option<FractionalTransport> = coupled_u_star(r, &g.material)
        .and_then(|u| fractional_transport(&g.sizes, &q, u, &g.material).ok());
    let fin = |x: f64| x.is_finite().then_some(x);
    let hops = hops_by_class(&r.saltations, r.run.d, &g.sizes);
    let classes = nominal
        .classes
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let cc = coupled.as_ref().map(|t| &t.classes[i]);
            ClassSummary {
                class: i,
                diameter_m: c.diameter,
                size_ratio: c.size_ratio,
                fraction: c.fraction,
                n_mean: n[i],
                q: c.q,
                share: c.share,
                share_over_fraction: c.relative_share,
                w_star: c.w_star,
                wc_phi: c.wilcock_crowe.phi,
                wc_w_star: c.wilcock_crowe.w_star,
                wc_share_over_fraction: c.wc_relative_share,
                w_star_over_wc: c.w_star_ratio,
                w_star_coupled: cc.and_then(|c| fin(c.w_star)),
                wc_phi_coupled: cc.and_then(|c| fin(c.wilcock_crowe.phi)),
                wc_w_star_coupled: cc.and_then(|c| fin(c.wilcock_crowe.w_star)),
                w_star_over_wc_coupled: cc.and_then(|c| fin(c.w_star_ratio)),
                exchange: r.exchange.as_ref().map_or_else(Default::default, |x| {
                    class_summary(x, i, c.diameter, r.run.dt)
                }),
                hops: ClassHops {
                    impacts: g.impacts[i],
                    stops: g.stops[i],
                    ..hops[i]
                },
            }
        })
        .collect();
    Some(GradedSummary {
        d_m_realised: g.sizes.mean,
        d_g_realised: g.sizes.geometric_mean,
        sand_fraction: g.sizes.sand_fraction,
        total_q: nominal.total_q,
        u_star: nominal.u_star,
        tau_rm: nominal.wilcock_crowe.tau_rm,
        tau_over_tau_rm: nominal.wilcock_crowe.tau_over_tau_rm,
        equal_mobility_ratio: nominal.equal_mobility_ratio,
        wc_equal_mobility_ratio: nominal.wc_equal_mobility_ratio,
        u_star_coupled: coupled.as_ref().map(|t| t.u_star),
        tau_over_tau_rm_coupled: coupled.as_ref().map(|t| t.wilcock_crowe.tau_over_tau_rm),
        wc_equal_mobility_ratio_coupled: coupled.as_ref().and_then(|t| t.wc_equal_mobility_ratio),
        classes,
        counters: g.counters.clone(),
        collisions_by_pair: g
            .pair_counts()
            .into_iter()
            .map(|(i, j, count)| PairCollisions {
                i,
                j,
                count,
                per_s: fin(count as f64 / r.duration),
            })
            .collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stage() -> GradedStage {
        let sizes = RealisedSizes::of_counts(&[0.002, 0.008], &[50, 13]).unwrap();
        GradedStage::new(sizes, Material::new(1000.0, 2.65, 9.81).unwrap())
    }

    fn state(class: Option<Vec<u8>>, u: Vec<f64>) -> State {
        State {
            step: 7,
            id: (0..u.len() as u32).collect(),
            u,
            class,
            ..State::default()
        }
    }

    #[test]
    fn grains_are_summed_by_class() {
        let mut g = stage();
        g.add(&state(Some(vec![0, 1, 0]), vec![1.0, 0.5, 2.0]))
            .unwrap();
        g.add(&state(Some(vec![]), vec![])).unwrap();
        g.add(&state(None, vec![])).unwrap();
        assert_eq!(g.samples, [2, 1]);
        assert_eq!(g.sum_u, [3.0, 0.5]);
        assert_eq!(g.n_mean(2), [1.0, 0.5]);
        let l = g.sizes.length;
        let q = g.q(2, l);
        let a3 = std::f64::consts::PI / 6.0;
        assert!((q[0] - a3 * 4e-6 * 1.5 / l).abs() <= 1e-15 * q[0]);
        assert!((q[1] - a3 * 64e-6 * 0.25 / l).abs() <= 1e-15 * q[1]);
    }

    /// 2 and 8 mm in a row of four and one: `L` = 16 mm, `F'` = 0.5 / 0.5,
    /// `d_m'` = 5 mm, the log's `d`.
    fn even_row() -> RealisedSizes {
        let sizes = RealisedSizes::of_counts(&[0.002, 0.008], &[4, 1]).unwrap();
        assert!((sizes.mean - 0.005).abs() < 1e-15);
        sizes
    }

    fn hop(class: u8, length: f64, height: f64, duration: f64) -> Saltation {
        Saltation {
            particle: 1,
            t_start: 1.0,
            t_end: 1.0 + duration,
            length,
            height,
            ended_in_stop: false,
            started_after_stop: false,
            collisions: 0,
            class,
        }
    }

    #[test]
    fn hops_are_measured_in_the_class_diameter_from_a_mean_size_crest() {
        let (d, sizes) = (0.005, even_row());
        // 10 d = 50 mm = 25 d_0; apex (0.2 + 1)·5 = 6 mm, datum (2 + 5)/2
        // = 3.5 mm: (6 − 3.5)/2 = 1.25 d_0
        let (l, h) = hop_in_class_units(&hop(0, 10.0, 0.2, 0.1), d, 0.002, sizes.mean);
        assert!(
            (l - 25.0).abs() < 1e-12 && (h - 1.25).abs() < 1e-12,
            "{l} {h}"
        );
        // apex 0.6·5 = 3 mm, below the datum: (3 − 3.5)/2 = −0.25 d_0
        let (_, h) = hop_in_class_units(&hop(0, 6.0, -0.4, 0.3), d, 0.002, sizes.mean);
        assert!((h + 0.25).abs() < 1e-12, "{h}");
        // coarse: 4 d = 20 mm = 2.5 d_1; apex 7.5 mm, datum 6.5 mm: 0.125 d_1
        let (l, h) = hop_in_class_units(&hop(1, 4.0, 0.5, 0.2), d, 0.008, sizes.mean);
        assert!(
            (l - 2.5).abs() < 1e-12 && (h - 0.125).abs() < 1e-12,
            "{l} {h}"
        );

        let mut st = crate::analysis::Saltations::new();
        for s in [
            hop(0, 10.0, 0.2, 0.1),
            hop(1, 4.0, 0.5, 0.2),
            hop(0, 6.0, -0.4, 0.3),
            hop(7, 1.0, 1.0, 1.0), // a class the row does not have
        ] {
            st.push(&s);
        }
        let h = hops_by_class(&st, d, &sizes);
        assert_eq!(h.len(), 2);
        // class 0: lengths 25 and 15 d_0, heights 1.25 and −0.25 d_0
        assert_eq!((h[0].hop_count, h[0].hop_height_negative), (2, 1));
        let close = |a: Option<f64>, b: f64| assert!((a.unwrap() - b).abs() < 1e-12, "{a:?} {b}");
        close(h[0].hop_length_mean_d, 20.0);
        close(h[0].hop_height_mean_d, 0.5);
        close(h[0].hop_duration_mean_s, 0.2);
        assert_eq!((h[1].hop_count, h[1].hop_height_negative), (1, 0));
        close(h[1].hop_length_mean_d, 2.5);
        close(h[1].hop_height_mean_d, 0.125);
        close(h[1].hop_duration_mean_s, 0.2);
        // an empty class has no means
        let none = hops_by_class(&crate::analysis::Saltations::new(), d, &sizes);
        assert_eq!((none[0].hop_count, none[0].hop_length_mean_d), (0, None));
    }

    #[test]
    fn contacts_collisions_and_profiles_by_class() {
        let bins = Bins::new(0.0, 4.0, 1.0).unwrap();
        let mut g = GradedStage::new(even_row(), Material::new(1000.0, 2.65, 9.81).unwrap())
            .with_bins(bins);
        g.bed(Some(0), false);
        g.bed(Some(0), true);
        g.bed(Some(1), true);
        g.bed(None, true);
        g.bed(Some(2), true);
        assert_eq!(
            (g.impacts.clone(), g.stops.clone()),
            (vec![2, 1], vec![1, 1])
        );
        for (a, b) in [(1, 0), (0, 0), (1, 1), (0, 1)] {
            g.collision(Some(a), Some(b));
        }
        g.collision(None, Some(0));
        g.collision(Some(2), Some(0));
        assert_eq!(g.pair_counts(), [(0, 0, 1), (0, 1, 2), (1, 1, 1)]);
        // heights in d = 5 mm: 1.5 d (class 0), 2.5 and 1.5 d (class 1)
        let mut s = state(Some(vec![0, 1, 1]), vec![1.0, 2.0, 3.0]);
        s.y = vec![0.0075, 0.0125, 0.0075];
        s.v = vec![0.0; 3];
        g.add_scaled(&s, 1.0 / 0.005, 0.0).unwrap();
        assert_eq!(g.profiles[0].count, [0, 1, 0, 0]);
        assert_eq!(g.profiles[1].count, [0, 1, 1, 0]);
        assert_eq!((g.profiles[0].p(1), g.profiles[1].p(2)), (1.0, 0.5));
        assert_eq!(
            (g.profiles[1].mean_u(1), g.profiles[1].mean_u(2)),
            (3.0, 2.0)
        );
        // pooling adds them
        let mut p = g.clone();
        p.merge(&g);
        assert_eq!(p.pair_counts()[1], (0, 1, 4));
        assert_eq!((p.impacts[0], p.profiles[1].count[2]), (4, 2));
    }

    #[test]
    fn a_bad_class_field_is_named() {
        let mut g = stage();
        let e = g.add(&state(None, vec![1.0])).unwrap_err();
        assert!(e.contains("no `class`"), "{e}");
        let e = g.add(&state(Some(vec![0]), vec![1.0, 2.0])).unwrap_err();
        assert!(e.contains("`class` has 1 values for 2 grains"), "{e}");
        let e = g.add(&state(Some(vec![2]), vec![1.0])).unwrap_err();
        assert!(e.contains("class index 2 beyond the 2 classes"), "{e}");
        assert_eq!(g.samples, [0, 0]);
    }
}
