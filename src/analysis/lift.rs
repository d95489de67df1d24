//! What the shear lift does (MODEL.md §17a), measured from a log whose
//! config has `flow.lift = "wiberg-smith"`: per §11 bin of end-of-step
//! height, the sample count, the signed mean of `a_L/G_y` and the fraction
//! of samples with `a_L < 0`.
//!
//! `a_L = K·C_L·(w_T² − w_B²)` is evaluated at each sample's `(y, u, uf)`
//! from the logged config alone (the analyser does not run the simulator):
//! `U_f(y ± d/2)` is the log law of the config (with §17b's `k_s'` when in
//! force) plus the sample's `u'` (`uf`, turbulent logs) and, in a coupled
//! MPT stage, `ΔU_j = U_seen,j − U_log(y_j)` of the latest `/mpt/flow`
//! message at or before the sample, interpolated between the cell centres
//! as §12 does (held constant outside the first and last). That is the
//! simulator's value only when `/mpt/flow` is logged at every column update
//! (`log.flow_every = flow.fluid_every`); the table says which.

use std::path::Path;

use polars::prelude::*;
use serde::Serialize;

use crate::analysis::accumulate::Bins;
use crate::analysis::flow::FlowParams;
use crate::analysis::table::{row, write, Kind, Table};
use crate::analysis::{AnalysisError, LogResult};
use crate::config::{Config, CouplingMode};
use crate::log::messages::FlowProfile;

/// The config values the lift needs (from `bedload.run`), when it is on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LiftParams {
    /// The flow's values (log law in force).
    pub flow: FlowParams,
    /// `K·C_L`, 1/m.
    pub k_cl: f64,
    /// `G_y`, m/s².
    pub g_y: f64,
    /// `d/2`, m.
    pub half_d: f64,
    /// `C_L`.
    pub c_l: f64,
    /// The MPT stage is coupled (§12).
    pub coupled: bool,
    /// `/mpt/flow` is logged at every column update.
    pub every_update_logged: bool,
}

impl LiftParams {
    /// The lift of the logged config, `None` when it is off.
    pub fn from_config(c: &Config, flow: FlowParams) -> Option<LiftParams> {
        let c_l = c.lift_coefficient()?;
        let (s, c_m) = (c.particle.density_ratio, c.particle.added_mass_coefficient);
        let d = c.particle.diameter;
        // Eqs. 1–3 over the virtual mass: K = (3/4)/((s + C_M)·d)
        let k = 0.75 / ((s + c_m) * d);
        let cos = (1.0 - c.particle.slope * c.particle.slope).sqrt();
        Some(LiftParams {
            flow,
            k_cl: k * c_l,
            g_y: (s - 1.0) * c.fluid.gravity * cos / (s + c_m),
            half_d: 0.5 * d,
            c_l,
            coupled: c.flow.coupling == CouplingMode::TwoWay,
            every_update_logged: c.log.flow_every == c.flow.fluid_every,
        })
    }
}

/// The lift by height bin of one stage.
#[derive(Debug, Clone, PartialEq)]
pub struct LiftAcc {
    /// The bins (those of the profile).
    pub bins: Bins,
    /// Per bin `[n, Σ a_L/G_y, n(a_L < 0)]`.
    pub sums: Vec<[f64; 3]>,
    /// Over every sample (binned or not): `[n, Σ a_L/G_y, n(a_L < 0),
    /// n(a_L > G_y)]`.
    pub total: [f64; 4],
    /// The column's deviation `(y_j, ΔU_j)` in force (coupled MPT stage).
    deviation: Vec<(f64, f64)>,
    /// Whether the values are the simulator's (see the module doc).
    pub exact: bool,
}

impl LiftAcc {
    /// Empty, on `bins`; `exact` as the stage's logging allows.
    pub fn new(bins: Bins, exact: bool) -> LiftAcc {
        LiftAcc {
            bins,
            sums: vec![[0.0; 3]; bins.n],
            total: [0.0; 4],
            deviation: Vec::new(),
            exact,
        }
    }

    /// A `/mpt/flow` message: the deviation from the log law in force from
    /// now on.
    pub fn flow(&mut self, p: &LiftParams, m: &FlowProfile) {
        self.deviation.clear();
        self.deviation.extend(
            m.y.iter()
                .zip(&m.u)
                .map(|(&y, &u)| (y, u - p.flow.log_law(y))),
        );
    }

    /// `ΔU(y)`, linear between the centres and held outside them (§12).
    fn deviation_at(&self, y: f64) -> f64 {
        let dev = &self.deviation;
        let (Some(first), Some(last)) = (dev.first(), dev.last()) else {
            return 0.0;
        };
        if y <= first.0 {
            return first.1;
        }
        if y >= last.0 {
            return last.1;
        }
        let j = dev.partition_point(|&(yc, _)| yc <= y) - 1;
        let ((y0, a), (y1, b)) = (dev[j], dev[j + 1]);
        a + (y - y0) / (y1 - y0) * (b - a)
    }

    /// `a_L/G_y` of a grain centred at `y` moving at `u` that sees the
    /// fluctuation `uf`.
    pub fn ratio(&self, p: &LiftParams, y: f64, u: f64, uf: f64) -> f64 {
        let at = |y: f64| p.flow.log_law(y) + self.deviation_at(y) + uf;
        // MODEL §17a: w_T = U_f(y + d/2) − u, w_B = U_f(y − d/2) − u
        let w_t = at(y + p.half_d) - u;
        let w_b = at(y - p.half_d) - u;
        p.k_cl * (w_t * w_t - w_b * w_b) / p.g_y
    }

    /// One sample in bin `at` (as located by the profile).
    pub fn add(&mut self, p: &LiftParams, at: Result<usize, bool>, y: f64, u: f64, uf: f64) {
        let r = self.ratio(p, y, u, uf);
        let neg = if r < 0.0 { 1.0 } else { 0.0 };
        let t = &mut self.total;
        t[0] += 1.0;
        t[1] += r;
        t[2] += neg;
        t[3] += if r > 1.0 { 1.0 } else { 0.0 };
        if let Ok(i) = at {
            let s = &mut self.sums[i];
            s[0] += 1.0;
            s[1] += r;
            s[2] += neg;
        }
    }

    /// Add another accumulator (pooling).
    pub fn merge(&mut self, o: &LiftAcc) {
        for (a, b) in self.sums.iter_mut().zip(&o.sums) {
            for (x, y) in a.iter_mut().zip(b) {
                *x += y;
            }
        }
        for (x, y) in self.total.iter_mut().zip(&o.total) {
            *x += y;
        }
        self.exact &= o.exact;
    }

    /// The summary over every sample.
    pub fn summary(&self) -> LiftSummary {
        let [n, s, neg, above] = self.total;
        let per = |x: f64| if n > 0.0 { x / n } else { f64::NAN };
        LiftSummary {
            samples: n as u64,
            mean_lift_over_g_y: per(s),
            fraction_negative: per(neg),
            fraction_above_g_y: per(above),
            exact: self.exact,
        }
    }
}

/// The lift over a stage's samples (MODEL.md §17a).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LiftSummary {
    /// Samples.
    pub samples: u64,
    /// Signed mean of `a_L/G_y`.
    pub mean_lift_over_g_y: f64,
    /// Fraction of samples with `a_L < 0`.
    pub fraction_negative: f64,
    /// Fraction of samples with `a_L > G_y`.
    pub fraction_above_g_y: f64,
    /// The values are the simulator's (see the module doc).
    pub exact: bool,
}

/// Write `lift` as CSV and Parquet when a log has the lift on.
pub fn write_table(
    dir: &Path,
    logs: &[LogResult],
) -> Result<Option<(&'static str, DataFrame)>, AnalysisError> {
    use Kind::{Bool, Str, F64, U64};
    let mut t = Table::new(
        "lift",
        &[
            ("stage", Str),
            ("log", Str),
            ("bin_lo_d", F64),
            ("bin_hi_d", F64),
            ("count", U64),
            ("mean_lift_over_g_y", F64),
            ("fraction_negative", F64),
            ("exact", Bool),
        ],
    );
    let mut any = false;
    for l in logs {
        for r in &l.stages {
            let Some(acc) = r.lift.as_ref() else {
                continue;
            };
            for (i, s) in acc.sums.iter().enumerate() {
                any = true;
                let n = s[0];
                let per = |x: f64| if n > 0.0 { x / n } else { f64::NAN };
                t.push(row![
                    stage = r.stage.name(),
                    log = l.label.as_str(),
                    bin_lo_d = acc.bins.edge(i),
                    bin_hi_d = acc.bins.edge(i + 1),
                    count = n as u64,
                    mean_lift_over_g_y = per(s[1]),
                    fraction_negative = per(s[2]),
                    exact = acc.exact,
                ])?;
            }
        }
    }
    Ok(if any {
        Some(("lift", write(dir, t)?))
    } else {
        None
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::RunParams;
    use crate::config::LiftModel;
    use crate::physics::flow::Flow;
    use crate::physics::forces::lift;
    use crate::physics::grain::Kinematics;
    use crate::plan::Plan;

    fn params(c: &Config) -> LiftParams {
        let run = RunParams::from_config(c).unwrap();
        LiftParams::from_config(c, FlowParams::from_config(c, run)).unwrap()
    }

    #[test]
    fn the_analysers_lift_is_the_simulators_in_clear_water_and_with_u_prime() {
        let mut c = Config::paper();
        c.flow.lift = LiftModel::WibergSmith;
        c.flow.lift_coefficient = Some(0.3);
        let p = params(&c);
        let class = *c.params().classes.reference();
        let law = c.flow();
        let acc = LiftAcc::new(Bins::new(0.0, 10.0, 0.25).unwrap(), true);
        for (y, u) in [(0.004, 0.0), (0.006, 0.9), (0.0035, 0.3), (0.03, 1.6)] {
            let k = Kinematics {
                x: 0.0,
                y,
                u,
                v: 0.0,
            };
            let a = lift(&class, &law.sample(&class, y), &k).unwrap();
            let r = acc.ratio(&p, y, u, 0.0);
            assert!((r - a / class.motion.gravity_y).abs() < 1e-12 * r.abs().max(1e-3));
        }
        // with a fluctuation u' seen at both heights
        let (y, u, du) = (0.005, 0.5, 0.07);
        let (top, bottom) = (law.velocity(y + 0.002) + du, law.velocity(y - 0.002) + du);
        let want = class.lift_factor.unwrap() * ((top - u).powi(2) - (bottom - u).powi(2));
        let r = acc.ratio(&p, y, u, du);
        assert!((r * p.g_y - want).abs() < 1e-12 * want.abs());
        // off, there are no lift params
        let run = RunParams::from_config(&Config::paper()).unwrap();
        let fp = FlowParams::from_config(&Config::paper(), run);
        assert!(LiftParams::from_config(&Config::paper(), fp).is_none());
    }

    #[test]
    fn the_column_deviation_is_interpolated_and_held_outside_the_centres() {
        let mut c = Config::paper();
        c.flow.lift = LiftModel::WibergSmith;
        let p = params(&c);
        let mut acc = LiftAcc::new(Bins::new(0.0, 10.0, 0.25).unwrap(), true);
        let y = vec![0.002, 0.003, 0.004];
        let u: Vec<f64> = y
            .iter()
            .zip([-0.1, -0.05, 0.0])
            .map(|(&y, d)| p.flow.log_law(y) + d)
            .collect();
        acc.flow(
            &p,
            &FlowProfile {
                t: 0.0,
                step: 5,
                y,
                u,
                f: vec![0.0; 3],
                tau_wall: 0.0,
                drag: 0.0,
            },
        );
        assert!((acc.deviation_at(0.001) + 0.1).abs() < 1e-12);
        assert!((acc.deviation_at(0.0025) + 0.075).abs() < 1e-12);
        assert!(acc.deviation_at(0.01).abs() < 1e-12);
    }
}
