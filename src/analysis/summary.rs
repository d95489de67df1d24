//! `summary.json`: every scalar statistic of MODEL.md §11 for each stage,
//! per log and pooled, with provenance (input files and sizes, format
//! version, the run's config and sizing as recorded, every analysis option,
//! the software version).

use std::collections::BTreeMap;

use serde::Serialize;

use crate::analysis::pool::Pooled;
use crate::analysis::replay::StageResult;
use crate::analysis::spread::mean_sd;
use crate::analysis::{LogResult, Options};
use crate::log::metadata::MetaRecord;

/// Serialises NaN and infinities as `null`.
fn num(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// Mean, median and maximum.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Mmm {
    /// Mean.
    pub mean: Option<f64>,
    /// Median.
    pub median: Option<f64>,
    /// Maximum.
    pub max: Option<f64>,
}

impl Mmm {
    fn of((a, b, c): (f64, f64, f64)) -> Mmm {
        Mmm {
            mean: num(a),
            median: num(b),
            max: num(c),
        }
    }
}

/// The scalars of one stage.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct StageSummary {
    /// Samples (particle × state).
    pub samples: u64,
    /// Analysed steps.
    pub steps: u64,
    /// Analysed duration T, s.
    pub duration_s: Option<f64>,
    /// Time of the first and last analysed state, s.
    pub t_first_s: Option<f64>,
    /// Time of the last analysed state, s.
    pub t_last_s: Option<f64>,
    /// Mean particles per step, N.
    pub n_particles: Option<f64>,
    /// L, m.
    pub length_m: Option<f64>,
    /// Where L came from.
    pub length_source: Option<String>,
    /// Fraction of samples outside the height range.
    pub fraction_outside_range: Option<f64>,
    /// Samples below the range.
    pub samples_below_range: u64,
    /// Samples above the range.
    pub samples_above_range: u64,
    /// Σ p·Δ over the bins (1 − fraction outside).
    pub sum_p_delta: Option<f64>,
    /// Mean height of the samples, d.
    pub mean_height_d: Option<f64>,
    /// Highest sample, d.
    pub max_height_d: Option<f64>,
    /// Mean u, m/s.
    pub mean_u: Option<f64>,
    /// Standard deviation of u (population), m/s.
    pub std_u: Option<f64>,
    /// Mean v, m/s.
    pub mean_v: Option<f64>,
    /// Mean u at the reference height, m/s.
    pub u_ref: Option<f64>,
    /// Transport rate q = N·A3·d²·mean(u)/L, m²/s.
    pub q: Option<f64>,
    /// q_B used for sizing (bedload.sizing), m²/s.
    pub q_b_sizing: Option<f64>,
    /// q / q_B.
    pub q_over_q_b: Option<f64>,
    /// Bed impacts.
    pub impacts: u64,
    /// Impacts per particle per second, 1/s.
    pub impacts_per_particle_per_s: Option<f64>,
    /// Fraction of impacts ending in a stop.
    pub stop_fraction: Option<f64>,
    /// Pick-ups.
    pub pickups: u64,
    /// Mean θ_in, degrees.
    pub mean_theta_in_deg: Option<f64>,
    /// Mean α, degrees.
    pub mean_alpha_deg: Option<f64>,
    /// Mean v_out, m/s.
    pub mean_v_out: Option<f64>,
    /// Particle collisions.
    pub collisions: u64,
    /// Collisions per particle per second, 2·count/(N·T), 1/s.
    pub collisions_per_particle_per_s: Option<f64>,
    /// Mean contact height, d.
    pub mean_contact_height_d: Option<f64>,
    /// Mean Δv_up of the upper grain per collision, m/s.
    pub mean_dv_up: Option<f64>,
    /// Fraction of collisions with Δv_up > 0.
    pub fraction_dv_up_positive: Option<f64>,
    /// Upward momentum flux by collisions, ΣΔv_up/(N·T), m/s².
    pub dv_up_flux: Option<f64>,
    /// Fraction of steps with multi > 0.
    pub fraction_steps_multi: Option<f64>,
    /// Largest multi.
    pub max_multi: u32,
    /// Saltations.
    pub saltations: usize,
    /// Saltations ending in a stop.
    pub saltations_ended_in_stop: usize,
    /// Saltation length, d.
    pub saltation_length_d: Mmm,
    /// Saltation height, d.
    pub saltation_height_d: Mmm,
    /// Saltation duration, s.
    pub saltation_duration_s: Mmm,
    /// Windows (including an incomplete last one).
    pub windows: usize,
    /// Complete windows.
    pub windows_complete: usize,
    /// L1 distance of the last two complete consecutive windows' p.
    pub window_l1_last: Option<f64>,
    /// Mean L1 distance of consecutive complete windows.
    pub window_l1_mean: Option<f64>,
    /// Steps missing between states.
    pub step_gaps: u64,
    /// The coupled column (MODEL.md §14; coupled runs only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub flow: Option<crate::analysis::flow::FlowSummary>,
    /// The fluctuations (MODEL.md §14; turbulent runs only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub turbulence: Option<crate::analysis::flow::TurbulenceSummary>,
    /// Entrainment and deposition (MODEL.md §16; exchange logs only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub exchange: Option<crate::analysis::exchange::ExchangeSummary>,
    /// The shear lift over the samples (MODEL.md §17a; logs with the lift on).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lift: Option<crate::analysis::lift::LiftSummary>,
    /// Per size class (MODEL.md §18d; the MPT stage of graded logs only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub graded: Option<crate::analysis::classes::GradedSummary>,
}

/// Consecutive-window L1 distances (complete windows only), in order.
pub fn window_l1(r: &StageResult) -> Vec<(u64, f64)> {
    r.windows
        .rows
        .iter()
        .filter_map(|x| Some((x.index, x.l1_to_previous?)))
        .collect()
}

/// The scalars of a stage; `q_b` from the sizing, `q_override` replaces q
/// (the pooled q is the mean of the logs' q).
pub fn stage_summary(
    r: &StageResult,
    o: &Options,
    q_b: Option<f64>,
    q_override: Option<f64>,
) -> StageSummary {
    let p = &r.profile;
    let ps = r.particle_seconds;
    let rate = |c: f64| num(if ps > 0.0 { c / ps } else { f64::NAN });
    let mean = crate::analysis::accumulate::mean;
    let q = q_override.or_else(|| r.q());
    let l1 = window_l1(r);
    let sal = |f: &dyn Fn(&crate::analysis::saltation::Saltation) -> f64| {
        Mmm::of(r.saltations.mean_median_max(f))
    };
    let n_complete = r.windows.complete();
    StageSummary {
        samples: p.total,
        steps: r.steps,
        duration_s: num(r.duration),
        t_first_s: num(r.t_first),
        t_last_s: num(r.t_last),
        n_particles: num(r.n_mean()),
        length_m: r.length.as_ref().map(|x| x.0),
        length_source: r.length.as_ref().map(|x| x.1.clone()),
        fraction_outside_range: num(p.outside_fraction()),
        samples_below_range: p.below,
        samples_above_range: p.above,
        sum_p_delta: num((0..p.bins.n).map(|i| p.p(i) * p.bins.width).sum()),
        mean_height_d: num(mean(p.sum_h, p.total)),
        max_height_d: num(p.max_h),
        mean_u: num(p.mean_u_all()),
        std_u: num(crate::analysis::accumulate::std(p.sum_u, p.sum_uu, p.total)),
        mean_v: num(mean(p.sum_v, p.total)),
        u_ref: p.u_at(o.ref_height),
        q,
        q_b_sizing: q_b,
        q_over_q_b: match (q, q_b) {
            (Some(q), Some(b)) if b != 0.0 => Some(q / b),
            _ => None,
        },
        impacts: r.bed.impacts,
        impacts_per_particle_per_s: rate(r.bed.impacts as f64),
        stop_fraction: num(r.bed.stop_fraction()),
        pickups: r.bed.pickups,
        mean_theta_in_deg: num(mean(r.bed.sum_theta, r.bed.impacts).to_degrees()),
        mean_alpha_deg: num(mean(r.bed.sum_alpha, r.bed.impacts).to_degrees()),
        mean_v_out: num(mean(r.bed.sum_v_out, r.bed.impacts)),
        collisions: r.coll.count,
        collisions_per_particle_per_s: rate(2.0 * r.coll.count as f64),
        mean_contact_height_d: num(mean(r.coll.sum_height, r.coll.count)),
        mean_dv_up: num(mean(r.coll.sum_dv_up, r.coll.count)),
        fraction_dv_up_positive: num(mean(r.coll.n_dv_up_positive as f64, r.coll.count)),
        dv_up_flux: rate(r.coll.sum_dv_up),
        fraction_steps_multi: num(mean(r.coll.steps_multi as f64, r.steps)),
        max_multi: r.coll.max_multi,
        saltations: r.saltations.len(),
        saltations_ended_in_stop: r.saltations.ended_in_stop(),
        saltation_length_d: sal(&|s| s.length),
        saltation_height_d: sal(&|s| s.height),
        saltation_duration_s: sal(&|s| s.duration()),
        windows: r.windows.rows.len(),
        windows_complete: n_complete,
        window_l1_last: l1.last().and_then(|x| num(x.1)),
        window_l1_mean: num(mean(l1.iter().map(|x| x.1).sum(), l1.len() as u64)),
        step_gaps: r.step_gaps,
        flow: r
            .flow
            .as_ref()
            .zip(r.flow_params.as_ref())
            .filter(|(f, _)| f.messages > 0)
            .map(|(f, p)| crate::analysis::flow::flow_summary(f, p)),
        turbulence: r
            .turbulence
            .as_ref()
            .map(crate::analysis::flow::turbulence_summary),
        exchange: r.exchange.as_ref().map(|x| {
            crate::analysis::exchange::summary(x, r.run.dt, r.length.as_ref().map(|l| l.0))
        }),
        lift: r.lift.as_ref().map(crate::analysis::lift::LiftAcc::summary),
        graded: crate::analysis::classes::summary(r),
    }
}

/// Provenance and results of one log.
#[derive(Debug, Clone, Serialize)]
pub struct LogSummary {
    /// Label used in tables and figures.
    pub label: String,
    /// Input path.
    pub path: String,
    /// File size, bytes.
    pub file_bytes: u64,
    /// Header library.
    pub library: Option<String>,
    /// Format version.
    pub format: String,
    /// Software that recorded it.
    pub software: String,
    /// Seed.
    pub seed: String,
    /// Preset.
    pub preset: String,
    /// The recorded config.
    pub config: serde_json::Value,
    /// `bedload.sizing` as recorded.
    pub sizing: Option<BTreeMap<String, String>>,
    /// `bedload.stage.*` as recorded.
    pub stage_metadata: BTreeMap<&'static str, BTreeMap<String, String>>,
    /// Whether the log is cut (results are partial).
    pub partial: bool,
    /// Where it is cut.
    pub truncation: Option<serde_json::Value>,
    /// Warnings.
    pub warnings: Vec<String>,
    /// Per stage.
    pub stages: BTreeMap<&'static str, StageSummary>,
    /// The input's absolute path (symlinks resolved).
    pub absolute_path: Option<String>,
    /// The file's modification time, s since the Unix epoch.
    pub modified_unix_s: Option<f64>,
    /// For a log of a sweep manifest: the manifest and the row it comes from.
    pub manifest: Option<serde_json::Value>,
    /// A complete file of a run that ended early (stopped, failed,
    /// repaired): where, and why; its results are partial.
    pub run_ended_early: Option<crate::log::ended::EarlyEnd>,
}

/// Mean and spread of a scalar across logs.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Spread {
    /// Mean across logs.
    pub mean: Option<f64>,
    /// Sample standard deviation across logs (ddof = 1).
    pub sd: Option<f64>,
    /// Logs with a value.
    pub n: usize,
}

/// A pooled stage: scalars of the pooled samples and the spread of key scalars.
#[derive(Debug, Clone, Serialize)]
pub struct PooledSummary {
    /// Logs pooled.
    pub logs: usize,
    /// Scalars of the pooled samples and events (q: mean of the logs' q).
    pub pooled: StageSummary,
    /// Spread between logs of the main scalars.
    pub between_logs: BTreeMap<&'static str, Spread>,
}

/// The whole `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// `bedload <version>` of the analyser.
    pub software: String,
    /// Log format version read.
    pub format: &'static str,
    /// Every analysis option.
    pub options: Options,
    /// Whether any input is truncated.
    pub partial: bool,
    /// Per log.
    pub logs: Vec<LogSummary>,
    /// Pooled over logs, per stage (present with more than one log).
    pub pooled: BTreeMap<&'static str, PooledSummary>,
    /// What the derived quantities mean.
    pub definitions: BTreeMap<&'static str, &'static str>,
}

/// The definition of the per-class statistics (MODEL.md §18d).
const GRADED_DEFINITION: &str = "MODEL.md 18d, graded logs (bedload.grains), MPT stage: per class n_mean = samples_i / steps, q_i = (pi/6) d_i^2 sum_i(u) / (L steps), and the stage's q = sum of q_i; share p_i = q_i / sum q; W_i* = (s-1) g q_i / (F_i' u*^3) against Wilcock & Crowe (2003) at rho u*^2 (and at the coupled sqrt(tau_w/rho) of the column's mean wall stress); pooled only over logs of the same bed row; per class MODEL.md 16's exchange (entrainments and depositions by the events' class, blocked and capped from the states' blocked_class and capped_class, per second of the span; lives by their entrainment's class, step lengths in d_i), hops (saltations of the class's grains: length in d_i, height = (apex - (d_i + d_m')/2) / d_i, negative heights kept and counted), impacts, stops; collisions_by_pair counts each collision under (min, max) of its two classes; counters = bedload.end's MODEL.md 18b counters";

/// The definition of a `--by class` analysis (MODEL.md §18d).
const BY_CLASS_DEFINITION: &str = "--by class: the grains of one size class of a graded log (options.class) analysed as a log of one class of diameter d = d_i: heights, bins and lengths in d_i, saltation heights above a mean-size crest ((apex - (d_i + d_m')/2) / d_i), q = (pi/6) d_i^2 sum(u) / L, the class's entrainments, blocked and capped candidates and n_b = n_i, the pick-up formula at theta_i with theta_c xi_i; collision statistics over collisions of two grains of the class; MPT stage only";

fn definitions() -> BTreeMap<&'static str, &'static str> {
    BTreeMap::from([
        ("sample", "one particle in one state message with step >= k0 = floor(skip/dt)+1 (step 0 never)"),
        ("height", "centre y / d minus the origin's offset (centres 0, crest 0.5, zero-level 0.5 - zero_level)"),
        ("p", "samples in bin / all samples of the stage / bin width in d"),
        ("std", "population standard deviation (ddof = 0) of the samples in a bin"),
        ("u_ref", "mean u at the reference height, linear between the two bin centres around it"),
        ("rates", "count / (N*T) with N*T = samples * dt; collisions count twice (2*count/(N*T))"),
        ("dv_up", "per particle collision, v_out - v_in of the grain with the higher centre at contact (tie: j), m/s; flux = sum / (N*T)"),
        ("saltation", "bed contact to next bed contact of one particle; first partial and last open ones not counted; height = max centre y (samples, contacts, collisions) - d"),
        ("window_l1", "sum over bins of |p_w - p_(w-1)| * width for consecutive complete windows"),
        ("q", "N * (pi/6) * d^2 * mean(u) / L; pooled: mean of the logs' q"),
        ("between_logs", "mean and sample standard deviation (ddof = 1) of the per-log values"),
        ("flow", "MODEL.md 14, coupled runs: /mpt/flow messages after --skip; tau_wall_share = mean tau_w/(rho u*^2), drag_share = mean grain drag/(rho u*^2); reduction_at = 1 - U_seen/U_log at [y/d, value] (nearest cell)"),
        ("lift", "MODEL.md 17a, logs with flow.lift on: a_L = K*C_L*(w_T^2 - w_B^2) at each sample's (y, u, uf) from the logged config's log law (+ the latest /mpt/flow deviation, coupled); mean a_L/G_y, fractions below 0 and above G_y; exact = /mpt/flow logged at every column update"),
        ("turbulence", "MODEL.md 14, turbulent runs: rms of uf, vf over the samples; below_5d: bins with upper edge <= 5 d pooled, against sqrt(mean sigma^2) and mean R of MODEL.md 13 at the samples' end-of-step heights"),
    ])
}

/// Builds the summary.
pub fn build(logs: &[LogResult], pooled: &[Pooled<'_>], o: &Options) -> Summary {
    let log_summaries: Vec<LogSummary> = logs.iter().map(|l| log_summary(l, o)).collect();
    let mut pooled_map = BTreeMap::new();
    if logs.len() > 1 {
        for p in pooled {
            pooled_map.insert(p.stage.name(), pooled_summary(p, &log_summaries, o));
        }
    }
    Summary {
        software: format!("bedload {}", env!("CARGO_PKG_VERSION")),
        format: crate::log::topics::FORMAT_VERSION,
        options: o.clone(),
        partial: logs.iter().any(|l| l.truncation.is_some()),
        logs: log_summaries,
        pooled: pooled_map,
        definitions: {
            let mut d = definitions();
            if logs.iter().any(|l| l.grains.is_some()) {
                // graded logs only, so that a one-class summary is unchanged
                d.insert("graded", GRADED_DEFINITION);
            }
            if o.class.is_some() {
                d.insert("by_class", BY_CLASS_DEFINITION);
            }
            d
        },
    }
}

/// One log: provenance, truncation, warnings and each stage's scalars.
fn log_summary(l: &LogResult, o: &Options) -> LogSummary {
    LogSummary {
        label: l.label.clone(),
        path: l.path.display().to_string(),
        file_bytes: l.file_len,
        library: l.library.clone(),
        format: l.run.format.clone().unwrap_or_default(),
        software: l.run.software.clone().unwrap_or_default(),
        seed: l.run.seed.clone().unwrap_or_default(),
        preset: l.run.preset.clone().unwrap_or_default(),
        config: l.run.config_json(),
        sizing: l.sizing.as_ref().map(MetaRecord::to_map),
        stage_metadata: l.stage_meta.iter().map(|(k, r)| (*k, r.to_map())).collect(),
        partial: l.truncation.is_some(),
        truncation: l.truncation.as_ref().map(|t| {
            serde_json::json!({
                "offset": t.offset,
                "file_bytes": t.file_len,
                "what": t.what,
                "last_time_s": t.last_log_time.iter().map(|(k, v)| (k.to_string(), *v as f64 * 1e-9)).collect::<BTreeMap<_, _>>(),
            })
        }),
        warnings: l.warnings.clone(),
        stages: l
            .stages
            .iter()
            .map(|r| {
                (
                    r.stage.name(),
                    stage_summary(r, o, l.sizing_q_b(), None),
                )
            })
            .collect(),
        absolute_path: None,
        modified_unix_s: None,
        manifest: None,
        run_ended_early: None,
    }
}

/// A pooled stage: its scalars over every log's samples, and the spread of
/// the per-log scalars between logs.
fn pooled_summary(p: &Pooled<'_>, logs: &[LogSummary], o: &Options) -> PooledSummary {
    let per_log: Vec<&StageSummary> = logs
        .iter()
        .filter_map(|l| l.stages.get(p.stage.name()))
        .collect();
    let spread = |f: &dyn Fn(&StageSummary) -> Option<f64>| {
        let (m, sd, n) = mean_sd(per_log.iter().filter_map(|s| f(s)));
        Spread {
            mean: num(m),
            sd: num(sd),
            n,
        }
    };
    let q_mean = spread(&|s| s.q).mean;
    let q_b = spread(&|s| s.q_b_sizing).mean;
    type Of = dyn Fn(&StageSummary) -> Option<f64>;
    let scalars: [(&'static str, &Of); 10] = [
        ("mean_u", &|s| s.mean_u),
        ("u_ref", &|s| s.u_ref),
        ("q", &|s| s.q),
        ("mean_height_d", &|s| s.mean_height_d),
        ("impacts_per_particle_per_s", &|s| {
            s.impacts_per_particle_per_s
        }),
        ("stop_fraction", &|s| s.stop_fraction),
        ("collisions_per_particle_per_s", &|s| {
            s.collisions_per_particle_per_s
        }),
        ("saltation_length_mean_d", &|s| s.saltation_length_d.mean),
        ("saltation_height_mean_d", &|s| s.saltation_height_d.mean),
        ("fraction_steps_multi", &|s| s.fraction_steps_multi),
    ];
    let mut between: BTreeMap<&'static str, Spread> =
        scalars.iter().map(|(k, f)| (*k, spread(*f))).collect();
    if per_log.iter().any(|s| s.flow.is_some()) {
        // MODEL §14: the stress partition between logs
        let share = |f: fn(&crate::analysis::flow::FlowSummary) -> Option<f64>| {
            move |s: &StageSummary| s.flow.as_ref().and_then(f)
        };
        between.insert("tau_wall_share", spread(&share(|f| f.tau_wall_share)));
        between.insert("drag_share", spread(&share(|f| f.drag_share)));
        between.insert("stress_sum", spread(&share(|f| f.sum)));
    }
    PooledSummary {
        logs: p.logs.len(),
        pooled: stage_summary(&p.merged, o, q_b, q_mean),
        between_logs: between,
    }
}
