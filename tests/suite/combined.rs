//! The combined model (MODEL.md §12–§13): the reference values of
//! `tests/data/combined.json` (a copy of `shared/vectors/combined.json`,
//! computed by an independent implementation), the coupled column against
//! clear water, the sum rule and the stress partition of real runs, the
//! Langevin process's statistics, and determinism.

use bedload::config::Config;
use bedload::log::topics::Stage;
use bedload::physics::column::{Column, ColumnGrid, SumRule};
use bedload::physics::coupling::{Coupling, FlowUpdate};
use bedload::physics::flow::Flow;
use bedload::physics::observer::Observer;
use bedload::physics::stages::{place_grains, run_stage, steps_in, Fluid};
use bedload::physics::system::{Grain, System};
use bedload::physics::turbulence::{memory, Langevin};
use bedload::plan::Plan;
use rand::SeedableRng;
use rand_pcg::Pcg64;
use serde_json::Value;

use super::common::{record_to_bytes, repo_file};

fn vectors() -> Value {
    let text = std::fs::read_to_string(repo_file("tests/data/combined.json")).expect("vectors");
    serde_json::from_str(&text).expect("json")
}

fn f(v: &Value, k: &str) -> f64 {
    v[k].as_f64()
        .unwrap_or_else(|| panic!("no number {k} in {v}"))
}

fn list(v: &Value, k: &str) -> Vec<f64> {
    v[k].as_array()
        .unwrap_or_else(|| panic!("no list {k}"))
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn close(a: f64, b: f64, rel: f64, what: &str) {
    let tol = rel * b.abs() + 1e-300;
    assert!(
        (a - b).abs() <= tol,
        "{what}: got {a}, expected {b} (rel tol {rel})"
    );
}

/// Round-off of the discrete sum rule, m²/s²: each row of the solve holds to
/// about ε·(1 + 2α)·U with α = ν_t·Δt_f/Δy² up to ≈ 900 in mid-depth, i.e.
/// ≈ 1e-14 per cell in the rate; over 302 cells, under 1e-12 (1e-10 of u*²).
const ROUND_OFF: f64 = 1.5e-12;

fn paper_grid() -> (Config, ColumnGrid) {
    let cfg = Config::paper();
    let g = cfg.column_grid();
    (cfg, g)
}

fn clear_column() -> Column {
    let (_, g) = paper_grid();
    let mut c = Column::new(g);
    c.set_clear_water();
    c
}

#[test]
fn grid_matches_vectors() {
    let (cfg, g) = paper_grid();
    let v = &vectors()["grid"];
    let y0 = cfg.flow().zero_level;
    close(y0, f(v, "y0"), 1e-12, "y0");
    close(g.z0, f(v, "z0"), 1e-12, "z0");
    close(g.height, f(v, "H"), 1e-12, "H");
    assert_eq!(g.n as f64, f(v, "n"), "n");
    close(g.dy, f(v, "dy"), 1e-12, "dy");
    close(g.driving, f(v, "G"), 1e-12, "G");
    close(
        y0 + g.centre(0),
        f(v, "first_centre_y"),
        1e-12,
        "first centre",
    );
    close(
        y0 + g.centre(g.n - 1),
        f(v, "last_centre_y"),
        1e-12,
        "last centre",
    );
}

#[test]
fn mixing_length_matches_vectors() {
    let (_, g) = paper_grid();
    let v = &vectors()["mixing_length"];
    for (z, l) in list(v, "z").into_iter().zip(list(v, "l_m")) {
        let got = g.mixing_length(z);
        assert!(
            (got - l).abs() <= 1e-12 * l.abs() + 1e-18,
            "l_m({z}) = {got}, expected {l}"
        );
    }
}

#[test]
fn clear_water_profile_matches_vectors() {
    let (_, g) = paper_grid();
    let c = clear_column();
    let v = &vectors()["clear_water"];
    let cells = list(v, "cells");
    for ((j, u), law) in cells.iter().zip(list(v, "U")).zip(list(v, "log_law")) {
        let j = *j as usize;
        close(c.u[j], u, 1e-9, &format!("U_clear[{j}]"));
        close(g.log_law(g.centre(j)), law, 1e-12, &format!("log law[{j}]"));
    }
    close(c.wall_stress(), f(v, "tau_wall_over_rho"), 1e-9, "τ_w/ρ");
    // largest deviation from the log law above 0.5 d
    let d = 0.004;
    let dev = (0..g.n)
        .filter(|&j| g.centre(j) > 0.5 * d)
        .map(|j| (1.0 - c.u[j] / g.log_law(g.centre(j))).abs())
        .fold(0.0, f64::max);
    close(
        dev,
        f(v, "max_rel_dev_from_log_law_above_half_d"),
        1e-6,
        "max deviation",
    );
}

#[test]
fn one_update_matches_vectors_and_the_sum_rule() {
    let mut c = clear_column();
    let v = &vectors()["one_update"];
    let mut source = vec![0.0; c.grid.n];
    for (k, s) in list(v, "F_cells_10_to_159").into_iter().enumerate() {
        source[10 + k] = s;
    }
    let rule: SumRule = c.update(&source, 0.01);
    for (j, u) in list(v, "cells").into_iter().zip(list(v, "U")) {
        close(c.u[j as usize], u, 1e-9, &format!("U[{j}]"));
    }
    close(rule.wall_stress, f(v, "tau_wall_over_rho"), 1e-9, "τ_w/ρ");
    close(
        rule.momentum_change,
        f(v, "sum_dU_dy_over_dt"),
        1e-9,
        "Σ ΔU·Δy/Δt_f",
    );
    close(
        rule.forcing,
        f(v, "G_H_minus_tau_minus_sum_F_dy"),
        1e-9,
        "G·H − τ_w/ρ − Σ F·Δy",
    );
    assert!(
        (rule.momentum_change - rule.forcing).abs() <= ROUND_OFF,
        "sum rule: {rule:?}"
    );
}

#[test]
fn sphere_fractions_match_vectors() {
    let (cfg, g) = paper_grid();
    let v = &vectors()["sphere_fractions"];
    let mut out = vec![0.0; g.n];
    let zc = f(v, "y_centre") - cfg.flow().zero_level;
    let (lo, hi) = g.spread_sphere(zc, 0.002, 1.0, &mut out);
    let cells = list(v, "cells");
    assert_eq!(
        (lo, hi),
        (cells[0] as usize, *cells.last().unwrap() as usize)
    );
    for (j, frac) in cells.into_iter().zip(list(v, "fraction")) {
        close(out[j as usize], frac, 1e-9, &format!("fraction[{j}]"));
    }
    let outside: f64 = out[..lo].iter().chain(&out[hi + 1..]).sum();
    assert_eq!(outside, 0.0);
}

#[test]
fn turbulence_parameters_match_vectors() {
    let cfg = Config::paper();
    let m = cfg.turbulence_model();
    for row in vectors()["turbulence"].as_array().unwrap() {
        let s = m.at_z(f(row, "z"));
        close(s.sigma_u, f(row, "sigma_u"), 1e-12, "σ_u");
        close(s.sigma_v, f(row, "sigma_v"), 1e-12, "σ_v");
        close(s.correlation, f(row, "R"), 1e-12, "R");
        close(s.time_scale, f(row, "T_L"), 1e-12, "T_L");
        close(memory(0.002, s.time_scale), f(row, "a"), 1e-12, "a");
    }
}

/// Collects every end-of-step state, every fluctuation and every column
/// update of a stage.
#[derive(Default)]
struct Collect {
    states: Vec<Vec<Grain>>,
    fluct: Vec<Vec<[f64; 2]>>,
    rules: Vec<(u64, SumRule)>,
    profiles: Vec<Vec<f64>>,
}

impl Observer for Collect {
    type Error = std::convert::Infallible;
    fn state(&mut self, sys: &System, _: u32) -> Result<(), Self::Error> {
        self.states.push(sys.grains.clone());
        Ok(())
    }
    fn fluctuations(&mut self, seen: &[[f64; 2]]) -> Result<(), Self::Error> {
        self.fluct.push(seen.to_vec());
        Ok(())
    }
    fn flow_update(&mut self, u: &FlowUpdate) -> Result<(), Self::Error> {
        self.rules.push((u.step, u.sum_rule));
        self.profiles.push(u.u());
        Ok(())
    }
}

/// The paper's MPT system after a 20 s SPT stage (seed 3), and its rng.
fn mpt_system(cfg: &Config) -> (System, Pcg64) {
    let plan = cfg.run_plan();
    let mut rng = Pcg64::seed_from_u64(3);
    let length = 47.0 * plan.params.diameter();
    let sys = plan.placed_system(20.0, 7, length, &mut rng).unwrap();
    (sys, rng)
}

fn coupled_fluid(cfg: &Config, source_factor: f64) -> Fluid {
    let mut fluid = Fluid::clear(cfg.flow());
    let mut c = Coupling::new(cfg.column_grid(), cfg.flow(), 5, 1000.0, 0.004);
    c.source_factor = source_factor;
    fluid.coupling = Some(c);
    fluid
}

fn run_mpt(cfg: &Config, fluid: &mut Fluid, seconds: f64) -> Collect {
    let (mut sys, mut rng) = mpt_system(cfg);
    let mut obs = Collect::default();
    let p = cfg.params();
    run_stage(
        &mut sys,
        &p,
        fluid,
        &mut rng,
        &mut obs,
        steps_in(seconds, cfg.time.dt),
        None,
    )
    .unwrap();
    obs
}

#[test]
fn coupling_without_drag_is_clear_water_bit_for_bit() {
    let cfg = Config::paper();
    let clear = run_mpt(&cfg, &mut Fluid::clear(cfg.flow()), 5.0);
    let mut zero = coupled_fluid(&cfg, 0.0);
    let no_drag = run_mpt(&cfg, &mut zero, 5.0);
    assert_eq!(clear.states.len(), no_drag.states.len());
    assert!(clear.states == no_drag.states, "trajectories differ");
    assert!(zero.coupling.unwrap().skipped_updates > 0);
    // the same run with the drag on does differ (so the comparison can fail)
    let with_drag = run_mpt(&cfg, &mut coupled_fluid(&cfg, 1.0), 5.0);
    assert!(clear.states != with_drag.states);
}

/// The largest `|a_j − b_j|` over the largest `|b_j|`.
fn relative_difference(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let diff = a
        .iter()
        .zip(b)
        .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()));
    diff / scale
}

/// Trace `sys` step by step in `fluid` and, after every step, spread each
/// grain's drag over the cells directly as MODEL §12 writes it (its
/// end-of-step state, the profile in force during the step, its
/// fluctuation; `ColumnGrid::spread_sphere`); at every update, compare the
/// mean of those with the update's `F`. Returns the updates compared and
/// the largest relative difference.
fn direct_spreading_against_the_updates(
    cfg: &Config,
    sys: &mut System,
    rng: &mut Pcg64,
    fluid: &mut Fluid,
    steps: u64,
) -> (usize, f64) {
    let p = cfg.params();
    let grid = cfg.column_grid();
    let (d, r) = (p.diameter(), 0.5 * p.diameter());
    let every = u64::from(cfg.flow.fluid_every);
    let mut direct = vec![0.0; grid.n];
    let (mut updates, mut worst) = (0, 0.0_f64);
    for _ in 0..steps {
        let before = fluid.coupling.as_ref().unwrap().profile.clone();
        run_stage(sys, &p, fluid, rng, &mut (), 1, None).unwrap();
        let fluct = fluid.turbulence.as_ref().map(|t| t.seen().to_vec());
        let per_cell = 1.0 / (sys.length * d * grid.dy);
        for (i, g) in sys.grains.iter().enumerate() {
            let k = g.kin;
            let [du, dv] = fluct.as_ref().map_or([0.0, 0.0], |f| f[i]);
            // MODEL §12: (U_f, V_f) = (U_seen(y) + u', v'), w = (U_f − u, V_f − v)
            let (wu, wv) = (before.velocity(k.y) + du - k.u, dv - k.v);
            let speed = (wu * wu + wv * wv).sqrt();
            // f/ρ = s·A3·d³·K·C_D·|w|·(U_f − u), C_D = C_D∞ + 24/Re
            let cd_speed = p.classes.reference().drag_coefficient_inf * speed
                + 24.0 * p.kinematic_viscosity / d;
            let f = p.density_ratio * std::f64::consts::PI / 6.0
                * d
                * d
                * d
                * p.classes.reference().motion.drag_factor
                * cd_speed
                * wu;
            let zc = k.y - cfg.flow().zero_level;
            grid.spread_sphere(zc, r, f * per_cell, &mut direct);
        }
        if sys.step % every == 0 {
            let mean: Vec<f64> = direct.iter().map(|v| v / every as f64).collect();
            let got = fluid.coupling.as_ref().unwrap().source();
            worst = worst.max(relative_difference(got, &mean));
            updates += 1;
            direct.iter_mut().for_each(|v| *v = 0.0);
        }
    }
    (updates, worst)
}

#[test]
fn every_update_spreads_the_source_as_section_12_does_grain_by_grain() {
    // the paper's 7 grains, coupled and combined (the fluctuations enter
    // the drag), 10 s: 1,000 updates each
    for preset in ["coupled", "combined"] {
        let cfg = Config::preset(preset).unwrap();
        let (mut sys, mut rng) = mpt_system(&cfg);
        let mut fluid = coupled_fluid(&cfg, 1.0);
        if preset == "combined" {
            let mut t = Langevin::new(cfg.turbulence_model(), 3);
            t.start_grains(sys.grains.iter().map(|g| g.kin.y));
            fluid.turbulence = Some(t);
        }
        let (updates, worst) =
            direct_spreading_against_the_updates(&cfg, &mut sys, &mut rng, &mut fluid, 5_000);
        eprintln!("{preset}: {updates} updates, largest relative difference {worst:e}");
        assert_eq!(updates, 1_000);
        assert!(worst <= 1e-12, "{preset}: relative difference {worst}");
    }
    // 400 grains over 400 d, 1 s: grains share the height intervals
    let cfg = Config::preset("coupled").unwrap();
    let p = cfg.params();
    let (_, mut rng) = mpt_system(&cfg);
    let pool: Vec<[f64; 3]> = (0..200)
        .map(|k| [0.004 * (1.0 + 0.02 * f64::from(k)), 0.8, 0.1])
        .collect();
    let length = 400.0 * p.diameter();
    let grains = place_grains(400, length, p.diameter(), &pool, &mut rng).unwrap();
    let mut sys = System {
        step: 0,
        dt: cfg.time.dt,
        length,
        grains,
    };
    let mut fluid = coupled_fluid(&cfg, 1.0);
    let (updates, worst) =
        direct_spreading_against_the_updates(&cfg, &mut sys, &mut rng, &mut fluid, 500);
    eprintln!("400 grains: {updates} updates, largest relative difference {worst:e}");
    assert_eq!(updates, 100);
    assert!(worst <= 1e-12, "400 grains: relative difference {worst}");
}

#[test]
fn coupled_profile_is_the_log_law_at_the_clear_state() {
    let cfg = Config::paper();
    let c = Coupling::new(cfg.column_grid(), cfg.flow(), 5, 1000.0, 0.004);
    let law = cfg.flow();
    for y in [0.0021, 0.004, 0.01, 0.03, 0.06, 0.1] {
        assert_eq!(c.profile.velocity(y), law.velocity(y), "y = {y}");
    }
}

#[test]
fn sum_rule_holds_on_every_update_of_a_coupled_run() {
    let cfg = Config::paper();
    let obs = run_mpt(&cfg, &mut coupled_fluid(&cfg, 1.0), 20.0);
    // step 0 plus one update every 5 steps
    assert_eq!(obs.rules.len(), 1 + steps_in(20.0, 0.002) as usize / 5);
    let u2 = cfg.flow.shear_velocity.powi(2);
    for (step, r) in obs.rules.iter().skip(1) {
        assert!(r.drag > 0.0, "no drag at step {step}");
        assert!(
            (r.momentum_change - r.forcing).abs() <= ROUND_OFF,
            "step {step}: {r:?}"
        );
        assert!(r.wall_stress > 0.5 * u2 && r.wall_stress < 1.01 * u2);
    }
    // the grains slow the flow near the bed
    let first = &obs.profiles[0];
    let last = obs.profiles.last().unwrap();
    assert!(last[20] < first[20] * 0.97, "{} vs {}", last[20], first[20]);
}

#[test]
fn stress_partition_of_a_coupled_paper_run_sums_to_one() {
    let cfg = Config::preset("coupled").unwrap();
    let (summary, _) = record_to_bytes(&cfg);
    let mpt = summary.mpt.unwrap();
    let flow = mpt.flow.expect("flow statistics");
    assert_eq!(flow.from_t, 20.0);
    assert_eq!(flow.updates, 8_000, "{flow:?}"); // 80 s at Δt_f = 0.01 s
    let sum = flow.fluid_share() + flow.grain_share();
    assert!((sum - 1.0).abs() < 0.03, "partition {flow:?}: sum {sum}");
    assert!(flow.grain_share() > 0.05, "{flow:?}");
}

#[test]
fn langevin_at_a_fixed_height_has_its_targets_and_memory() {
    let cfg = Config::paper();
    let m = cfg.turbulence_model();
    let y = m.zero_level + 0.004;
    let s = m.at_y(y);
    let a = memory(0.002, s.time_scale);
    let mut t = Langevin::new(m, 11);
    t.start_grains([y]);
    let n = 400_000usize;
    let (mut su, mut sv, mut suu, mut svv, mut suv) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut lag, mut s_rv, mut s_rv2) = (0.0, 0.0, 0.0);
    let mut prev_rv = t.normalised()[0][1];
    for _ in 0..n {
        t.advance(0.002, [y]);
        let [du, dv] = t.seen()[0];
        let rv = t.normalised()[0][1];
        su += du;
        sv += dv;
        suu += du * du;
        svv += dv * dv;
        suv += du * dv;
        lag += rv * prev_rv;
        s_rv += rv;
        s_rv2 += rv * rv;
        prev_rv = rv;
    }
    let nf = n as f64;
    let (mu, mv) = (su / nf, sv / nf);
    let var_u = suu / nf - mu * mu;
    let var_v = svv / nf - mv * mv;
    let r = (suv / nf - mu * mv) / (var_u * var_v).sqrt();
    // effective samples of an AR(1) series: n·(1 − a)/(1 + a) ≈ 44,000
    let n_eff = nf * (1.0 - a) / (1.0 + a);
    let tol_sigma = 4.0 / (2.0 * n_eff).sqrt(); // 4 standard errors of σ
    close(var_u.sqrt(), s.sigma_u, tol_sigma, "σ_u");
    close(var_v.sqrt(), s.sigma_v, tol_sigma, "σ_v");
    let tol_r = 4.0 * (1.0 - s.correlation.powi(2)) / n_eff.sqrt();
    assert!(
        (r - s.correlation).abs() < tol_r,
        "R = {r}, expected {}",
        s.correlation
    );
    // lag-one autocorrelation of r_v is a: the sample autocovariance over
    // the sample variance (Bartlett's standard error sqrt((1 − a²)/n);
    // the autocovariance alone, as if the variance were exactly 1, carries
    // the variance's own sampling error too, ≈ 5× larger here)
    let mean_rv = s_rv / nf;
    let rho1 = (lag / nf - mean_rv * mean_rv) / (s_rv2 / nf - mean_rv * mean_rv);
    let tol_a = 4.0 * ((1.0 - a * a) / nf).sqrt() * 2.0;
    assert!((rho1 - a).abs() < tol_a, "lag-one {rho1}, a = {a}");
}

#[test]
fn turbulence_none_draws_nothing_and_langevin_draws() {
    // "none": the fluid has no process, no fluctuations reach the observer
    let cfg = Config::paper();
    let clear = run_mpt(&cfg, &mut Fluid::clear(cfg.flow()), 1.0);
    assert!(clear.fluct.is_empty());
    let mut fluid = Fluid::clear(cfg.flow());
    let mut t = Langevin::new(cfg.turbulence_model(), 1);
    let (sys, _) = mpt_system(&cfg);
    t.start_grains(sys.grains.iter().map(|g| g.kin.y));
    fluid.turbulence = Some(t);
    let turbulent = run_mpt(&cfg, &mut fluid, 1.0);
    // the initial state plus every step
    assert_eq!(turbulent.fluct.len(), 1 + steps_in(1.0, 0.002) as usize);
    assert!(turbulent.states != clear.states);
}

#[test]
fn turbulent_and_coupled_logs_are_deterministic() {
    for preset in ["coupled", "turbulent", "combined"] {
        let mut cfg = Config::preset(preset).unwrap();
        cfg.spt.duration = 5.0;
        cfg.mpt.duration = 3.0;
        let (_, a) = record_to_bytes(&cfg);
        let (_, b) = record_to_bytes(&cfg);
        assert!(a == b, "{preset}: two recordings differ");
        cfg.seed = 2;
        let (_, c) = record_to_bytes(&cfg);
        assert!(a != c, "{preset}: seed has no effect");
    }
}

/// Record `cfg` to a temporary file and analyse it with `--skip skip`.
fn analyse_recorded(cfg: &Config, skip: f64) -> bedload::analysis::LogResult {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let (_, bytes) = record_to_bytes(cfg);
    std::fs::write(&path, bytes).unwrap();
    let o = bedload::analysis::Options {
        skip,
        ..bedload::analysis::Options::default()
    };
    bedload::analysis::analyse_log(&path, 0, &o, false).unwrap()
}

#[test]
fn logged_fluctuations_reproduce_their_targets_by_height() {
    // MODEL §14: below ≈ 5 d the fluctuations the grains carry follow §13
    let mut cfg = Config::preset("turbulent").unwrap();
    cfg.spt.duration = 20.0;
    cfg.mpt.duration = 200.0;
    let l = analyse_recorded(&cfg, 0.0);
    let t = l.stage(Stage::Mpt).unwrap().turbulence.as_ref().unwrap();
    let mut checked = 0;
    for i in 0..t.bins.n {
        let r = t.row(i);
        if r.bin_hi_d > 5.0 || r.count < 2_000 {
            continue;
        }
        // samples of a bin are correlated over ≈ T_L/Δt ≤ 10 steps of a
        // grain: 4 standard errors of an rms from count/10 independent ones
        let tol = 4.0 / (2.0 * r.count as f64 / 10.0).sqrt();
        for (what, got, want) in [
            ("σ_u", r.rms_uf, r.target_sigma_u),
            ("σ_v", r.rms_vf, r.target_sigma_v),
        ] {
            assert!(
                (got / want - 1.0).abs() < tol,
                "bin {}–{} d ({} samples): rms {what} {got} vs {want} (tol {tol})",
                r.bin_lo_d,
                r.bin_hi_d,
                r.count
            );
        }
        let tol_r = 4.0 * (1.0 - r.target_r.powi(2)) / (r.count as f64 / 10.0).sqrt();
        assert!(
            (r.correlation - r.target_r).abs() < tol_r,
            "bin {}–{} d: R {} vs {} (tol {tol_r})",
            r.bin_lo_d,
            r.bin_hi_d,
            r.correlation,
            r.target_r
        );
        checked += 1;
    }
    assert!(checked >= 8, "only {checked} bins checked");
}

#[test]
fn analyser_reports_the_flow_of_a_coupled_log() {
    let mut cfg = Config::preset("coupled").unwrap();
    cfg.spt.duration = 20.0;
    cfg.mpt.duration = 40.0;
    let l = analyse_recorded(&cfg, 20.0);
    let r = l.stage(Stage::Mpt).unwrap();
    let f = r.flow.as_ref().expect("flow accumulated");
    // 20 s after the skip, one message every 50 steps (0.1 s)
    assert_eq!(f.messages, 200);
    assert_eq!(f.windows.len(), 20);
    let p = l.flow_params.unwrap();
    let s = bedload::analysis::flow::flow_summary(f, &p);
    let sum = s.sum.unwrap();
    assert!((sum - 1.0).abs() < 0.05, "{s:?}");
    // the grains slow the flow in the saltation layer (MODEL §12: ≈ 12 %)
    let (_, red) = s.reduction_at[2];
    assert!(red.unwrap() > 0.03 && red.unwrap() < 0.3, "{s:?}");
    // clear-water logs have neither
    let mut clear = Config::paper();
    clear.spt.duration = 5.0;
    clear.mpt.duration = 2.0;
    let l = analyse_recorded(&clear, 0.0);
    let r = l.stage(Stage::Mpt).unwrap();
    assert!(r.flow.is_none() && r.turbulence.is_none());
}

#[test]
fn combined_options_are_validated_naming_the_field() {
    let bad = |overrides: &[&str], field: &str| {
        let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        let e = Config::build("paper", None, &o).unwrap_err().to_string();
        assert!(e.contains(&format!("`{field}`")), "{overrides:?}: {e}");
    };
    bad(&["log.flow_every=12"], "log.flow_every");
    bad(&["flow.fluid_every=0"], "flow.fluid_every");
    bad(&["flow.cells_per_d=1.5"], "flow.cells_per_d");
    bad(
        &["flow.coupling=two-way", "flow.cells_per_d=10000"],
        "flow.cells_per_d",
    );
    bad(
        &["flow.coupling=two-way", "flow.zero_level=0.02"],
        "flow.zero_level",
    );
    bad(&["flow.coupling=one-way"], "flow.coupling");
    bad(&["flow.turbulence=gusty"], "flow.turbulence");
    bad(&["fluid.density=0"], "fluid.density");
    // the same zero level is fine without coupling, and the presets are valid
    Config::build("paper", None, &["flow.zero_level=0.02".to_string()]).unwrap();
    for p in ["coupled", "turbulent", "combined"] {
        let c = Config::build(p, None, &[]).unwrap();
        assert!(c.to_commented_toml().contains("flow_every = 50"));
    }
}

#[test]
fn combined_log_messages_validate_against_their_schemas() {
    use bedload::log::schemas;
    let mut cfg = Config::preset("combined").unwrap();
    cfg.spt.duration = 2.0;
    cfg.mpt.duration = 1.0;
    let (_, bytes) = record_to_bytes(&cfg);
    let validators: std::collections::BTreeMap<&str, jsonschema::Validator> = schemas::ALL
        .iter()
        .map(|(n, b)| {
            let s: Value = serde_json::from_slice(b).unwrap();
            (*n, jsonschema::validator_for(&s).unwrap())
        })
        .collect();
    let (mut flows, mut scenes, mut states) = (0, 0, 0);
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let name = &m.channel.schema.as_ref().unwrap().name;
        let value: Value = if m.channel.message_encoding == "json" {
            serde_json::from_slice(&m.data).unwrap()
        } else {
            rmp_serde::from_slice(&m.data).unwrap()
        };
        if let Err(e) = validators[name.as_str()].validate(&value) {
            panic!("{} does not validate against {name}: {e}", m.channel.topic);
        }
        match m.channel.topic.as_str() {
            "/mpt/flow" => {
                flows += 1;
                let n = value["y"].as_array().unwrap().len();
                assert_eq!(n, 302);
                assert_eq!(value["u"].as_array().unwrap().len(), n);
                assert_eq!(value["f"].as_array().unwrap().len(), n);
            }
            "/mpt/scene/flow" => scenes += 1,
            "/mpt/state" | "/spt/state" => {
                states += 1;
                let n = value["id"].as_array().unwrap().len();
                assert_eq!(value["uf"].as_array().unwrap().len(), n);
                assert_eq!(value["vf"].as_array().unwrap().len(), n);
            }
            _ => {}
        }
    }
    // step 0 and every 50 steps of 500
    assert_eq!(flows, 11);
    assert_eq!(scenes, 11);
    assert_eq!(states, 1001 + 501);
}
