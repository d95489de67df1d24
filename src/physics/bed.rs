//! The bed: its contact envelope (MODEL.md §1), contact detection on a
//! step segment and the rebound of Eqs. 4–6 (MODEL.md §4).

use nalgebra::{Matrix2, Vector2};
use std::f64::consts::{FRAC_PI_2, FRAC_PI_6};

use super::grain::Kinematics;
use super::grain::{contact_distance, Bed, GrainClass};
use super::params::{Params, ReboundModel};

/// Centre `x` of the bed sphere nearest to `x` on a bed of equal spheres
/// of diameter `d` (centres at `k·d`; [`Bed::nearest_sphere`]).
#[inline]
pub fn nearest_bed_centre(x: f64, d: f64) -> f64 {
    Bed::uniform(d).nearest_sphere(x).x
}

/// Contact envelope `y_c(x) = sqrt(d² − (x − x_k)²)` of a grain of diameter
/// `d` over a bed of spheres of the same diameter, the lowest centre height
/// without overlap with a bed sphere (MODEL.md §1; [`Bed::envelope`]).
#[inline]
pub fn contact_envelope(x: f64, d: f64) -> f64 {
    Bed::uniform(d).envelope(x, d)
}

/// Repulsion matrix of Eq. 4, `Ξ0(α; e, f)`: keeps `e` of the velocity
/// along the plane at angle `α` and reverses `f` of the normal part.
#[inline]
pub fn repulsion_matrix(alpha: f64, e: f64, f: f64) -> Matrix2<f64> {
    let (s, c) = alpha.sin_cos();
    // Eq. 4
    Matrix2::new(
        e * c * c - f * s * s,
        (e + f) * c * s,
        (e + f) * c * s,
        e * s * s - f * c * c,
    )
}

/// Incidence angle `θ_in = atan2(−v_in, |u_in|)`, clamped to `[0, π/2]`.
#[inline]
pub fn incidence_angle(u_in: f64, v_in: f64) -> f64 {
    (-v_in).atan2(u_in.abs()).clamp(0.0, FRAC_PI_2)
}

/// Angle `α` of the hypothetical repulsive plane, Eq. 5, for incidence
/// `θ_in` and the uniform random number `ξ0 ∈ [0, 1)`.
#[inline]
pub fn hypothetical_plane_angle(theta_in: f64, xi: f64) -> f64 {
    let arg = if theta_in <= FRAC_PI_6 {
        // Eq. 5, θ_in ≤ π/6 (the bed sphere is sheltered by its upstream neighbour)
        (1.0 - xi) * theta_in.sin() - 1.0
    } else {
        // Eq. 5, θ_in > π/6
        (0.5 - xi) * theta_in.sin() - 0.75f64.sqrt() * theta_in.cos()
    };
    arg.clamp(-1.0, 1.0).asin() - theta_in + FRAC_PI_2
}

/// Condition of successive saltation, Eq. 6: `(s + C_M)·v_out²/2 > (s − 1)·g·Δ_b`
/// for a grain of class `c`, and the grain must leave the bed (`v_out > 0`).
#[inline]
pub fn continues_saltation(c: &GrainClass, v_out: f64) -> bool {
    // Eq. 6
    v_out > 0.0 && c.virtual_mass * v_out * v_out / 2.0 > c.stop_energy
}

/// Outcome of one bed contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rebound {
    /// Incidence angle, rad.
    pub theta_in: f64,
    /// Repulsive-plane angle, rad.
    pub alpha: f64,
    /// Outgoing velocity, m/s.
    pub u_out: f64,
    /// Outgoing velocity, m/s.
    pub v_out: f64,
    /// Eq. 6 holds and `v_out > 0`.
    pub continues: bool,
}

/// Rebound by Eq. 4 on a plane at angle `alpha` (for `u_in ≥ 0`) of a
/// grain of class `c`.
fn rebound_on_plane(
    p: &Params,
    c: &GrainClass,
    theta_in: f64,
    alpha: f64,
    u_in: f64,
    v_in: f64,
) -> Rebound {
    let out = repulsion_matrix(alpha, p.bed_tangential, p.bed_normal) * Vector2::new(u_in, v_in);
    Rebound {
        theta_in,
        alpha,
        u_out: out.x,
        v_out: out.y,
        continues: continues_saltation(c, out.y),
    }
}

/// Stochastic rebound (MODEL.md §4): `α` from Eq. 5 with the drawn `xi`,
/// Eq. 4, and the mirror image for a grain moving upstream (`u_in < 0`), of
/// a grain of class `c`.
pub fn stochastic_rebound(p: &Params, c: &GrainClass, u_in: f64, v_in: f64, xi: f64) -> Rebound {
    let theta_in = incidence_angle(u_in, v_in);
    let alpha = hypothetical_plane_angle(theta_in, xi);
    if u_in < 0.0 {
        // mirror x, rebound, mirror back
        let r = rebound_on_plane(p, c, theta_in, alpha, -u_in, v_in);
        Rebound {
            u_out: -r.u_out,
            ..r
        }
    } else {
        rebound_on_plane(p, c, theta_in, alpha, u_in, v_in)
    }
}

/// Geometric rebound: Eq. 4 on the true tangent plane at the contact with
/// the bed sphere centred at `(x_k, 0)`, of a grain of class `c`.
pub fn geometric_rebound(p: &Params, c: &GrainClass, k: &Kinematics, x_k: f64) -> Rebound {
    let (nx, ny) = (k.x - x_k, k.y);
    // normal n = (−sin α, cos α)
    let alpha = (-nx).atan2(ny);
    let theta_in = incidence_angle(k.u, k.v);
    rebound_on_plane(p, c, theta_in, alpha, k.u, k.v)
}

/// First contact of a grain with the bed on the straight segment from `a`
/// (local fraction 0) to `b` (1), as a local fraction in `[0, 1]`, and the
/// centre `x` of the bed sphere touched (MODEL.md §4: each bed sphere is a
/// fixed particle; grazes count).
///
/// Stochastic mode: the first instant at which the centre is on or below the
/// envelope (inside the union of the circles of radius `d` about the bed
/// centres) while the interpolated `v < 0`. Geometric mode: the first entry
/// into one circle while approaching its centre, or at once if already inside
/// and approaching.
pub fn bed_contact_on_segment(
    model: ReboundModel,
    bed: &Bed,
    grain_d: f64,
    a: &Kinematics,
    b: &Kinematics,
) -> Option<(f64, f64)> {
    // Circles reach up to the largest contact distance: a segment wholly
    // above that cannot touch.
    let top = contact_distance(grain_d, bed.sphere_diameter());
    if a.y > top && b.y > top {
        return None;
    }
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    let mut best: Option<(f64, f64)> = None;
    for sphere in bed.spheres_near(a.x.min(b.x), a.x.max(b.x), top) {
        let xk = sphere.x;
        let r = contact_distance(grain_d, sphere.diameter);
        let (px, py) = (a.x - xk, a.y);
        let qa = dx * dx + dy * dy;
        let qb = 2.0 * (px * dx + py * dy);
        let qc = px * px + py * py - r * r;
        let hit = match model {
            ReboundModel::Stochastic => {
                inside_interval(qa, qb, qc).and_then(|(lo, hi)| first_falling(lo, hi, a.v, b.v))
            }
            ReboundModel::Geometric => first_approaching_entry(qa, qb, qc, |s| {
                let k = a.lerp(b, s);
                (k.x - xk) * k.u + k.y * k.v < 0.0
            }),
        };
        if let Some(s) = hit {
            if best.is_none_or(|(bs, _)| s < bs) {
                best = Some((s, xk));
            }
        }
    }
    best
}

/// The part of `[0, 1]` where `qa·s² + qb·s + qc ≤ 0` (inside a circle).
#[inline]
fn inside_interval(qa: f64, qb: f64, qc: f64) -> Option<(f64, f64)> {
    if qa <= 0.0 {
        return (qc <= 0.0).then_some((0.0, 1.0));
    }
    let (s1, s2) = quadratic_roots(qa, qb, qc)?;
    let (lo, hi) = (s1.max(0.0), s2.min(1.0));
    (lo <= hi).then_some((lo, hi))
}

/// Ordered real roots of `qa·s² + qb·s + qc` (`qa > 0`), in the stable form
/// `q = −(b ± √disc)/2`, roots `q/a` and `c/q`.
#[inline]
pub(crate) fn quadratic_roots(qa: f64, qb: f64, qc: f64) -> Option<(f64, f64)> {
    let disc = qb * qb - 4.0 * qa * qc;
    if disc < 0.0 {
        return None;
    }
    let q = -0.5 * (qb + disc.sqrt().copysign(qb));
    if q == 0.0 {
        return Some((0.0, 0.0));
    }
    let (r1, r2) = (q / qa, qc / q);
    Some((r1.min(r2), r1.max(r2)))
}

/// First `s` in `[lo, hi]` at which the interpolated `v(s) = v0 + s·(v1 − v0)`
/// is negative, or the instant at which it turns negative.
#[inline]
fn first_falling(lo: f64, hi: f64, v0: f64, v1: f64) -> Option<f64> {
    if v0 + lo * (v1 - v0) < 0.0 {
        return Some(lo);
    }
    if v1 >= v0 {
        return None; // v(lo) ≥ 0 and v does not decrease
    }
    let s_v = v0 / (v0 - v1);
    (s_v < hi).then_some(s_v.max(lo))
}

/// First `s ∈ [0, 1]` at which the distance reaches the contact distance
/// while `approaching(s)` holds: at once if already inside, else the entry root.
#[inline]
pub(crate) fn first_approaching_entry(
    qa: f64,
    qb: f64,
    qc: f64,
    approaching: impl Fn(f64) -> bool,
) -> Option<f64> {
    if qc < 0.0 {
        return approaching(0.0).then_some(0.0);
    }
    if qa <= 0.0 || qb >= 0.0 {
        return None;
    }
    let (s1, _) = quadratic_roots(qa, qb, qc)?;
    (0.0..=1.0)
        .contains(&s1)
        .then_some(s1)
        .filter(|&s| approaching(s))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::params::Params;
    use crate::plan::Plan;

    /// The paper preset's parameters (pick-up v = u*).
    fn paper() -> Params {
        crate::config::Config::paper().params()
    }

    #[test]
    fn eq4_with_zero_alpha_keeps_e_u_and_reverses_f_v() {
        let m = repulsion_matrix(0.0, 0.75, 0.75);
        let out = m * Vector2::new(0.8, -0.2);
        assert!((out.x - 0.75 * 0.8).abs() < 1e-15);
        assert!((out.y - 0.75 * 0.2).abs() < 1e-15);
    }

    #[test]
    fn eq5_is_continuous_at_pi_over_6() {
        for xi in [0.0, 0.1, 0.37, 0.5, 0.9, 0.999] {
            let below = hypothetical_plane_angle(FRAC_PI_6 - 1e-12, xi);
            let above = hypothetical_plane_angle(FRAC_PI_6 + 1e-12, xi);
            assert!(
                (below - above).abs() < 1e-9,
                "xi = {xi}: {below} vs {above}"
            );
        }
    }

    #[test]
    fn eq5_hand_worked() {
        // θ_in = π/2, ξ = 0.5: arcsin(0·1 − (√3/2)·0) − π/2 + π/2 = 0
        assert!(hypothetical_plane_angle(FRAC_PI_2, 0.5).abs() < 1e-15);
        // θ_in = π/6, ξ = 0: arcsin(0.5 − 1) − π/6 + π/2 = −π/6 + π/3 = π/6
        assert!((hypothetical_plane_angle(FRAC_PI_6, 0.0) - FRAC_PI_6).abs() < 1e-15);
    }

    #[test]
    fn incidence_angle_clamps() {
        assert_eq!(incidence_angle(1.0, 0.5), 0.0);
        assert!((incidence_angle(0.0, -1.0) - FRAC_PI_2).abs() < 1e-15);
        assert!((incidence_angle(-1.0, -1.0) - std::f64::consts::FRAC_PI_4).abs() < 1e-15);
    }

    #[test]
    fn eq6_threshold() {
        let p = paper();
        // (s + C_M)·v²/2 = (s − 1)·g·Δ_b  ⇒  v = sqrt(2·1.6·9.81·0.0004/3.1) = 0.06364 m/s
        let v_c = (2.0 * 1.6 * 9.81 * 0.0004 / 3.1f64).sqrt();
        let c = p.classes.reference();
        assert!(!continues_saltation(c, v_c * 0.999));
        assert!(continues_saltation(c, v_c * 1.001));
        assert!(!continues_saltation(c, -1.0));
    }

    #[test]
    fn upstream_grain_uses_the_mirror_image() {
        let p = paper();
        let c = p.classes.reference();
        let fwd = stochastic_rebound(&p, c, 0.4, -0.3, 0.5);
        let back = stochastic_rebound(&p, c, -0.4, -0.3, 0.5);
        assert_eq!(fwd.alpha, back.alpha);
        assert_eq!(fwd.u_out, -back.u_out);
        assert_eq!(fwd.v_out, back.v_out);
    }

    fn k(x: f64, y: f64, u: f64, v: f64) -> Kinematics {
        Kinematics { x, y, u, v }
    }

    #[test]
    fn contact_on_a_falling_segment() {
        let d = 0.004;
        // straight down onto a crest from y = 1.2 d to y = 0.9 d: contact at y = d
        let a = k(0.0, 1.2 * d, 0.0, -0.1);
        let b = k(0.0, 0.9 * d, 0.0, -0.1);
        let (s, xk) =
            bed_contact_on_segment(ReboundModel::Stochastic, &Bed::uniform(d), d, &a, &b).unwrap();
        assert!((s - 2.0 / 3.0).abs() < 1e-12, "{s}");
        assert_eq!(xk, 0.0);
    }

    #[test]
    fn graze_that_ends_above_the_envelope_counts() {
        let d = 0.004;
        // a falling segment that cuts the top of the crest arc at x = 0 and
        // ends above the envelope (over the pocket at x = d/2, y_c = 0.866 d)
        let a = k(-0.3 * d, 1.0 * d, 0.5, -0.01);
        let b = k(0.5 * d, 0.99 * d, 0.5, -0.01);
        assert!(a.y > contact_envelope(a.x, d) && b.y > contact_envelope(b.x, d));
        let (s, _) = bed_contact_on_segment(ReboundModel::Stochastic, &Bed::uniform(d), d, &a, &b)
            .expect("graze");
        assert!(s > 0.0 && s < 1.0);
        let c = a.lerp(&b, s);
        assert!(
            (c.y - contact_envelope(c.x, d)).abs() < 1e-12,
            "on the envelope at contact"
        );
    }

    #[test]
    fn rising_inside_the_envelope_is_no_contact() {
        let d = 0.004;
        let a = k(0.0, 0.95 * d, 0.1, 0.2);
        let b = k(0.0005, 0.96 * d, 0.1, 0.15);
        assert!(
            bed_contact_on_segment(ReboundModel::Stochastic, &Bed::uniform(d), d, &a, &b).is_none()
        );
    }

    #[test]
    fn turning_down_inside_the_envelope_is_a_contact_at_that_instant() {
        let d = 0.004;
        let a = k(0.0, 0.95 * d, 0.0, 0.1);
        let b = k(0.0, 0.95 * d, 0.0, -0.3);
        let (s, _) =
            bed_contact_on_segment(ReboundModel::Stochastic, &Bed::uniform(d), d, &a, &b).unwrap();
        assert!((s - 0.25).abs() < 1e-12, "v = 0 at s = 0.25, got {s}");
    }

    #[test]
    fn already_inside_and_falling_is_contact_at_once() {
        let d = 0.004;
        let a = k(0.001, 0.9 * d, 0.3, -0.1);
        let b = k(0.0016, 0.85 * d, 0.3, -0.12);
        let (s, _) =
            bed_contact_on_segment(ReboundModel::Stochastic, &Bed::uniform(d), d, &a, &b).unwrap();
        assert_eq!(s, 0.0);
    }

    #[test]
    fn a_long_step_crossing_two_arcs_finds_the_first() {
        let d = 0.004;
        // skims low over two pockets: enters the arc at x = d first
        let a = k(0.4 * d, 0.93 * d, 1.0, -0.01);
        let b = k(2.6 * d, 0.93 * d, 1.0, -0.01);
        let (s, xk) =
            bed_contact_on_segment(ReboundModel::Stochastic, &Bed::uniform(d), d, &a, &b).unwrap();
        assert_eq!(xk, d);
        let c = a.lerp(&b, s);
        assert!(c.x < d && (c.y - contact_envelope(c.x, d)).abs() < 1e-12);
    }

    #[test]
    fn geometric_mode_needs_approach() {
        let d = 0.004;
        let a = k(0.0, 1.1 * d, 0.0, -0.2);
        let b = k(0.0, 0.95 * d, 0.0, -0.2);
        let (s, xk) =
            bed_contact_on_segment(ReboundModel::Geometric, &Bed::uniform(d), d, &a, &b).unwrap();
        assert!((s - 0.1 / 0.15).abs() < 1e-12 && xk == 0.0);
        let up = k(0.0, 0.95 * d, 0.0, 0.2);
        let up_end = k(0.0, 1.1 * d, 0.0, 0.2);
        assert!(
            bed_contact_on_segment(ReboundModel::Geometric, &Bed::uniform(d), d, &up, &up_end)
                .is_none()
        );
        // on top of a crest the true tangent plane is horizontal: α = 0
        let p = paper();
        let r = geometric_rebound(&p, p.classes.reference(), &k(0.0, d, 0.3, -0.2), 0.0);
        assert!(r.alpha.abs() < 1e-15);
        assert!((r.v_out - 0.75 * 0.2).abs() < 1e-15);
    }
}
