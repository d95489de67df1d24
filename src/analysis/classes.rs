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

use crate::analysis::exchange::{class_summary, ClassExchangeSummary};
use crate::analysis::graded::{fractional_transport, FractionalTransport, Material, RealisedSizes};
use crate::analysis::replay::StageResult;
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
        }
    }

    /// One analysed state's grains by class.
    ///
    /// # Errors
    /// A state with grains but no `class`, `class` not one per grain, or a
    /// class index beyond the record's classes.
    pub fn add(&mut self, s: &State) -> Result<(), String> {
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
