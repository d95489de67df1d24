//! Equation-level reference values (`tests/data/equations.json`, a copy of
//! `shared/vectors/equations.json`, computed by an independent
//! implementation of MODEL.md). Closed forms agree to 1e-12 relative, one
//! RK4 step to 1e-9, as the vectors' README states.

use bedload::config::Config;
use bedload::formulas::TransportFormula;
use bedload::physics::bed::{contact_envelope, hypothetical_plane_angle, stochastic_rebound};
use bedload::physics::collision::{collision_response, tangent_angle};
use bedload::physics::flow::Flow;
use bedload::physics::forces::settling_velocity;
use bedload::physics::free_flight::rk4_step;
use bedload::physics::grain::Kinematics;
use bedload::physics::stages::{size_control_volume, SizingRule};
use bedload::plan::Plan;
use nalgebra::Vector2;
use serde_json::Value;

use super::common::repo_file;

fn vectors() -> Value {
    let text = std::fs::read_to_string(repo_file("tests/data/equations.json")).expect("vectors");
    serde_json::from_str(&text).expect("json")
}

fn f(v: &Value, k: &str) -> f64 {
    v[k].as_f64()
        .unwrap_or_else(|| panic!("no number {k} in {v}"))
}

fn close(a: f64, b: f64, rel: f64, what: &str) {
    let tol = rel * b.abs().max(1e-300) + 1e-15;
    assert!(
        (a - b).abs() <= tol,
        "{what}: got {a}, expected {b} (rel tol {rel})"
    );
}

#[test]
fn log_law_matches_vectors() {
    let flow = Config::paper().flow();
    for row in vectors()["log_law_U"].as_array().unwrap() {
        close(flow.velocity(f(row, "y")), f(row, "U"), 1e-12, "U(y)");
    }
}

#[test]
fn contact_envelope_matches_vectors() {
    for row in vectors()["contact_envelope"].as_array().unwrap() {
        close(
            contact_envelope(f(row, "x"), 0.004),
            f(row, "y_c"),
            1e-12,
            "y_c(x)",
        );
    }
}

#[test]
fn eq5_matches_vectors() {
    for row in vectors()["eq5_alpha"].as_array().unwrap() {
        let a = hypothetical_plane_angle(f(row, "theta_in"), f(row, "xi"));
        let want = f(row, "alpha");
        assert!((a - want).abs() < 1e-12, "alpha({row}) = {a}");
    }
}

#[test]
fn bed_rebound_matches_vectors() {
    let p = Config::paper().params();
    for row in vectors()["bed_rebound"].as_array().unwrap() {
        let r = stochastic_rebound(
            &p,
            p.classes.reference(),
            f(row, "u_in"),
            f(row, "v_in"),
            f(row, "xi"),
        );
        close(r.theta_in, f(row, "theta_in"), 1e-12, "theta_in");
        close(r.alpha, f(row, "alpha"), 1e-12, "alpha");
        close(r.u_out, f(row, "u_out"), 1e-12, "u_out");
        close(r.v_out, f(row, "v_out"), 1e-12, "v_out");
        assert_eq!(r.continues, row["continues"].as_bool().unwrap(), "{row}");
    }
}

#[test]
fn particle_collision_matches_vectors() {
    for row in vectors()["particle_collision"].as_array().unwrap() {
        let phi = tangent_angle(f(row, "x1") - f(row, "x2"), f(row, "y1") - f(row, "y2"));
        close(phi, f(row, "phi"), 1e-12, "phi");
        let (v1, v2) = collision_response(
            phi,
            0.8,
            0.8,
            Vector2::new(f(row, "u1_in"), f(row, "v1_in")),
            Vector2::new(f(row, "u2_in"), f(row, "v2_in")),
        );
        // components that are round-off zeros in the vectors (~1e-17) are
        // compared absolutely
        for (got, key) in [
            (v1.x, "u1_out"),
            (v1.y, "v1_out"),
            (v2.x, "u2_out"),
            (v2.y, "v2_out"),
        ] {
            let want = f(row, key);
            assert!(
                (got - want).abs() <= 1e-12 * want.abs().max(1.0),
                "{key}: {got} vs {want}"
            );
        }
    }
}

#[test]
fn rk4_step_matches_vectors() {
    let cfg = Config::paper();
    let (p, flow) = (cfg.params(), cfg.flow());
    for row in vectors()["rk4_step"].as_array().unwrap() {
        let k = Kinematics {
            x: f(row, "x"),
            y: f(row, "y"),
            u: f(row, "u"),
            v: f(row, "v"),
        };
        let e = rk4_step(p.classes.reference(), &flow, &k, 0.002);
        close(e.x, f(row, "x1"), 1e-9, "x1");
        close(e.y, f(row, "y1"), 1e-9, "y1");
        close(e.u, f(row, "u1"), 1e-9, "u1");
        close(e.v, f(row, "v1"), 1e-9, "v1");
    }
}

#[test]
fn settling_velocity_of_the_paper_grain() {
    let w = settling_velocity(Config::paper().params().classes.reference());
    close(
        w,
        f(&vectors(), "settling_velocity_still_water"),
        1e-12,
        "settling velocity",
    );
    assert!((w - 0.45).abs() < 0.005, "about 0.45 m/s, got {w}");
}

#[test]
fn mpm_sizing_matches_vectors() {
    let v = vectors();
    let ex = &v["mpm_sizing_example"];
    let p = Config::paper().params();
    let rule = SizingRule {
        formula: TransportFormula::MeyerPeterMuller,
        tau_star: 0.16,
        nominal_length: f(ex, "L0"),
        n_particles: None,
        length: None,
    };
    let s = size_control_volume(&rule, &p, f(ex, "u_p_mean")).unwrap();
    close(s.q_star, f(ex, "q_star"), 1e-12, "q*");
    close(s.q_b, f(ex, "q_B"), 1e-12, "q_B");
    close(s.n_float, f(ex, "N_float"), 1e-12, "N float");
    assert_eq!(f64::from(s.n_particles), f(ex, "N"));
    assert_eq!(f64::from(s.n_bed), f(ex, "n_b"));
    close(s.length, f(ex, "L"), 1e-12, "L");
    close(s.implied_q_b, f(ex, "q_implied"), 1e-12, "implied q");
}
