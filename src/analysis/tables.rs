//! Tables: polars DataFrames written as CSV and Parquet.
//!
//! Every table has `stage` and `log` columns; `log` is the file name of a
//! log, or `pooled` for the pooled rows (present with more than one log),
//! which also carry the standard deviation between logs (ddof = 1) of the
//! per-bin values. Missing values (an empty bin, a single log) are null.
//!
//! | file | one row per |
//! |---|---|
//! | `profile` | height bin: count, p, mean/std of u and v, u/u_ref |
//! | `bed_impacts` | histogram bin of θ_in (deg), α (deg), v_out/u* |
//! | `collisions` | contact-height bin: count, density, Δv_up sum/mean/flux |
//! | `saltations` | saltation |
//! | `windows` | window: samples, mean u, q, L1 to previous and cumulative-to-final |
//! | `window_profiles` | window × height bin: count, p, mean u |
//! | `exchange_windows` | window of an exchange log (MODEL.md §16): mean N, q, θ_f, entrainments, depositions, blocked, capped |
//! | `exchange_n` | value of N of an exchange log: steps, fraction |
//! | `lives` | complete life of an exchange log: times, residence time, step length, short |
//! | `classes` | size class of a graded log's MPT stage (MODEL.md §18d): ⟨N_i⟩, q_i, shares, W_i* against Wilcock & Crowe, §16's exchange, hops |
//! | `class_pairs` | pair of size classes `i ≤ j` of a graded log: particle collisions |
//! | `class_profile` | size class × height bin of a graded log: p(y), u(y), heights in the log's d |
//!
//! The three `exchange_*`/`lives` tables are written only when a log is an
//! exchange log (`bed.exchange = "rate"`), per log (no pooled rows).
//!
//! The tables whose length grows with the log's (`saltations`, `windows`,
//! `window_profiles`) are streamed: built and written in batches of
//! `BATCH_ROWS` (8,192) rows from the replay's compact stores, so the analyser's
//! memory does not grow with the log.

use std::path::Path;

use polars::prelude::*;

use crate::analysis::accumulate::{l1_distance, mean, WindowRow};
use crate::analysis::pool::Pooled;
use crate::analysis::replay::StageResult;
use crate::analysis::spread::mean_sd;
use crate::analysis::table::{row, write, Kind, Streamed, Table};
use crate::analysis::{AnalysisError, LogResult, Options};

/// u/u_ref per bin (NaN when u_ref is unknown).
pub fn normalised(r: &StageResult, ref_height: f64) -> Vec<f64> {
    let p = &r.profile;
    let uref = p.u_at(ref_height).unwrap_or(f64::NAN);
    (0..p.bins.n).map(|i| p.mean_u(i) / uref).collect()
}

/// Per-bin spread between logs: (sd of p, sd of mean u, sd of u/u_ref).
pub fn bin_spread(logs: &[&StageResult], ref_height: f64) -> Vec<(f64, f64, f64)> {
    let Some(first) = logs.first() else {
        return Vec::new();
    };
    let norms: Vec<Vec<f64>> = logs.iter().map(|r| normalised(r, ref_height)).collect();
    (0..first.profile.bins.n)
        .map(|i| {
            (
                mean_sd(logs.iter().map(|r| r.profile.p(i))).1,
                mean_sd(logs.iter().map(|r| r.profile.mean_u(i))).1,
                mean_sd(norms.iter().map(|n| n[i])).1,
            )
        })
        .collect()
}

/// (stage, log label, result, per-bin spread between logs for pooled rows).
type Row<'a> = (
    &'a str,
    &'a str,
    &'a StageResult,
    Option<Vec<(f64, f64, f64)>>,
);

use Kind::{Bool, Str, F64, U64};

/// Writes all tables into `dir`; returns the frames of the small tables
/// (`profile`, `bed_impacts`, `collisions`). The ones that grow with the
/// log (`saltations`, `windows`, `window_profiles`) are streamed in batches
/// from the replay's stores and not returned.
pub fn write_all(
    dir: &Path,
    logs: &[LogResult],
    pooled: &[Pooled<'_>],
    o: &Options,
) -> Result<Vec<(&'static str, DataFrame)>, AnalysisError> {
    // (stage, label, result, spread) for every per-log and pooled stage.
    let mut rows: Vec<Row<'_>> = Vec::new();
    for l in logs {
        for r in &l.stages {
            rows.push((r.stage.name(), &l.label, r, None));
        }
    }
    if logs.len() > 1 {
        for p in pooled {
            rows.push((
                p.stage.name(),
                "pooled",
                &p.merged,
                Some(bin_spread(&p.logs, o.ref_height)),
            ));
        }
    }
    let out = vec![
        ("profile", write(dir, profile_table(&rows, o)?)?),
        ("bed_impacts", write(dir, bed_impacts_table(&rows)?)?),
        ("collisions", write(dir, collisions_table(&rows)?)?),
    ];
    write_saltations(dir, logs)?;
    write_windows(dir, logs)?;
    write_exchange(dir, logs)?;
    write_classes(dir, &rows)?;
    Ok(out)
}

/// The exchange tables of MODEL.md §16 (`exchange_windows`, `exchange_n`,
/// `lives`), written only when some log is an exchange log.
fn write_exchange(dir: &Path, logs: &[LogResult]) -> Result<(), AnalysisError> {
    let ex: Vec<(
        &str,
        &StageResult,
        &crate::analysis::exchange::ExchangeResult,
    )> = logs
        .iter()
        .flat_map(|l| {
            l.stages
                .iter()
                .filter_map(move |r| Some((l.label.as_str(), r, r.exchange.as_ref()?)))
        })
        .collect();
    if ex.is_empty() {
        return Ok(());
    }
    let mut w = Table::new(
        "exchange_windows",
        &[
            ("stage", Str),
            ("log", Str),
            ("window", U64),
            ("t_start_s", F64),
            ("t_end_s", F64),
            ("steps", U64),
            ("mean_n", F64),
            ("q_m2_s", F64),
            ("mean_theta_f", F64),
            ("entrainments", U64),
            ("depositions", U64),
            ("blocked", U64),
            ("capped", U64),
        ],
    );
    let mut nt = Table::new(
        "exchange_n",
        &[
            ("stage", Str),
            ("log", Str),
            ("n", U64),
            ("steps", U64),
            ("fraction", F64),
        ],
    );
    // graded logs (MODEL.md §18d): each life's size class too
    let graded = logs.iter().any(|l| l.grains.is_some());
    let mut cols = vec![
        ("stage", Str),
        ("log", Str),
        ("particle", U64),
        ("t_entrained_s", F64),
        ("t_deposited_s", F64),
        ("residence_s", F64),
        ("step_length_d", F64),
        ("bed_contacts", U64),
        ("shorter_than_one_saltation", Bool),
    ];
    if graded {
        cols.push(("class", U64));
    }
    let mut lt = Table::new("lives", &cols);
    for (label, r, x) in ex {
        let stage = r.stage.name();
        let spw = r.windows.steps_per_window;
        let qk = r.length.as_ref().map_or(f64::NAN, |l| {
            crate::formulas::transport_rate(r.run.d, 1.0, l.0)
        });
        for win in &x.windows {
            let t0 = ((r.k0 - 1) + win.index * spw) as f64 * r.run.dt;
            let k = win.steps as f64;
            w.push(row![
                stage = stage,
                log = label,
                window = win.index,
                t_start_s = t0,
                t_end_s = t0 + k * r.run.dt,
                steps = win.steps,
                mean_n = win.sum_n as f64 / k,
                q_m2_s = qk * win.sum_u / k,
                mean_theta_f = win.sum_theta / k,
                entrainments = win.entrainments,
                depositions = win.depositions,
                blocked = win.blocked,
                capped = win.capped,
            ])?;
        }
        for (n, &c) in x.n_hist.iter().enumerate() {
            nt.push(row![
                stage = stage,
                log = label,
                n = n as u64,
                steps = c,
                fraction = c as f64 / x.steps as f64,
            ])?;
        }
        for life in &x.lives {
            let mut cells = row![
                stage = stage,
                log = label,
                particle = u64::from(life.id),
                t_entrained_s = life.t_entrained,
                t_deposited_s = life.t_deposited,
                residence_s = life.residence(),
                step_length_d = life.step_length / r.run.d,
                bed_contacts = u64::from(life.contacts),
                shorter_than_one_saltation = life.short(),
            ]
            .to_vec();
            if graded {
                cells.extend(row![class = u64::from(life.class)]);
            }
            lt.push(&cells)?;
        }
    }
    write(dir, w)?;
    write(dir, nt)?;
    write(dir, lt)?;
    Ok(())
}

/// `classes` (MODEL.md §18d): one row per size class of each graded stage,
/// per log and pooled; written only when some stage is graded. Whether it
/// was written.
fn write_classes(dir: &Path, rows: &[Row<'_>]) -> Result<bool, AnalysisError> {
    let graded: Vec<(&str, &str, crate::analysis::classes::GradedSummary)> = rows
        .iter()
        .filter_map(|(stage, label, r, _)| {
            Some((*stage, *label, crate::analysis::classes::summary(r)?))
        })
        .collect();
    if graded.is_empty() {
        return Ok(false);
    }
    let mut t = Table::new(
        "classes",
        &[
            ("stage", Str),
            ("log", Str),
            ("class", U64),
            ("diameter_m", F64),
            ("size_ratio", F64),
            ("fraction", F64),
            ("n_mean", F64),
            ("q_m2_s", F64),
            ("share", F64),
            ("share_over_fraction", F64),
            ("w_star", F64),
            ("wc_phi", F64),
            ("tau_over_tau_rm", F64),
            ("wc_w_star", F64),
            ("wc_share_over_fraction", F64),
            ("w_star_over_wc", F64),
            ("u_star_coupled_m_s", F64),
            ("w_star_coupled", F64),
            ("wc_phi_coupled", F64),
            ("wc_w_star_coupled", F64),
            ("w_star_over_wc_coupled", F64),
            ("entrainments", U64),
            ("blocked", F64),
            ("capped", F64),
            ("depositions", U64),
            ("entrained_per_s", F64),
            ("blocked_fraction", F64),
            ("deposited_per_s", F64),
            ("lives", U64),
            ("residence_mean_s", F64),
            ("residence_median_s", F64),
            ("step_length_mean_d", F64),
            ("step_length_median_d", F64),
            ("hop_count", U64),
            ("hop_length_mean_d", F64),
            ("hop_height_mean_d", F64),
            ("hop_height_negative", U64),
            ("hop_duration_mean_s", F64),
            ("impacts", U64),
            ("stops", U64),
        ],
    );
    let or_nan = |x: Option<f64>| x.unwrap_or(f64::NAN);
    for (stage, label, g) in &graded {
        for c in &g.classes {
            let x = &c.exchange;
            t.push(row![
                stage = *stage,
                log = *label,
                class = c.class as u64,
                diameter_m = c.diameter_m,
                size_ratio = c.size_ratio,
                fraction = c.fraction,
                n_mean = c.n_mean,
                q_m2_s = c.q,
                share = c.share,
                share_over_fraction = c.share_over_fraction,
                w_star = c.w_star,
                wc_phi = c.wc_phi,
                tau_over_tau_rm = g.tau_over_tau_rm,
                wc_w_star = c.wc_w_star,
                wc_share_over_fraction = c.wc_share_over_fraction,
                w_star_over_wc = c.w_star_over_wc,
                u_star_coupled_m_s = or_nan(g.u_star_coupled),
                w_star_coupled = or_nan(c.w_star_coupled),
                wc_phi_coupled = or_nan(c.wc_phi_coupled),
                wc_w_star_coupled = or_nan(c.wc_w_star_coupled),
                w_star_over_wc_coupled = or_nan(c.w_star_over_wc_coupled),
                entrainments = x.entrainments.unwrap_or(0),
                blocked = or_nan(x.blocked.map(|b| b as f64)),
                capped = or_nan(x.capped.map(|b| b as f64)),
                depositions = x.depositions.unwrap_or(0),
                entrained_per_s = or_nan(x.entrained_per_s),
                blocked_fraction = or_nan(x.blocked_fraction),
                deposited_per_s = or_nan(x.deposited_per_s),
                lives = x.lives.unwrap_or(0) as u64,
                residence_mean_s = or_nan(x.residence_mean_s),
                residence_median_s = or_nan(x.residence_median_s),
                step_length_mean_d = or_nan(x.step_length_mean_d),
                step_length_median_d = or_nan(x.step_length_median_d),
                hop_count = c.hops.hop_count,
                hop_length_mean_d = or_nan(c.hops.hop_length_mean_d),
                hop_height_mean_d = or_nan(c.hops.hop_height_mean_d),
                hop_height_negative = c.hops.hop_height_negative,
                hop_duration_mean_s = or_nan(c.hops.hop_duration_mean_s),
                impacts = c.hops.impacts,
                stops = c.hops.stops,
            ])?;
        }
    }
    write(dir, t)?;
    let mut pairs = Table::new(
        "class_pairs",
        &[
            ("stage", Str),
            ("log", Str),
            ("class_i", U64),
            ("class_j", U64),
            ("diameter_i_m", F64),
            ("diameter_j_m", F64),
            ("count", U64),
            ("per_s", F64),
        ],
    );
    for (stage, label, g) in &graded {
        for p in &g.collisions_by_pair {
            pairs.push(row![
                stage = *stage,
                log = *label,
                class_i = p.i as u64,
                class_j = p.j as u64,
                diameter_i_m = g.classes[p.i].diameter_m,
                diameter_j_m = g.classes[p.j].diameter_m,
                count = p.count,
                per_s = or_nan(p.per_s),
            ])?;
        }
    }
    write(dir, pairs)?;
    write(dir, class_profile_table(rows)?)?;
    Ok(true)
}

/// `class_profile` (MODEL.md §18d): each class's `p(y)` and `u(y)`, one
/// row per graded stage, log, class and height bin; heights in the log's
/// `d` (`particle.diameter`, the nominal `d_m`) with the stage's bins and
/// origin, `p` normalised over the class's own samples.
fn class_profile_table(rows: &[Row<'_>]) -> Result<Table, AnalysisError> {
    let mut t = Table::new(
        "class_profile",
        &[
            ("stage", Str),
            ("log", Str),
            ("class", U64),
            ("diameter_m", F64),
            ("bin_lo_d_m", F64),
            ("bin_hi_d_m", F64),
            ("bin_centre_d_m", F64),
            ("count", U64),
            ("p_per_d_m", F64),
            ("mean_u_m_s", F64),
            ("std_u_m_s", F64),
            ("mean_v_m_s", F64),
        ],
    );
    for (stage, label, r, _) in rows {
        let Some(g) = &r.graded else { continue };
        for (c, p) in g.profiles.iter().enumerate() {
            for i in 0..p.bins.n {
                t.push(row![
                    stage = *stage,
                    log = *label,
                    class = c as u64,
                    diameter_m = g.sizes.diameters[c],
                    bin_lo_d_m = p.bins.edge(i),
                    bin_hi_d_m = p.bins.edge(i + 1),
                    bin_centre_d_m = p.bins.centre(i),
                    count = p.count[i],
                    p_per_d_m = p.p(i),
                    mean_u_m_s = p.mean_u(i),
                    std_u_m_s = p.std_u(i),
                    mean_v_m_s = p.mean_v(i),
                ])?;
            }
        }
    }
    Ok(t)
}

/// `profile`: one row per stage, log and height bin.
fn profile_table(rows: &[Row<'_>], o: &Options) -> Result<Table, AnalysisError> {
    let mut t = Table::new(
        "profile",
        &[
            ("stage", Str),
            ("log", Str),
            ("bin_lo_d", F64),
            ("bin_hi_d", F64),
            ("bin_centre_d", F64),
            ("count", U64),
            ("p_per_d", F64),
            ("mean_u_m_s", F64),
            ("std_u_m_s", F64),
            ("mean_v_m_s", F64),
            ("std_v_m_s", F64),
            ("u_over_u_ref", F64),
            ("p_sd_between_logs", F64),
            ("mean_u_sd_between_logs", F64),
            ("u_over_u_ref_sd_between_logs", F64),
        ],
    );
    for (stage, label, r, spread) in rows {
        let p = &r.profile;
        let norm = normalised(r, o.ref_height);
        for i in 0..p.bins.n {
            let (p_sd, u_sd, norm_sd) =
                spread
                    .as_ref()
                    .map(|s| s[i])
                    .unwrap_or((f64::NAN, f64::NAN, f64::NAN));
            t.push(row![
                stage = *stage,
                log = *label,
                bin_lo_d = p.bins.edge(i),
                bin_hi_d = p.bins.edge(i + 1),
                bin_centre_d = p.bins.centre(i),
                count = p.count[i],
                p_per_d = p.p(i),
                mean_u_m_s = p.mean_u(i),
                std_u_m_s = p.std_u(i),
                mean_v_m_s = p.mean_v(i),
                std_v_m_s = p.std_v(i),
                u_over_u_ref = norm[i],
                p_sd_between_logs = p_sd,
                mean_u_sd_between_logs = u_sd,
                u_over_u_ref_sd_between_logs = norm_sd,
            ])?;
        }
    }
    Ok(t)
}

/// `bed_impacts`: histograms of θ_in, α and v_out/u* per stage and log.
fn bed_impacts_table(rows: &[Row<'_>]) -> Result<Table, AnalysisError> {
    let mut t = Table::new(
        "bed_impacts",
        &[
            ("stage", Str),
            ("log", Str),
            ("quantity", Str),
            ("bin_lo", F64),
            ("bin_hi", F64),
            ("count", U64),
            ("density", F64),
        ],
    );
    for (stage, label, r, _) in rows {
        for (q, h) in [
            ("theta_in_deg", &r.bed.theta_in_deg),
            ("alpha_deg", &r.bed.alpha_deg),
            ("v_out_over_u_star", &r.bed.v_out_ustar),
        ] {
            for i in 0..h.bins.n {
                t.push(row![
                    stage = *stage,
                    log = *label,
                    quantity = q,
                    bin_lo = h.bins.edge(i),
                    bin_hi = h.bins.edge(i + 1),
                    count = h.count[i],
                    density = h.density(i),
                ])?;
            }
        }
    }
    Ok(t)
}

/// `collisions`: particle collisions by contact height (MPT only).
fn collisions_table(rows: &[Row<'_>]) -> Result<Table, AnalysisError> {
    let mut t = Table::new(
        "collisions",
        &[
            ("stage", Str),
            ("log", Str),
            ("bin_lo_d", F64),
            ("bin_hi_d", F64),
            ("bin_centre_d", F64),
            ("count", U64),
            ("density_per_d", F64),
            ("dv_up_sum_m_s", F64),
            ("dv_up_mean_m_s", F64),
            ("dv_up_flux_m_s2", F64),
        ],
    );
    for (stage, label, r, _) in rows {
        if r.stage != crate::log::topics::Stage::Mpt {
            continue;
        }
        let c = &r.coll;
        for i in 0..c.height.bins.n {
            t.push(row![
                stage = *stage,
                log = *label,
                bin_lo_d = c.height.bins.edge(i),
                bin_hi_d = c.height.bins.edge(i + 1),
                bin_centre_d = c.height.bins.centre(i),
                count = c.height.count[i],
                density_per_d = c.height.density(i),
                dv_up_sum_m_s = c.dv_up[i],
                dv_up_mean_m_s = mean(c.dv_up[i], c.height.count[i]),
                dv_up_flux_m_s2 = c.dv_up[i] / r.particle_seconds,
            ])?;
        }
    }
    Ok(t)
}

/// The error of a store walk: the callback's own error if it failed, else
/// the store's (reading its spill file), naming `file`.
fn walk_error(dir: &Path, file: &str, own: Option<AnalysisError>, what: String) -> AnalysisError {
    own.unwrap_or_else(|| AnalysisError::Output {
        path: dir.join(file).display().to_string(),
        what,
    })
}

/// `saltations`: one row per saltation, per log only (the pooled rows would
/// repeat them), streamed.
fn write_saltations(dir: &Path, logs: &[LogResult]) -> Result<(), AnalysisError> {
    // graded logs (MODEL.md §18d): each saltation's size class too
    let graded = logs.iter().any(|l| l.grains.is_some());
    let mut cols = vec![
        ("stage", Str),
        ("log", Str),
        ("particle", U64),
        ("t_start_s", F64),
        ("t_end_s", F64),
        ("duration_s", F64),
        ("length_d", F64),
        ("height_d", F64),
        ("ended_in_stop", Bool),
        ("started_after_stop", Bool),
        ("collisions", U64),
    ];
    if graded {
        cols.push(("class", U64));
    }
    let t = Table::new("saltations", &cols);
    let mut st = Streamed::new(dir, t);
    for l in logs {
        for r in &l.stages {
            let mut own = None;
            r.saltations
                .try_for_each(|s| {
                    let mut cells = row![
                        stage = r.stage.name(),
                        log = l.label.as_str(),
                        particle = u64::from(s.particle),
                        t_start_s = s.t_start,
                        t_end_s = s.t_end,
                        duration_s = s.duration(),
                        length_d = s.length,
                        height_d = s.height,
                        ended_in_stop = s.ended_in_stop,
                        started_after_stop = s.started_after_stop,
                        collisions = u64::from(s.collisions),
                    ]
                    .to_vec();
                    if graded {
                        cells.extend(row![class = u64::from(s.class)]);
                    }
                    st.table
                        .push(&cells)
                        .and_then(|_| st.maybe_flush())
                        .map_err(|e| {
                            let m = e.to_string();
                            own = Some(e);
                            m
                        })
                })
                .map_err(|what| walk_error(dir, "saltations.csv", own.take(), what))?;
        }
    }
    st.finish()
}

/// `windows` (one row per averaging window: samples, mean u, q, L1
/// distances) and `window_profiles` (window × height bin), streamed.
fn write_windows(dir: &Path, logs: &[LogResult]) -> Result<(), AnalysisError> {
    let t = Table::new(
        "windows",
        &[
            ("stage", Str),
            ("log", Str),
            ("window", U64),
            ("t_start_s", F64),
            ("t_end_s", F64),
            ("steps", U64),
            ("complete", Bool),
            ("samples", U64),
            ("mean_u_m_s", F64),
            ("q_m2_s", F64),
            ("l1_to_previous", F64),
            ("l1_cumulative_to_final", F64),
        ],
    );
    let tw = Table::new(
        "window_profiles",
        &[
            ("stage", Str),
            ("log", Str),
            ("window", U64),
            ("bin_centre_d", F64),
            ("count", U64),
            ("p_per_d", F64),
            ("mean_u_m_s", F64),
        ],
    );
    let mut t = Streamed::new(dir, t);
    let mut tw = Streamed::new(dir, tw);
    for l in logs {
        for r in &l.stages {
            let mut cum = vec![0u64; r.windows.bins.n];
            let mut cum_t = 0u64;
            let mut own = None;
            let res = r.windows.for_each_bins(|x, count, su| {
                for (c, n) in cum.iter_mut().zip(count) {
                    *c += n;
                }
                cum_t += x.total;
                let l1_cum = l1_distance(&cum, cum_t, &r.profile.count, r.profile.total);
                push_window(&mut t.table, &l.label, r, x, l1_cum)
                    .and_then(|_| push_window_bins(&mut tw.table, &l.label, r, x, count, su))
                    .and_then(|_| t.maybe_flush())
                    .and_then(|_| tw.maybe_flush())
                    .map_err(|e| {
                        let m = e.to_string();
                        own = Some(e);
                        m
                    })
            });
            res.map_err(|what| walk_error(dir, "window_profiles.csv", own.take(), what))?;
        }
    }
    t.finish()?;
    tw.finish()
}

/// One row of `windows`: window `x` of stage result `r` of log `log`, with
/// the L1 distance of its cumulative profile to the final one.
fn push_window(
    t: &mut Table,
    log: &str,
    r: &StageResult,
    x: &WindowRow,
    l1_cumulative: f64,
) -> Result<(), AnalysisError> {
    let spw = r.windows.steps_per_window;
    let t0 = ((r.k0 - 1) + x.index * spw) as f64 * r.run.dt;
    let mu = mean(x.sum_u, x.total);
    // q = (samples per step)·A3·d²·ū / L
    let q = match &r.length {
        Some((len, _)) => {
            crate::formulas::transport_rate(r.run.d, (x.total as f64 / x.steps as f64) * mu, *len)
        }
        None => f64::NAN,
    };
    t.push(row![
        stage = r.stage.name(),
        log = log,
        window = x.index,
        t_start_s = t0,
        t_end_s = t0 + x.steps as f64 * r.run.dt,
        steps = x.steps,
        complete = x.steps == spw,
        samples = x.total,
        mean_u_m_s = mu,
        q_m2_s = q,
        l1_to_previous = x.l1_to_previous.unwrap_or(f64::NAN),
        l1_cumulative_to_final = l1_cumulative,
    ])
}

/// The rows of `window_profiles` of window `x`: per-bin counts and Σu.
fn push_window_bins(
    t: &mut Table,
    log: &str,
    r: &StageResult,
    x: &WindowRow,
    count: &[u64],
    sum_u: &[f64],
) -> Result<(), AnalysisError> {
    let bins = &r.windows.bins;
    for (i, (&c, &s)) in count.iter().zip(sum_u).enumerate() {
        let p = if x.total == 0 {
            f64::NAN
        } else {
            c as f64 / x.total as f64 / bins.width
        };
        t.push(row![
            stage = r.stage.name(),
            log = log,
            window = x.index,
            bin_centre_d = bins.centre(i),
            count = c,
            p_per_d = p,
            mean_u_m_s = mean(s, c),
        ])?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_are_checked_by_name_and_type_and_kept_whole() {
        let mut t = Table::new("t", &[("a", F64), ("n", U64), ("s", Str), ("ok", Bool)]);
        t.push(row![a = 1.5, n = 2u64, s = "x", ok = true]).unwrap();
        t.push(row![a = f64::NAN, n = 3u64, s = "x", ok = false])
            .unwrap();
        // a misnamed, mistyped, missing or extra cell is refused whole
        let e = t
            .push(row![b = 1.0, n = 2u64, s = "x", ok = true])
            .unwrap_err();
        assert!(
            e.to_string().contains("cell `b`") && e.to_string().contains("t.csv"),
            "{e}"
        );
        let e = t
            .push(row![a = 1.0, n = 2.0, s = "x", ok = true])
            .unwrap_err();
        assert!(e.to_string().contains("column `n` (U64)"), "{e}");
        assert!(t.push(row![a = 1.0, n = 2u64, s = "x"]).is_err());
        assert!(t
            .push(row![a = 1.0, n = 2u64, s = "x", ok = true, z = 1.0])
            .is_err());
        assert_eq!(t.rows(), 2);
        let df = t.frame().unwrap();
        assert_eq!(df.shape(), (2, 4));
        let a = df.column("a").unwrap().f64().unwrap();
        // non-finite values are nulls
        assert_eq!((a.get(0), a.get(1)), (Some(1.5), None));
        let s = df.column("s").unwrap().str().unwrap();
        assert_eq!((s.get(0), s.get(1)), (Some("x"), Some("x")));
    }
}
