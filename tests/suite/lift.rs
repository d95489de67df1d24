//! Shear lift and transitional roughness (MODEL.md §17): the reference
//! values of `tests/data/lift.json` (a copy of `shared/vectors/lift.json`,
//! computed by an independent implementation), the sign rule, the lift with
//! coupling and turbulence, the column's wall with `k_s'`, the options'
//! validation and what a log made with them records.

use bedload::config::{Config, LiftModel, RoughnessRegime};
use bedload::physics::column::Column;
use bedload::physics::coupling::Coupling;
use bedload::physics::flow::{Flow, FluidSeen, WithFluctuations};
use bedload::physics::forces::{acceleration, lift, FluidSample};
use bedload::physics::grain::{GrainClass, Kinematics};
use bedload::physics::system::{Grain, System};
use bedload::plan::Plan;
use serde_json::Value;

use super::common::{record_to_bytes, repo_file, short_config};

fn vectors() -> Value {
    let text = std::fs::read_to_string(repo_file("tests/data/lift.json")).expect("vectors");
    serde_json::from_str(&text).expect("json")
}

fn f(v: &Value, k: &str) -> f64 {
    v[k].as_f64()
        .unwrap_or_else(|| panic!("no number {k} in {v}"))
}

fn close(a: f64, b: f64, rel: f64, what: &str) {
    let tol = rel * b.abs().max(1e-300);
    assert!(
        (a - b).abs() <= tol,
        "{what}: got {a}, expected {b} (rel tol {rel})"
    );
}

/// The paper preset with the lift on (C_L as given).
fn paper_with_lift(c_l: f64) -> Config {
    let mut c = Config::paper();
    c.flow.lift = LiftModel::WibergSmith;
    c.flow.lift_coefficient = Some(c_l);
    c
}

fn class(cfg: &Config) -> GrainClass {
    *cfg.params().classes.reference()
}

fn state(y: f64, u: f64) -> Kinematics {
    Kinematics {
        x: 0.0,
        y,
        u,
        v: 0.0,
    }
}

#[test]
fn lift_acceleration_matches_every_point_of_the_vectors() {
    let v = vectors();
    let pre = &v["preset"];
    let cfg = paper_with_lift(f(pre, "lift_coefficient"));
    let (c, flow) = (class(&cfg), cfg.flow());
    close(c.motion.drag_factor, f(pre, "K"), 1e-12, "K");
    close(c.motion.gravity_y, f(pre, "G_y"), 1e-12, "G_y");
    close(flow.zero_level, f(pre, "y0"), 1e-12, "y0");
    close(
        flow.zero_level + flow.roughness_length(),
        f(pre, "log_law_zero_y"),
        1e-12,
        "the log law's zero",
    );
    let points = v["lift"].as_array().unwrap();
    assert!(points.len() >= 20, "{} points", points.len());
    for p in points {
        let k = state(f(p, "y"), f(p, "u"));
        let s = flow.sample(&c, k.y);
        let (top, bottom) = s.top_bottom.expect("the lift's heights are sampled");
        let at = format!(
            "y = {} d, u = {} u*",
            f(p, "y_over_d"),
            f(p, "u_over_u_star")
        );
        close(top, f(p, "U_f_top"), 1e-12, &format!("U_f top at {at}"));
        close(
            bottom,
            f(p, "U_f_bottom"),
            1e-12,
            &format!("U_f bottom at {at}"),
        );
        let a = lift(&c, &s, &k).unwrap();
        close(a, f(p, "lift_acceleration"), 1e-12, &format!("a_L at {at}"));
        close(
            a / c.motion.gravity_y,
            f(p, "lift_over_G_y"),
            1e-12,
            &format!("a_L/G_y at {at}"),
        );
        // and the sum of the terms carries it, vertically only
        let (ax, ay) = acceleration(&c, &s, &k);
        let mut off = c;
        off.lift_factor = None;
        let (ax0, ay0) = acceleration(&off, &FluidSample::at_centre(s.u, s.v), &k);
        assert_eq!(ax, ax0, "the lift has no streamwise part ({at})");
        close(ay - ay0, a, 1e-9, &format!("dv/dt gains a_L at {at}"));
    }
}

#[test]
fn the_lift_pushes_towards_the_faster_side_and_a_fast_grain_down() {
    let cfg = paper_with_lift(0.2);
    let (c, flow) = (class(&cfg), cfg.flow());
    let d = c.diameter;
    for y in [1.0 * d, 1.5 * d, 3.0 * d] {
        let s = flow.sample(&c, y);
        let (top, bottom) = s.top_bottom.unwrap();
        assert!(top > bottom, "the log law grows upward");
        let mean = 0.5 * (top + bottom);
        // w_T² − w_B² = (U_T − U_B)·(U_T + U_B − 2u): the sign of (mean − u)
        for u in [0.0, 0.5 * mean, 0.999 * mean] {
            assert!(
                lift(&c, &s, &state(y, u)).unwrap() > 0.0,
                "y = {y}, u = {u}"
            );
        }
        for u in [1.001 * mean, 1.5 * mean, 3.0 * mean] {
            assert!(
                lift(&c, &s, &state(y, u)).unwrap() < 0.0,
                "y = {y}, u = {u}"
            );
        }
        assert!(lift(&c, &s, &state(y, mean)).unwrap().abs() < 1e-12);
        // upstream grains (u < 0) are lifted too: nothing is clipped
        assert!(lift(&c, &s, &state(y, -0.3)).unwrap() > 0.0);
    }
}

/// A flow that is the same at every height.
struct Uniform(f64);

impl Flow for Uniform {
    fn velocity(&self, _: f64) -> f64 {
        self.0
    }
}

#[test]
fn there_is_no_lift_in_uniform_flow() {
    let cfg = paper_with_lift(0.2);
    let c = class(&cfg);
    let mut off = c;
    off.lift_factor = None;
    for u_f in [0.0, 0.4, 1.3] {
        for (y, u) in [(0.004, 0.0), (0.006, 0.9), (0.02, -0.2)] {
            let k = state(y, u);
            let s = Uniform(u_f).sample(&c, y);
            assert_eq!(lift(&c, &s, &k), Some(0.0), "U = {u_f}, y = {y}, u = {u}");
            assert_eq!(
                acceleration(&c, &s, &k),
                acceleration(&off, &Uniform(u_f).sample(&off, y), &k)
            );
        }
    }
    // above the free surface the log law is constant: no lift either
    let flow = cfg.flow();
    let y = flow.zero_level + flow.depth + c.diameter;
    assert_eq!(lift(&c, &flow.sample(&c, y), &state(y, 0.3)), Some(0.0));
    // and with the lift off the flow does not sample the top and bottom
    assert_eq!(flow.sample(&off, 0.005).top_bottom, None);
}

#[test]
fn turbulence_adds_the_same_u_prime_at_top_and_bottom_and_v_prime_not_at_all() {
    // MODEL §17a: the grain's u' is added at both heights, so it changes
    // w_T² − w_B² by the cross term 2·u'·(U_f,T − U_f,B) only; V and v'
    // play no part
    let cfg = paper_with_lift(0.2);
    let (c, law) = (class(&cfg), cfg.flow());
    let (y, u) = (1.5 * c.diameter, 0.6);
    let k = state(y, u);
    let clear = law.sample(&c, y);
    let (top, bottom) = clear.top_bottom.unwrap();
    let a0 = lift(&c, &clear, &k).unwrap();
    for (du, dv) in [(0.05, 0.0), (-0.08, 0.03), (0.2, -0.1)] {
        let fl = [[du, dv]];
        let seen = WithFluctuations {
            profile: &law,
            fluctuations: &fl,
        };
        let s = seen.seen_by(0).sample(&c, y);
        let (t, b) = s.top_bottom.unwrap();
        assert_eq!((t, b), (top + du, bottom + du));
        let a = lift(&c, &s, &k).unwrap();
        let cross = c.lift_factor.unwrap() * 2.0 * du * (top - bottom);
        close(a - a0, cross, 1e-9, &format!("u' = {du}"));
        // v' changes nothing of the lift
        let fl_no_v = [[du, 0.0]];
        let seen_no_v = WithFluctuations {
            profile: &law,
            fluctuations: &fl_no_v,
        };
        assert_eq!(lift(&c, &seen_no_v.seen_by(0).sample(&c, y), &k), Some(a));
    }
}

#[test]
fn coupled_lift_sees_the_column_deviation_unclipped_below_the_log_laws_zero() {
    // MODEL §17a: coupled, U_f(y') = U_log(y') + ΔU(y'), ΔU held at the
    // first centre's value below it (negative near the bed), not clipped
    let mut cfg = paper_with_lift(0.2);
    cfg.flow.coupling = bedload::config::CouplingMode::TwoWay;
    let p = cfg.params();
    let c = *p.classes.reference();
    let d = c.diameter;
    let law = cfg.flow();
    let mut coupling = Coupling::new(cfg.column_grid(), law, 1, cfg.fluid.density, d);
    // a layer of slow grains near the bed slows the column there
    let grains = (0..40)
        .map(|i| {
            Grain::new(
                i,
                Kinematics {
                    x: f64::from(i) * 1.2 * d,
                    y: d + 0.1 * d * f64::from(i % 5),
                    u: 0.1,
                    v: 0.0,
                },
            )
        })
        .collect();
    let sys = System {
        step: 0,
        dt: cfg.time.dt,
        length: 47.0 * d,
        grains,
    };
    for step in 1..=20 {
        coupling.add_step_source(&sys, &p, None);
        coupling.after_step(step, cfg.time.dt);
    }
    let profile = &coupling.profile;
    let grid = cfg.column_grid();
    let first = law.zero_level + grid.centre(0);
    let dev_first = profile.velocity(first) - law.velocity(first);
    assert!(
        dev_first < 0.0,
        "the grains slow the column: ΔU_0 = {dev_first}"
    );
    // a grain low enough that its bottom lies below the log law's zero
    let y = law.zero_level + 0.5 * d + 0.01 * d;
    let s = profile.seen_by(0).sample(&c, y);
    let (top, bottom) = s.top_bottom.unwrap();
    assert!(y - 0.5 * d < law.zero_level + law.roughness_length());
    assert_eq!(law.velocity(y - 0.5 * d), 0.0);
    close(
        bottom,
        dev_first,
        1e-12,
        "U_f at the bottom, below the zero",
    );
    assert!(bottom < 0.0, "not clipped: {bottom}");
    close(
        top,
        law.velocity(y + 0.5 * d) + (profile.velocity(y + 0.5 * d) - law.velocity(y + 0.5 * d)),
        1e-12,
        "U_f at the top",
    );
    // the lift is that of the coupled velocities, not of clear water
    let k = state(y, 0.2);
    let a = lift(&c, &s, &k).unwrap();
    let (wt, wb) = (top - k.u, bottom - k.u);
    close(
        a,
        c.lift_factor.unwrap() * (wt * wt - wb * wb),
        1e-12,
        "coupled a_L",
    );
    let a_clear = lift(&c, &law.sample(&c, y), &k).unwrap();
    assert!(
        (a - a_clear).abs() > 1e-3 * a_clear.abs(),
        "{a} vs {a_clear}"
    );
}

/// The paper case at `d`, `θ` with `k_s = d` (the atlas's scaled case).
fn scaled_case(d: f64, theta: f64, regime: RoughnessRegime) -> Config {
    let mut o = vec![
        format!("particle.diameter={d}"),
        format!("scaled.shields={theta}"),
    ];
    if regime == RoughnessRegime::Transitional {
        o.push("flow.roughness=\"transitional\"".into());
    }
    Config::build("scaled", None, &o).unwrap()
}

#[test]
fn transitional_roughness_matches_the_vectors_in_the_law_and_the_column_wall() {
    let v = vectors();
    for case in v["transitional"].as_array().unwrap() {
        let name = case["case"].as_str().unwrap();
        let (rough, trans) = if name.starts_with("paper") {
            let mut t = Config::paper();
            t.flow.roughness = RoughnessRegime::Transitional;
            (Config::paper(), t)
        } else {
            let (d, theta) = (f(case, "d"), f(case, "theta"));
            (
                scaled_case(d, theta, RoughnessRegime::Rough),
                scaled_case(d, theta, RoughnessRegime::Transitional),
            )
        };
        close(rough.flow.shear_velocity, f(case, "u_star"), 1e-12, name);
        close(rough.roughness_reynolds(), f(case, "k_s_plus"), 1e-12, name);
        close(trans.roughness_reynolds(), f(case, "k_s_plus"), 1e-12, name);
        assert_eq!(
            rough.effective_roughness_height(),
            rough.flow.roughness_height
        );
        close(
            trans.effective_roughness_height(),
            f(case, "k_s_eff"),
            1e-12,
            name,
        );
        let d = rough.particle.diameter;
        close(
            rough.flow().velocity(d),
            f(case, "U_at_y_d_rough"),
            1e-12,
            name,
        );
        close(
            trans.flow().velocity(d),
            f(case, "U_at_y_d_transitional"),
            1e-12,
            name,
        );
        close(
            rough.column_grid().z0,
            f(case, "column_wall_z0_rough"),
            1e-12,
            name,
        );
        close(
            trans.column_grid().z0,
            f(case, "column_wall_z0_transitional"),
            1e-12,
            name,
        );
        let law = trans.flow();
        close(
            law.zero_level + law.roughness_length(),
            f(case, "log_law_zero_y_transitional"),
            1e-12,
            name,
        );
    }
}

#[test]
fn the_column_without_grains_is_steady_at_the_transitional_law() {
    // MODEL §17b: the wall z0 = k_s'·exp(−κ·A_r), so the clear column and
    // the coupled profile are the law in force, to the grid, as in §12
    let cfg = scaled_case(0.0005, 0.06, RoughnessRegime::Transitional);
    let rough = scaled_case(0.0005, 0.06, RoughnessRegime::Rough);
    let g = cfg.column_grid();
    let law = cfg.flow();
    let mut col = Column::new(g);
    col.set_clear_water();
    let d = cfg.particle.diameter;
    let y0 = law.zero_level;
    let mut worst = 0.0_f64;
    let mut shift = 0.0_f64;
    for j in 0..g.n {
        let y = y0 + g.centre(j);
        // the column's own log law is the transitional one
        close(
            g.log_law(g.centre(j)),
            law.log_law(y),
            1e-12,
            "the column's law",
        );
        if g.centre(j) > 0.5 * d {
            worst = worst.max((col.u[j] / law.velocity(y) - 1.0).abs());
            shift = shift.max((col.u[j] / rough.flow().velocity(y) - 1.0).abs());
        }
    }
    // the same agreement with the law in force as the paper's column has
    // (under 1 % above 0.5 d), and far from the fully rough law
    assert!(
        worst < 0.01,
        "the clear column is {worst} from the transitional law"
    );
    assert!(shift > 0.02, "and {shift} from the fully rough law");
    // one update without source leaves it where it is
    let before = col.u.clone();
    col.update(&vec![0.0; g.n], 0.05);
    for (j, (&now, &was)) in col.u.iter().zip(&before).enumerate() {
        assert!((now - was).abs() <= 1e-12 * was.abs(), "U[{j}]");
    }
    let u_star = cfg.flow.shear_velocity;
    assert!((col.wall_stress() - u_star * u_star).abs() < 1e-12 * u_star * u_star);
    // and the coupled profile at the clear state is the law in force
    let coupling = Coupling::new(g, law, 5, 1000.0, d);
    for y in [0.0003, 0.0005, 0.001, 0.004] {
        assert_eq!(coupling.profile.velocity(y), law.velocity(y), "y = {y}");
    }
}

#[test]
fn the_options_are_validated_naming_the_field() {
    let bad = |overrides: &[&str], field: &str| {
        let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        let e = Config::build("paper", None, &o).unwrap_err().to_string();
        assert!(e.contains(&format!("`{field}`")), "{overrides:?}: {e}");
    };
    bad(&["flow.lift=\"saffman\""], "flow.lift");
    bad(&["flow.roughness=\"smooth\""], "flow.roughness");
    bad(
        &["flow.lift=\"wiberg-smith\"", "flow.lift_coefficient=-0.1"],
        "flow.lift_coefficient",
    );
    bad(&["flow.lift_coefficient=nan"], "flow.lift_coefficient");
    bad(&["flow.lift_coefficient=inf"], "flow.lift_coefficient");
    // a programmatic config is checked as well
    let mut c = paper_with_lift(f64::INFINITY);
    assert!(c
        .validate()
        .unwrap_err()
        .to_string()
        .contains("flow.lift_coefficient"));
    c.flow.lift_coefficient = Some(0.3);
    c.validate().unwrap();
    // on, the coefficient is written into the config
    let on = Config::build("paper", None, &["flow.lift=\"wiberg-smith\"".to_string()]).unwrap();
    assert_eq!(on.flow.lift_coefficient, Some(0.2));
    assert_eq!(on.lift_coefficient(), Some(0.2));
    let off = Config::paper();
    assert_eq!(
        (off.flow.lift_coefficient, off.lift_coefficient()),
        (None, None)
    );
    // both off in every preset
    for (name, _) in bedload::config::PRESETS {
        let p = Config::preset(name).unwrap();
        assert_eq!(p.flow.lift, LiftModel::None, "{name}");
        assert_eq!(p.flow.roughness, RoughnessRegime::Rough, "{name}");
        assert_eq!(p.flow.lift_coefficient, None, "{name}");
    }
}

#[test]
fn the_recorder_warns_for_a_rough_law_below_k_s_plus_70() {
    let small = scaled_case(0.0005, 0.06, RoughnessRegime::Rough);
    let w = small.roughness_warning().expect("k_s+ = 10.8 < 70");
    assert!(w.contains("k_s+") && w.contains("10.8"), "{w}");
    assert!(scaled_case(0.0005, 0.06, RoughnessRegime::Transitional)
        .roughness_warning()
        .is_none());
    assert!(Config::paper().roughness_warning().is_none(), "k_s+ = 464");
}

/// The recorded config of a log.
fn logged_config(bytes: &[u8]) -> Value {
    let summary = mcap::Summary::read(bytes).unwrap().expect("summary");
    let idx = summary
        .metadata_indexes
        .iter()
        .find(|i| i.name == "bedload.run")
        .expect("bedload.run");
    let md = mcap::read::metadata(bytes, idx).unwrap();
    serde_json::from_str(&md.metadata["config"]).unwrap()
}

#[test]
fn a_log_records_the_options_and_a_paper_log_has_none_of_them() {
    let mut cfg = short_config(2.0, 1.0, 5);
    let (_, plain) = record_to_bytes(&cfg);
    let flow = &logged_config(&plain)["flow"];
    for k in ["lift", "lift_coefficient", "roughness"] {
        assert!(flow.get(k).is_none(), "{k} in a log without the options");
    }
    cfg.flow.lift = LiftModel::WibergSmith;
    cfg.flow.lift_coefficient = Some(0.2);
    cfg.flow.roughness = RoughnessRegime::Transitional;
    let (summary, bytes) = record_to_bytes(&cfg);
    assert!(summary.completed());
    let flow = &logged_config(&bytes)["flow"];
    assert_eq!(flow["lift"], "wiberg-smith");
    assert_eq!(flow["lift_coefficient"], 0.2);
    assert_eq!(flow["roughness"], "transitional");
    // the options change the physics (and so the log)
    assert_ne!(
        super::pin::physics_digest(&plain),
        super::pin::physics_digest(&bytes)
    );
}

fn analyse_recorded(cfg: &Config) -> bedload::analysis::LogResult {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let (_, bytes) = record_to_bytes(cfg);
    std::fs::write(&path, bytes).unwrap();
    let o = bedload::analysis::Options::default();
    bedload::analysis::analyse_log(&path, 0, &o, false).unwrap()
}

#[test]
fn the_analyser_measures_the_lift_against_the_weight_of_a_coupled_turbulent_lift_run() {
    // MODEL §17a: the lift table is there when the log's config has the
    // lift on, and exact when /mpt/flow is logged at every column update
    let plain = analyse_recorded(&short_config(2.0, 1.0, 4));
    assert!(plain.stages.iter().all(|s| s.lift.is_none()));
    let mut cfg = short_config(2.0, 2.0, 4);
    cfg.flow.lift = LiftModel::WibergSmith;
    cfg.flow.lift_coefficient = Some(0.2);
    cfg.flow.coupling = bedload::config::CouplingMode::TwoWay;
    cfg.flow.turbulence = bedload::config::TurbulenceMode::Langevin;
    cfg.log.flow_every = cfg.flow.fluid_every;
    let r = analyse_recorded(&cfg);
    for s in &r.stages {
        let l = s.lift.as_ref().expect("a lift table per stage");
        assert!(l.exact, "{:?}", s.stage);
        let sum = l.summary();
        assert_eq!(sum.samples, s.samples());
        // the grains mostly feel an upward lift well below their weight
        assert!(
            sum.mean_lift_over_g_y > 0.0 && sum.mean_lift_over_g_y < 1.0,
            "{:?}: {sum:?}",
            s.stage
        );
        assert!(
            sum.fraction_negative > 0.0 && sum.fraction_negative < 0.5,
            "{sum:?}"
        );
    }
    // logged more sparsely, the coupled stage's table says it is not exact
    cfg.log.flow_every = 10 * cfg.flow.fluid_every;
    let r = analyse_recorded(&cfg);
    let mpt = r.stage(bedload::Stage::Mpt).unwrap();
    assert!(!mpt.lift.as_ref().unwrap().exact);
    let spt = r.stage(bedload::Stage::Spt).unwrap();
    assert!(spt.lift.as_ref().unwrap().exact, "clear water in SPT");
}
