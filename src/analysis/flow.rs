//! Statistics of the coupled flow and the turbulent fluctuations (MODEL.md
//! §14), from the `/mpt/flow` messages and the `uf`, `vf` arrays of `State`.
//!
//! The analyser depends on the log alone: the clear-water log law (§2) and
//! the fluctuation targets (§13) are the formulas of `crate::formulas`
//! evaluated at the recorded config, not taken from the simulator.

use std::path::Path;

use polars::prelude::*;
use serde::Serialize;

use crate::analysis::accumulate::Bins;
use crate::analysis::spread::mean_sd;
use crate::analysis::table::{row, write, Kind, Table};
use crate::analysis::{AnalysisError, LogResult, RunParams};
use crate::config::Config;
use crate::formulas::{self, LogLaw, TurbulenceModel};
use crate::log::messages::FlowProfile;
use crate::log::topics::Stage;

/// The config values §14 needs (from `bedload.run`), absent in logs made
/// before the combined model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FlowParams {
    /// The run's `d` and `u*` (the analyser's one record of them).
    pub run: RunParams,
    /// `κ`.
    pub kappa: f64,
    /// `A_r`.
    pub log_law_constant: f64,
    /// The roughness height of the log law in force, m: `k_s`, or §17b's
    /// `k_s'` with `flow.roughness = "transitional"`.
    pub roughness_height: f64,
    /// `h` above `y0`, m.
    pub depth: f64,
    /// `y0`, m above the bed-sphere centres.
    pub zero_level: f64,
    /// `ρ`, kg/m³.
    pub density: f64,
}

impl FlowParams {
    /// The values of the logged config.
    pub fn from_config(c: &Config, run: RunParams) -> FlowParams {
        let d = c.particle.diameter;
        FlowParams {
            run,
            kappa: c.flow.kappa,
            log_law_constant: c.flow.log_law_constant,
            roughness_height: c.effective_roughness_height(),
            depth: c.flow.depth,
            zero_level: formulas::zero_level(d, c.flow.zero_level),
            density: c.fluid.density,
        }
    }

    /// The clear-water log law of MODEL.md §2 at `y`, m/s.
    pub fn log_law(&self, y: f64) -> f64 {
        LogLaw {
            shear_velocity: self.run.u_star,
            kappa: self.kappa,
            log_law_constant: self.log_law_constant,
            roughness_height: self.roughness_height,
            zero_level: self.zero_level,
            depth: self.depth,
        }
        .velocity_at(y)
    }

    /// `(σ_u², σ_v², R)` of MODEL.md §13 at `y` (z clamped to `[0, h]`).
    pub fn targets(&self, y: f64) -> (f64, f64, f64) {
        let s = TurbulenceModel {
            shear_velocity: self.run.u_star,
            depth: self.depth,
            zero_level: self.zero_level,
            kappa: self.kappa,
        }
        .at_y(y);
        (s.sigma_u * s.sigma_u, s.sigma_v * s.sigma_v, s.correlation)
    }

    /// `ρ·u*²`, Pa.
    pub fn bed_stress(&self) -> f64 {
        self.density * self.run.u_star * self.run.u_star
    }
}

/// The column's time means after `--skip` (MODEL.md §14).
#[derive(Debug, Clone, PartialEq)]
pub struct FlowAcc {
    /// Cell-centre heights, m.
    pub y: Vec<f64>,
    /// Messages averaged.
    pub messages: u64,
    sum_u: Vec<f64>,
    sum_tau: f64,
    sum_drag: f64,
    /// Per window: first step, mean τ_w and drag (Pa), messages.
    pub windows: Vec<FlowWindow>,
    /// Per cell: sum and sum of squares of the window means, m/s.
    window_u: Vec<(f64, f64)>,
    current: Vec<f64>,
    steps_per_window: u64,
    k0: u64,
}

/// One averaging window of the column.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FlowWindow {
    /// Window index (after `--skip`).
    pub index: u64,
    /// Messages in it.
    pub messages: u64,
    /// Sum of `τ_w`, Pa.
    pub tau_wall: f64,
    /// Sum of the drag, Pa.
    pub drag: f64,
}

impl FlowWindow {
    fn mean(&self, x: f64) -> f64 {
        x / self.messages.max(1) as f64
    }
}

impl FlowAcc {
    /// An empty accumulator for the stage's first analysed step `k0` and
    /// window length in steps.
    pub fn new(k0: u64, steps_per_window: u64) -> FlowAcc {
        FlowAcc {
            y: Vec::new(),
            messages: 0,
            sum_u: Vec::new(),
            sum_tau: 0.0,
            sum_drag: 0.0,
            windows: Vec::new(),
            window_u: Vec::new(),
            current: Vec::new(),
            steps_per_window,
            k0,
        }
    }

    /// Add one `/mpt/flow` message (ignored before `k0` and at step 0).
    pub fn add(&mut self, m: &FlowProfile) -> Result<(), String> {
        if m.step == 0 || m.step < self.k0 {
            return Ok(());
        }
        if self.y.is_empty() {
            let n = m.y.len();
            self.y = m.y.clone();
            self.sum_u = vec![0.0; n];
            self.window_u = vec![(0.0, 0.0); n];
            self.current = vec![0.0; n];
        }
        if m.u.len() != self.y.len() || m.y.len() != self.y.len() {
            return Err(format!(
                "flow message at step {} has {} cells, the first had {}",
                m.step,
                m.u.len(),
                self.y.len()
            ));
        }
        let w = (m.step - self.k0) / self.steps_per_window;
        if self.windows.last().is_none_or(|l| l.index != w) {
            self.close_window();
            self.windows.push(FlowWindow {
                index: w,
                ..FlowWindow::default()
            });
        }
        let win = self.windows.last_mut().expect("a window is open");
        win.messages += 1;
        win.tau_wall += m.tau_wall;
        win.drag += m.drag;
        for ((s, c), &u) in self.sum_u.iter_mut().zip(&mut self.current).zip(&m.u) {
            *s += u;
            *c += u;
        }
        self.messages += 1;
        self.sum_tau += m.tau_wall;
        self.sum_drag += m.drag;
        Ok(())
    }

    fn close_window(&mut self) {
        let Some(last) = self.windows.last() else {
            return;
        };
        let k = last.messages.max(1) as f64;
        for (acc, c) in self.window_u.iter_mut().zip(&mut self.current) {
            let m = *c / k;
            acc.0 += m;
            acc.1 += m * m;
            *c = 0.0;
        }
    }

    /// Close the last window.
    pub fn finish(&mut self) {
        self.close_window();
    }

    /// Time-mean `U_seen` of cell `j`, m/s.
    pub fn mean_u(&self, j: usize) -> f64 {
        self.sum_u[j] / self.messages.max(1) as f64
    }

    /// Standard deviation of the window means of cell `j` (ddof = 1), m/s.
    pub fn window_sd(&self, j: usize) -> f64 {
        let n = self.windows.len() as f64;
        if n < 2.0 {
            return f64::NAN;
        }
        let (s, ss) = self.window_u[j];
        ((ss - s * s / n) / (n - 1.0)).max(0.0).sqrt()
    }

    /// Mean `τ_w` and drag, Pa.
    pub fn mean_stresses(&self) -> (f64, f64) {
        let k = self.messages.max(1) as f64;
        (self.sum_tau / k, self.sum_drag / k)
    }
}

/// Per height bin, the fluctuations carried by the grains (MODEL.md §14).
#[derive(Debug, Clone, PartialEq)]
pub struct TurbAcc {
    /// The bins (those of the profile).
    pub bins: Bins,
    /// Per bin: `[n, Σu', Σv', Σu'², Σv'², Σu'v', Σσ_u², Σσ_v², ΣR]`.
    pub sums: Vec<[f64; 9]>,
}

impl TurbAcc {
    /// Empty, on `bins`.
    pub fn new(bins: Bins) -> TurbAcc {
        TurbAcc {
            bins,
            sums: vec![[0.0; 9]; bins.n],
        }
    }

    /// Add one sample in bin `at` (as located by the profile) with its
    /// end-of-step centre height `y` (m).
    pub fn add(&mut self, p: &FlowParams, at: Result<usize, bool>, y: f64, du: f64, dv: f64) {
        let Ok(i) = at else {
            return;
        };
        let (su2, sv2, r) = p.targets(y);
        let s = &mut self.sums[i];
        for (k, x) in [1.0, du, dv, du * du, dv * dv, du * dv, su2, sv2, r]
            .into_iter()
            .enumerate()
        {
            s[k] += x;
        }
    }

    /// Add another accumulator (pooling).
    pub fn merge(&mut self, o: &TurbAcc) {
        for (a, b) in self.sums.iter_mut().zip(&o.sums) {
            for (x, y) in a.iter_mut().zip(b) {
                *x += y;
            }
        }
    }

    /// One row of statistics for bin `i`.
    pub fn row(&self, i: usize) -> TurbRow {
        row_of(self.sums[i], self.bins.edge(i), self.bins.edge(i + 1))
    }
}

/// The statistics of one bin's sums.
fn row_of(s: [f64; 9], lo: f64, hi: f64) -> TurbRow {
    {
        let n = s[0];
        let m = |k: usize| if n > 0.0 { s[k] / n } else { f64::NAN };
        let (mu, mv) = (m(1), m(2));
        let var_u = m(3) - mu * mu;
        let var_v = m(4) - mv * mv;
        TurbRow {
            bin_lo_d: lo,
            bin_hi_d: hi,
            count: n as u64,
            mean_uf: mu,
            mean_vf: mv,
            rms_uf: m(3).sqrt(),
            rms_vf: m(4).sqrt(),
            correlation: (m(5) - mu * mv) / (var_u * var_v).sqrt(),
            target_sigma_u: m(6).sqrt(),
            target_sigma_v: m(7).sqrt(),
            target_r: m(8),
        }
    }
}

/// A row of `turbulence.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TurbRow {
    /// Bin edges (profile height units, d).
    pub bin_lo_d: f64,
    /// Upper edge.
    pub bin_hi_d: f64,
    /// Samples.
    pub count: u64,
    /// Mean `u'`, m/s.
    pub mean_uf: f64,
    /// Mean `v'`, m/s.
    pub mean_vf: f64,
    /// rms `u'`, m/s.
    pub rms_uf: f64,
    /// rms `v'`, m/s.
    pub rms_vf: f64,
    /// Correlation of `u'` and `v'`.
    pub correlation: f64,
    /// `sqrt(mean σ_u²)` over the samples, m/s.
    pub target_sigma_u: f64,
    /// `sqrt(mean σ_v²)`, m/s.
    pub target_sigma_v: f64,
    /// Mean `R`.
    pub target_r: f64,
}

/// A row of `flow.csv`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FlowRow {
    /// `log` label or `pooled`.
    pub log: String,
    /// Cell index.
    pub cell: u64,
    /// Centre height above the bed-sphere centres, m.
    pub y_m: f64,
    /// The same in d.
    pub y_over_d: f64,
    /// Time-mean `U_seen`, m/s.
    pub u_mean_m_s: f64,
    /// Spread: sd of window means (per log) or between logs (pooled), m/s.
    pub u_sd_m_s: f64,
    /// Clear-water log law, m/s.
    pub u_log_m_s: f64,
    /// `U/u*`.
    pub u_over_u_star: f64,
    /// `U_log/u*`.
    pub u_log_over_u_star: f64,
    /// `1 − U/U_log`.
    pub reduction: f64,
}

fn fin(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// The per-log and pooled rows of `flow.csv` for the logs with a column.
pub fn flow_rows(logs: &[LogResult]) -> Vec<FlowRow> {
    let with: Vec<(&LogResult, &FlowAcc, FlowParams)> = logs
        .iter()
        .filter_map(|l| {
            let r = l.stage(Stage::Mpt)?;
            Some((l, r.flow.as_ref()?, l.flow_params?))
        })
        .filter(|(_, f, _)| f.messages > 0)
        .collect();
    let mut rows = Vec::new();
    let row = |log: &str, j: usize, y: f64, u: f64, sd: f64, p: &FlowParams| {
        let law = p.log_law(y);
        FlowRow {
            log: log.to_string(),
            cell: j as u64,
            y_m: y,
            y_over_d: y / p.run.d,
            u_mean_m_s: u,
            u_sd_m_s: sd,
            u_log_m_s: law,
            u_over_u_star: u / p.run.u_star,
            u_log_over_u_star: law / p.run.u_star,
            reduction: 1.0 - u / law,
        }
    };
    for (l, f, p) in &with {
        for j in 0..f.y.len() {
            rows.push(row(&l.label, j, f.y[j], f.mean_u(j), f.window_sd(j), p));
        }
    }
    if with.len() > 1 && with.iter().all(|(_, f, _)| f.y == with[0].1.y) {
        let (_, f0, p0) = &with[0];
        for j in 0..f0.y.len() {
            let (m, sd, _) = mean_sd(with.iter().map(|(_, f, _)| f.mean_u(j)));
            rows.push(row("pooled", j, f0.y[j], m, sd, p0));
        }
    }
    rows
}

/// Write `flow` (and `flow_windows`, `turbulence`) as CSV and Parquet when
/// a log has them; returns the tables written.
pub fn write_tables(
    dir: &Path,
    logs: &[LogResult],
) -> Result<Vec<(&'static str, DataFrame)>, AnalysisError> {
    use Kind::{Str, F64, U64};
    let mut out = Vec::new();
    let rows = flow_rows(logs);
    if !rows.is_empty() {
        let mut t = Table::new(
            "flow",
            &[
                ("log", Str),
                ("cell", U64),
                ("y_m", F64),
                ("y_over_d", F64),
                ("u_mean_m_s", F64),
                ("u_sd_m_s", F64),
                ("u_log_m_s", F64),
                ("u_over_u_star", F64),
                ("u_log_over_u_star", F64),
                ("reduction", F64),
            ],
        );
        for r in &rows {
            t.push(row![
                log = r.log.as_str(),
                cell = r.cell,
                y_m = r.y_m,
                y_over_d = r.y_over_d,
                u_mean_m_s = r.u_mean_m_s,
                u_sd_m_s = r.u_sd_m_s,
                u_log_m_s = r.u_log_m_s,
                u_over_u_star = r.u_over_u_star,
                u_log_over_u_star = r.u_log_over_u_star,
                reduction = r.reduction,
            ])?;
        }
        out.push(("flow", write(dir, t)?));
        out.push(("flow_windows", write(dir, window_table(logs)?)?));
    }
    let mut t = Table::new(
        "turbulence",
        &[
            ("stage", Str),
            ("log", Str),
            ("bin_lo_d", F64),
            ("bin_hi_d", F64),
            ("count", U64),
            ("mean_uf_m_s", F64),
            ("mean_vf_m_s", F64),
            ("rms_uf_m_s", F64),
            ("rms_vf_m_s", F64),
            ("correlation", F64),
            ("target_sigma_u_m_s", F64),
            ("target_sigma_v_m_s", F64),
            ("target_r", F64),
        ],
    );
    let mut any = false;
    for l in logs {
        for r in &l.stages {
            let Some(tb) = r.turbulence.as_ref() else {
                continue;
            };
            for i in 0..tb.bins.n {
                let w = tb.row(i);
                any = true;
                t.push(row![
                    stage = r.stage.name(),
                    log = l.label.as_str(),
                    bin_lo_d = w.bin_lo_d,
                    bin_hi_d = w.bin_hi_d,
                    count = w.count,
                    mean_uf_m_s = w.mean_uf,
                    mean_vf_m_s = w.mean_vf,
                    rms_uf_m_s = w.rms_uf,
                    rms_vf_m_s = w.rms_vf,
                    correlation = w.correlation,
                    target_sigma_u_m_s = w.target_sigma_u,
                    target_sigma_v_m_s = w.target_sigma_v,
                    target_r = w.target_r,
                ])?;
            }
        }
    }
    if any {
        out.push(("turbulence", write(dir, t)?));
    }
    Ok(out)
}

/// `flow_windows`: per log and window, the mean stress partition (its
/// convergence over windows).
fn window_table(logs: &[LogResult]) -> Result<Table, AnalysisError> {
    use Kind::{Str, F64, U64};
    let mut t = Table::new(
        "flow_windows",
        &[
            ("log", Str),
            ("window", U64),
            ("tau_wall_share", F64),
            ("drag_share", F64),
            ("sum", F64),
        ],
    );
    for l in logs {
        let (Some(f), Some(p)) = (
            l.stage(Stage::Mpt).and_then(|r| r.flow.as_ref()),
            l.flow_params,
        ) else {
            continue;
        };
        for w in &f.windows {
            let (a, b) = (
                w.mean(w.tau_wall) / p.bed_stress(),
                w.mean(w.drag) / p.bed_stress(),
            );
            t.push(row![
                log = l.label.as_str(),
                window = w.index,
                tau_wall_share = a,
                drag_share = b,
                sum = a + b,
            ])?;
        }
    }
    Ok(t)
}

/// The §14 scalars of a coupled stage in `summary.json`.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct FlowSummary {
    /// `/mpt/flow` messages averaged.
    pub messages: u64,
    /// Windows.
    pub windows: usize,
    /// Mean `τ_w/(ρu*²)`.
    pub tau_wall_share: Option<f64>,
    /// Mean `drag/(ρu*²)`.
    pub drag_share: Option<f64>,
    /// Their sum (1 at a steady state, to the column's momentum change).
    pub sum: Option<f64>,
    /// Standard deviation of the windows' `τ_w/(ρu*²)` (ddof = 1).
    pub tau_wall_share_window_sd: Option<f64>,
    /// Standard deviation of the windows' `drag/(ρu*²)`.
    pub drag_share_window_sd: Option<f64>,
    /// `1 − U/U_log` at a few heights `y/d` (nearest cell).
    pub reduction_at: Vec<(f64, Option<f64>)>,
}

/// Heights (y/d) at which the summary reports `1 − U/U_log`.
pub const REDUCTION_HEIGHTS: [f64; 5] = [1.0, 1.5, 2.0, 4.0, 8.0];

/// The §14 summary of a stage's column.
pub fn flow_summary(f: &FlowAcc, p: &FlowParams) -> FlowSummary {
    let (tau, drag) = f.mean_stresses();
    let b = p.bed_stress();
    let shares = |g: &dyn Fn(&FlowWindow) -> f64| mean_sd(f.windows.iter().map(|w| g(w) / b)).1;
    FlowSummary {
        messages: f.messages,
        windows: f.windows.len(),
        tau_wall_share: fin(tau / b),
        drag_share: fin(drag / b),
        sum: fin((tau + drag) / b),
        tau_wall_share_window_sd: fin(shares(&|w| w.mean(w.tau_wall))),
        drag_share_window_sd: fin(shares(&|w| w.mean(w.drag))),
        reduction_at: REDUCTION_HEIGHTS
            .iter()
            .map(|&h| {
                let y = h * p.run.d;
                let j =
                    f.y.iter()
                        .enumerate()
                        .min_by(|a, b| (a.1 - y).abs().total_cmp(&(b.1 - y).abs()))
                        .map(|x| x.0);
                (
                    h,
                    j.and_then(|j| fin(1.0 - f.mean_u(j) / p.log_law(f.y[j]))),
                )
            })
            .collect(),
    }
}

/// The §14 summary of a stage's fluctuations: rms over target, pooled over
/// the bins below 5 d with samples.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TurbulenceSummary {
    /// Samples with fluctuations.
    pub samples: u64,
    /// rms `u'` over all samples, m/s.
    pub rms_uf: Option<f64>,
    /// rms `v'` over all samples, m/s.
    pub rms_vf: Option<f64>,
    /// Below 5 d: rms `u'` / target σ_u.
    pub rms_uf_over_target_below_5d: Option<f64>,
    /// Below 5 d: rms `v'` / target σ_v.
    pub rms_vf_over_target_below_5d: Option<f64>,
    /// Below 5 d: correlation of `u'`, `v'`, and its target.
    pub correlation_below_5d: Option<f64>,
    /// Target `R` below 5 d.
    pub target_r_below_5d: Option<f64>,
}

/// The bins whose upper edge passes `keep`, as one bin.
fn merged_row(t: &TurbAcc, keep: impl Fn(f64) -> bool) -> TurbRow {
    let mut one = [0.0; 9];
    let chosen: Vec<usize> = (0..t.bins.n)
        .filter(|&i| keep(t.bins.edge(i + 1)))
        .collect();
    for &i in &chosen {
        for (o, x) in one.iter_mut().zip(&t.sums[i]) {
            *o += x;
        }
    }
    let lo = chosen.first().map_or(f64::NAN, |&i| t.bins.edge(i));
    let hi = chosen.last().map_or(f64::NAN, |&i| t.bins.edge(i + 1));
    row_of(one, lo, hi)
}

/// The §14 turbulence summary.
pub fn turbulence_summary(t: &TurbAcc) -> TurbulenceSummary {
    let all = merged_row(t, |_| true);
    let low = merged_row(t, |hi| hi <= 5.0 + 1e-9);
    TurbulenceSummary {
        samples: all.count,
        rms_uf: fin(all.rms_uf),
        rms_vf: fin(all.rms_vf),
        rms_uf_over_target_below_5d: fin(low.rms_uf / low.target_sigma_u),
        rms_vf_over_target_below_5d: fin(low.rms_vf / low.target_sigma_v),
        correlation_below_5d: fin(low.correlation),
        target_r_below_5d: fin(low.target_r),
    }
}
