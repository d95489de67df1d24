//! The bed: its contact envelope (MODEL.md §1), contact detection on a
//! step segment and the rebound of Eqs. 4–6 (MODEL.md §4).

use nalgebra::{Matrix2, Vector2};
use std::f64::consts::{FRAC_PI_2, FRAC_PI_6};

use super::grain::Kinematics;
use super::grain::{contact_distance, Bed, BedRow, GrainClass};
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

/// The parallel rays of a descent at incidence `θ_in` (MODEL.md §18b):
/// direction `D = (cos θ_in, −sin θ_in)`, offsets `b = (P − c_k)·N` along
/// `N = (sin θ_in, cos θ_in)`, in the frame of the contacted sphere `k`
/// (its centre at the origin, `x` mirrored for a grain moving upstream).
#[derive(Debug, Clone, Copy)]
struct Rays {
    sin: f64,
    cos: f64,
}

impl Rays {
    /// The entry point, relative to `c_k`, of the ray of offset `b` on the
    /// circle of radius `r` about `c_k` (`|b| ≤ r`).
    #[inline]
    fn entry(&self, b: f64, r: f64) -> (f64, f64) {
        let t = (r * r - b * b).max(0.0).sqrt();
        (b * self.sin - t * self.cos, b * self.cos + t * self.sin)
    }
}

/// A sphere that may shelter the contacted one: its centre's `x` relative
/// to `x_k` in the ray frame and its contact distance with the grain.
#[derive(Debug, Clone, Copy)]
struct Shelter {
    dx: f64,
    reach: f64,
}

/// The visible part of arc `k` of a grain of diameter `grain_d` descending
/// at incidence `theta_in` (MODEL.md §18b): the offsets `b` (m, relative to
/// `c_k = (x_k, 0)`, `x_k` the sphere's centre on the grain's line) whose
/// ray meets the envelope first on arc `k`, the bed being solid below
/// `y = 0`, as ordered closed intervals (`[b, b]` a single point; empty
/// when the arc is hidden). `mirrored`: the grain moves upstream, and the
/// construction is made in the mirror image of the bed about `x_k`.
///
/// Every sphere a ray through arc `k` can meet first is tested: downstream
/// within `R_jk + R_jm`, upstream within `R_jk + R_max + R_max/tan θ_in`.
/// Beyond two periods upstream the row's images, a connected chain of
/// disks, shadow a half-line of offsets, which is tested as one.
pub fn visible_offsets(
    row: &BedRow,
    k: usize,
    x_k: f64,
    grain_d: f64,
    theta_in: f64,
    mirrored: bool,
) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    RAY_SCRATCH.with_borrow_mut(|scratch| {
        visible_offsets_into(row, k, x_k, grain_d, theta_in, mirrored, scratch, &mut out);
    });
    out
}

/// The sheltering spheres and the cut offsets of [`visible_offsets`],
/// kept between calls.
#[derive(Debug, Default)]
struct RayScratch {
    /// The spheres that may shelter arc `k`: every one near it, and of
    /// those far upstream the two of each class that bound its shadow.
    shelters: Vec<Shelter>,
    /// The shelters whose disks reach the offsets `[−r, r]` and may be met
    /// after arc `k` along a ray.
    near: Vec<Shelter>,
    /// The shelters whose disks reach the offsets `[−r, r]` and lie wholly
    /// before arc `k` along every ray.
    far: Vec<Shelter>,
    /// Each class's nearest and farthest sphere far upstream (unwrapped
    /// indices).
    ends: Vec<(usize, i64, i64)>,
    cuts: Vec<f64>,
    visible: Vec<(f64, f64)>,
}

thread_local! {
    static RAY_SCRATCH: std::cell::RefCell<RayScratch> = std::cell::RefCell::default();
}

/// [`visible_offsets`] into `out` (cleared first), with scratch space.
///
/// A sphere whose centre lies before `t = −R_jk` along the rays
/// (`dx·cos θ_in < −R_jk`) is entered before arc `k` by every ray of its
/// band `|b − dx·sin θ_in| < R_jm`: it hides exactly that band. Those far
/// spheres are a run of touching spheres, so their bands overlap (by at
/// least `d_j`) into one interval, and within one class the band's ends
/// move monotonically along the row. Far upstream (beyond `e`, where no
/// sphere is near arc `k` along a ray or meets its circle) only the
/// nearest and the farthest sphere of each class are gathered, and every
/// far sphere whose band ends within round-off of the shadow's ends: they
/// hold the ends of the shadow, every other far sphere's band and cuts lie
/// well inside it, and an offset outside it is hidden by a far band
/// exactly when it is by one of theirs. An offset well inside is hidden.
/// The result is the test of every sphere's own band to the bit.
#[allow(clippy::too_many_arguments)]
fn visible_offsets_into(
    row: &BedRow,
    k: usize,
    x_k: f64,
    grain_d: f64,
    theta_in: f64,
    mirrored: bool,
    scratch: &mut RayScratch,
    out: &mut Vec<(f64, f64)>,
) {
    let (sin, cos) = theta_in.sin_cos();
    let rays = Rays { sin, cos };
    let r = contact_distance(grain_d, row.sphere_diameters()[k]);
    let d_max = row.largest_sphere_diameter();
    let r_max = contact_distance(grain_d, d_max);
    let sgn = if mirrored { -1.0 } else { 1.0 };
    let length = row.length();
    let downstream = r + r_max;
    let window = 2.0 * length + r + r_max;
    let spec_upstream = if sin > 0.0 {
        r + r_max + r_max * cos / sin
    } else {
        f64::INFINITY
    };
    let upstream = spec_upstream.min(window);
    // in the ray frame upstream is dx < 0; unmirrored that is x < x_k
    let (lo, hi) = if mirrored {
        (x_k - downstream, x_k + upstream + length)
    } else {
        (x_k - upstream - length, x_k + downstream)
    };
    let RayScratch {
        shelters,
        near,
        far,
        ends,
        cuts,
        ..
    } = scratch;
    shelters.clear();
    let mut far_top = f64::NEG_INFINITY;
    let mut consider = |m: usize, x_m: f64, shelters: &mut Vec<Shelter>| {
        if !(x_m > lo && x_m < hi) {
            return;
        }
        let dx = sgn * (x_m - x_k);
        if m == k && dx.abs() < 0.5 * length {
            return; // the contacted sphere itself
        }
        let reach = contact_distance(grain_d, row.sphere_diameters()[m]);
        if dx >= -upstream {
            if dx < downstream {
                shelters.push(Shelter { dx, reach });
            }
        } else if spec_upstream > window && dx >= -upstream - length {
            // the first period beyond the window: the top of the shadow of
            // every image farther upstream
            far_top = far_top.max(dx * sin + reach);
        }
    };
    // the unwrapped row in the ray frame: `up` steps upstream, and `dx`
    // does not grow along it
    let up: i64 = if mirrored { 1 } else { -1 };
    let dx_of = |j: i64| sgn * (row.unwrapped(j).1 - x_k);
    // the first sphere upstream with `dx < −limit`
    let beyond = |limit: f64| {
        let mut j = row.index_near(x_k - sgn * limit);
        while dx_of(j) < -limit {
            j -= up;
        }
        while dx_of(j) >= -limit {
            j += up;
        }
        j
    };
    // beyond `e` a sphere is far (`dx·cos < −R_jk`) and its circle misses
    // arc k's (`|dx| > R_jk + R_jm`): it has no upper crossing; nothing
    // beyond `upstream + L` counts
    let e = ((r / cos).max(r + r_max) * (1.0 + 1e-6)).min(upstream + length);
    let far_zone = beyond(e);
    let mut j = far_zone - up;
    while dx_of(j) < downstream {
        let (m, x_m) = row.unwrapped(j);
        consider(m, x_m, shelters);
        j -= up;
    }
    let outside = beyond(upstream);
    ends.clear();
    for class in 0..row.class_count() {
        let Some(nearest) = row.next_of_class(class, far_zone, up > 0) else {
            continue;
        };
        if (outside - nearest) * up > 0 {
            let farthest = row
                .next_of_class(class, outside - up, up < 0)
                .expect("the class has a sphere");
            ends.push((class, nearest, farthest));
            for j in [nearest, farthest] {
                let (m, x_m) = row.unwrapped(j);
                consider(m, x_m, shelters);
            }
        }
        if spec_upstream > window {
            let j = row
                .next_of_class(class, outside, up > 0)
                .expect("the class has a sphere");
            let (m, x_m) = row.unwrapped(j);
            consider(m, x_m, shelters);
        }
    }
    // `t_k ≥ t_first` for every ray (`sqrt` is monotone), and a disk whose
    // centre is met before `t_first` is entered before `t_k` by every ray
    // of its band: there `hidden_by` is the band test alone, the same bits
    let t_first = -(r * r).sqrt();
    // the far shadow, the union of every far band
    let (mut shadow_lo, mut shadow_hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in shelters.iter() {
        if s.dx * cos < t_first {
            shadow_lo = shadow_lo.min(s.dx * sin - s.reach);
            shadow_hi = shadow_hi.max(s.dx * sin + s.reach);
        }
    }
    // within `2δ` of the shadow's ends every far sphere is gathered: there
    // offsets apart by round-off, and the bands' own rounding, decide (at
    // grazing incidence all the bands of a class end within round-off;
    // at `θ_in = 0` they are one band, the nearest's)
    let delta = 1e-13 * r;
    let band_of = |j: i64| {
        let (m, _) = row.unwrapped(j);
        (
            dx_of(j) * sin,
            contact_distance(grain_d, row.sphere_diameters()[m]),
        )
    };
    for &(class, nearest, farthest) in ends.iter().filter(|_| sin > 0.0) {
        let mut j = nearest;
        loop {
            j = row
                .next_of_class(class, j + up, up > 0)
                .expect("the class has a sphere");
            let (beta, reach) = band_of(j);
            if (outside - j) * up <= 0 || beta + reach < shadow_hi - 2.0 * delta {
                break;
            }
            let (m, x_m) = row.unwrapped(j);
            consider(m, x_m, shelters);
        }
        let mut j = farthest;
        loop {
            j = row
                .next_of_class(class, j - up, up < 0)
                .expect("the class has a sphere");
            let (beta, reach) = band_of(j);
            if (j - nearest) * up <= 0 || beta - reach > shadow_lo + 2.0 * delta {
                break;
            }
            let (m, x_m) = row.unwrapped(j);
            consider(m, x_m, shelters);
        }
    }
    let hidden_by = |b: f64, t_k: f64, s: &Shelter| {
        let bm = b - s.dx * sin;
        bm.abs() < s.reach && s.dx * cos - (s.reach * s.reach - bm * bm).sqrt() < t_k
    };
    near.clear();
    far.clear();
    for s in shelters.iter() {
        let beta = s.dx * sin;
        // a shelter whose band misses `[−r, r]` (by more than round-off)
        // hides no ray that reaches arc k
        let slack = 1e-9 * r;
        if !(beta - s.reach < r + slack && beta + s.reach > -r - slack) {
            continue;
        }
        if s.dx * cos < t_first {
            far.push(*s);
        } else {
            near.push(*s);
        }
    }
    let near = &*near;
    let far = &*far;
    let in_a_band = |b: f64| {
        (shadow_lo + delta < b && b < shadow_hi - delta)
            || far.iter().any(|s| {
                let bm = b - s.dx * sin;
                bm < s.reach && bm > -s.reach
            })
    };
    let visible = |b: f64| {
        if b.abs() > r || b < far_top || in_a_band(b) {
            return false;
        }
        let (_, py) = rays.entry(b, r);
        if py < -1e-12 * r {
            return false;
        }
        let t_k = -(r * r - b * b).max(0.0).sqrt();
        !near.iter().any(|s| hidden_by(b, t_k, s))
    };
    visible_pieces(shelters, far_top, r, (sin, cos), cuts, out, visible);
}

/// The visible offsets of a ray construction (`out`, cleared first):
/// `visible` tested at every offset where visibility can change (`±r`,
/// the bed's edge `−r·sin θ_in`, `far_top`, each shelter's band edges and
/// upper crossing with arc k's circle) and between each two, touching
/// pieces joined and pieces of round-off width beside a real one dropped.
fn visible_pieces(
    shelters: &[Shelter],
    far_top: f64,
    r: f64,
    (sin, cos): (f64, f64),
    cuts: &mut Vec<f64>,
    out: &mut Vec<(f64, f64)>,
    visible: impl Fn(f64) -> bool,
) {
    cuts.clear();
    cuts.extend_from_slice(&[-r, r, -r * sin]);
    if far_top.is_finite() {
        cuts.push(far_top);
    }
    for s in shelters {
        let beta = s.dx * sin;
        cuts.push(beta - s.reach);
        cuts.push(beta + s.reach);
        // the circles' upper crossing: the entry point passes into disk m
        if s.dx != 0.0 {
            let xc = (r * r - s.reach * s.reach + s.dx * s.dx) / (2.0 * s.dx);
            if xc.abs() <= r {
                let yc = (r * r - xc * xc).sqrt();
                cuts.push(xc * sin + yc * cos);
            }
        }
    }
    cuts.retain(|b| b.abs() <= r);
    // (equal under `total_cmp` is the same bits: unstable is stable here)
    cuts.sort_unstable_by(f64::total_cmp);
    cuts.dedup();
    out.clear();
    let push = |out: &mut Vec<(f64, f64)>, a: f64, b: f64| match out.last_mut() {
        // touching pieces, or pieces apart by round-off, are one
        Some(last) if a - last.1 <= 1e-12 * r => last.1 = last.1.max(b),
        _ => out.push((a, b)),
    };
    for (i, &c) in cuts.iter().enumerate() {
        if visible(c) {
            push(out, c, c);
        }
        if let Some(&next) = cuts.get(i + 1) {
            if visible(0.5 * (c + next)) {
                push(out, c, next);
            }
        }
    }
    // pieces of round-off width beside a piece of real width are no pieces
    let width: f64 = out.iter().map(|(a, b)| b - a).sum();
    if width > 1e-12 * r {
        out.retain(|(a, b)| b - a > 1e-12 * r);
    }
}

/// The rebound angle `α` of a bed contact in a mixture (MODEL.md §18b,
/// `bed.rebound = "stochastic"`), in the frame of Eq. 4 (mirrored for
/// `u_in < 0`), and whether the arc was hidden. `xi` maps over the visible
/// offsets in order of `b`; a hidden arc takes the true tangent at the
/// contact point `contact` (of the grain's centre).
pub fn graded_plane_angle(
    row: &BedRow,
    k: usize,
    x_k: f64,
    grain_d: f64,
    contact: &Kinematics,
    xi: f64,
) -> (f64, bool) {
    let theta_in = incidence_angle(contact.u, contact.v);
    let mirrored = contact.u < 0.0;
    RAY_SCRATCH.with_borrow_mut(|scratch| {
        let mut visible = std::mem::take(&mut scratch.visible);
        visible_offsets_into(
            row,
            k,
            x_k,
            grain_d,
            theta_in,
            mirrored,
            scratch,
            &mut visible,
        );
        let angle = plane_angle_over(row, k, x_k, grain_d, contact, theta_in, xi, &visible);
        scratch.visible = visible;
        angle
    })
}

/// [`graded_plane_angle`] over the visible offsets found.
#[allow(clippy::too_many_arguments)]
fn plane_angle_over(
    row: &BedRow,
    k: usize,
    x_k: f64,
    grain_d: f64,
    contact: &Kinematics,
    theta_in: f64,
    xi: f64,
    visible: &[(f64, f64)],
) -> (f64, bool) {
    let mirrored = contact.u < 0.0;
    if visible.is_empty() {
        let sgn = if mirrored { -1.0 } else { 1.0 };
        return ((-(sgn * (contact.x - x_k))).atan2(contact.y), true);
    }
    let width: f64 = visible.iter().map(|(a, b)| b - a).sum();
    let b = if width > 0.0 {
        let mut left = xi * width;
        let mut b = visible[visible.len() - 1].1;
        for &(lo, hi) in visible {
            if left <= hi - lo {
                b = lo + left;
                break;
            }
            left -= hi - lo;
        }
        b
    } else {
        visible[0].0
    };
    let r = contact_distance(grain_d, row.sphere_diameters()[k]);
    let (sin, cos) = theta_in.sin_cos();
    let (px, py) = Rays { sin, cos }.entry(b, r);
    ((-px).atan2(py), false)
}

/// Stochastic rebound on a mixed bed (MODEL.md §18b): `α` by the ray
/// construction, Eq. 4 and the mirror image for `u_in < 0`; the flag tells
/// a hidden arc.
pub fn graded_stochastic_rebound(
    p: &Params,
    c: &GrainClass,
    row: &BedRow,
    k: usize,
    x_k: f64,
    contact: &Kinematics,
    xi: f64,
) -> (Rebound, bool) {
    let (alpha, hidden) = graded_plane_angle(row, k, x_k, c.diameter, contact, xi);
    let theta_in = incidence_angle(contact.u, contact.v);
    let r = rebound_on_plane(p, c, theta_in, alpha, contact.u.abs(), contact.v);
    let r = if contact.u < 0.0 {
        Rebound {
            u_out: -r.u_out,
            ..r
        }
    } else {
        r
    };
    (r, hidden)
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
        let hit = sphere_contact(model, a, b, dx, dy, xk, r);
        if let Some(s) = hit {
            if best.is_none_or(|(bs, _)| s < bs) {
                best = Some((s, xk));
            }
        }
    }
    best
}

/// The first contact of the segment `a → b` (displacement `(dx, dy)`) with
/// the contact circle of radius `r` about a bed sphere centred at `(xk, 0)`,
/// as a fraction of the segment, by the rebound model's rule (MODEL.md §4).
#[inline]
fn sphere_contact(
    model: ReboundModel,
    a: &Kinematics,
    b: &Kinematics,
    dx: f64,
    dy: f64,
    xk: f64,
    r: f64,
) -> Option<f64> {
    let (px, py) = (a.x - xk, a.y);
    let qa = dx * dx + dy * dy;
    let qb = 2.0 * (px * dx + py * dy);
    let qc = px * px + py * py - r * r;
    match model {
        ReboundModel::Stochastic => {
            inside_interval(qa, qb, qc).and_then(|(lo, hi)| first_falling(lo, hi, a.v, b.v))
        }
        ReboundModel::Geometric => first_approaching_entry(qa, qb, qc, |s| {
            let k = a.lerp(b, s);
            (k.x - xk) * k.u + k.y * k.v < 0.0
        }),
    }
}

/// [`bed_contact_on_segment`] over a graded bed's row (MODEL.md §18b):
/// against the grain's own envelope `y_c,j`, every sphere with its own
/// contact distance; the contact's fraction, and the index in the row and
/// centre (on the grain's line) of the sphere contacted, the owner of the
/// contact's `x`.
pub fn graded_bed_contact_on_segment(
    model: ReboundModel,
    row: &BedRow,
    largest: f64,
    grain_d: f64,
    a: &Kinematics,
    b: &Kinematics,
) -> Option<(f64, usize, f64)> {
    let top = contact_distance(grain_d, largest);
    if a.y > top && b.y > top {
        return None;
    }
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    let mut best: Option<(f64, usize, f64)> = None;
    // a sphere whose circle's top lies below the whole segment (by more
    // than the rounding of its contact test) cannot be touched
    let lowest = a.y.min(b.y);
    for (k, xk) in row.spheres_between(a.x.min(b.x) - top, a.x.max(b.x) + top) {
        let r = contact_distance(grain_d, row.sphere_diameters()[k]);
        if lowest > r * (1.0 + 1e-9) {
            continue;
        }
        let hit = sphere_contact(model, a, b, dx, dy, xk, r);
        if let Some(s) = hit {
            if best.is_none_or(|(bs, _, _)| s < bs) {
                best = Some((s, k, xk));
            }
        }
    }
    // the sphere contacted is the owner of the contact's x (MODEL §18b)
    best.map(|(s, _, _)| {
        let owner = row.envelope(a.lerp(b, s).x, grain_d);
        (s, owner.owner, owner.owner_x)
    })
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

    /// A uniform row of `n` spheres of diameter `d`.
    fn uniform_row(d: f64, n: usize) -> BedRow {
        BedRow::from_order(&[d], vec![0; n])
    }

    #[test]
    fn the_ray_construction_is_eq5_on_equal_spheres() {
        let d = 0.004;
        let row = uniform_row(d, 20);
        let k = 10;
        let x_k = row.centres()[k];
        let mut worst = 0.0f64;
        for deg in 0..=900 {
            let theta = f64::from(deg) * FRAC_PI_2 / 900.0;
            for xi in [0.0, 0.05, 0.1, 0.25, 0.3, 0.5, 0.61, 0.75, 0.9, 0.99, 0.999] {
                let eq5 = hypothetical_plane_angle(theta, xi);
                for sgn in [1.0, -1.0] {
                    let (u, v) = (sgn * theta.cos(), -theta.sin());
                    // a contact point on the arc (it matters only for a hidden arc)
                    let contact = Kinematics { x: x_k, y: d, u, v };
                    let (alpha, hidden) = graded_plane_angle(&row, k, x_k, d, &contact, xi);
                    assert!(!hidden, "θ = {theta}, ξ = {xi}");
                    // the mirror image's α, in the frame of Eq. 4, is Eq. 5's
                    worst = worst.max((alpha - eq5).abs());
                    assert!(
                        (alpha - eq5).abs() < 1e-12,
                        "θ = {theta}, ξ = {xi}, u {sgn}: {alpha} vs Eq. 5 {eq5}"
                    );
                }
            }
        }
        assert!(worst < 1e-12, "{worst}");
        // and the rebound is §4's
        let p = paper();
        let c = *p.classes.reference();
        for (u, v, xi) in [(0.8, -0.3, 0.4), (-0.6, -0.5, 0.8), (0.1, -0.9, 0.0)] {
            let contact = Kinematics { x: x_k, y: d, u, v };
            let (r, _) = graded_stochastic_rebound(&p, &c, &row, k, x_k, &contact, xi);
            let want = stochastic_rebound(&p, &c, u, v, xi);
            assert!((r.u_out - want.u_out).abs() < 1e-12 && (r.v_out - want.v_out).abs() < 1e-12);
            assert_eq!(r.continues, want.continues);
        }
    }

    #[test]
    fn the_ray_construction_matches_every_raycast_record() {
        use crate::physics::grain::tests::{close, graded, graded_bed, num};
        let v = graded();
        let recs = v["raycast_alpha"].as_array().unwrap();
        assert!(recs.len() >= 41);
        let mut hidden_seen = 0;
        for rec in recs {
            let (row, bed) = graded_bed(rec["bed"].as_str().unwrap());
            let k = rec["k"].as_u64().unwrap() as usize;
            let x_k = row.centres()[k];
            let d_j = num(rec, "d_j");
            let what = format!(
                "{} class {} k {k}: {}",
                rec["bed"], rec["grain_class"], rec["note"]
            );
            close(row.sphere_diameters()[k], num(rec, "d_k"), 0.0, &what);
            close(
                contact_distance(d_j, row.sphere_diameters()[k]),
                num(rec, "R_jk"),
                1e-15,
                &what,
            );
            let contact = Kinematics {
                x: num(rec, "contact_x"),
                y: num(rec, "contact_y"),
                u: num(rec, "u_in"),
                v: num(rec, "v_in"),
            };
            let theta = incidence_angle(contact.u, contact.v);
            close(theta, num(rec, "theta_in"), 1e-15, &what);
            let want: Vec<(f64, f64)> = rec["visible_b"]
                .as_array()
                .unwrap()
                .iter()
                .map(|iv| (iv[0].as_f64().unwrap(), iv[1].as_f64().unwrap()))
                .collect();
            let have = visible_offsets(&row, k, x_k, d_j, theta, contact.u < 0.0);
            assert_eq!(have.len(), want.len(), "{what}: {have:?} vs {want:?}");
            for ((a, b), (wa, wb)) in have.iter().zip(&want) {
                close(*a, *wa, 1e-12, &what);
                close(*b, *wb, 1e-12, &what);
            }
            let (alpha, hidden) = graded_plane_angle(&row, k, x_k, d_j, &contact, num(rec, "xi0"));
            assert_eq!(hidden, rec["hidden_arc"].as_bool().unwrap(), "{what}");
            hidden_seen += usize::from(hidden);
            close(alpha, num(rec, "alpha"), 1e-12, &what);
            if rec.get("alpha_eq5").is_some_and(|a| a.is_f64()) {
                close(alpha, num(rec, "alpha_eq5"), 1e-12, &what);
            }
            // Eq. 4 with e = f = 0.75 and §4's mirror rule
            let (e, f) = (num(&v["constants"], "e"), num(&v["constants"], "f"));
            let out = repulsion_matrix(alpha, e, f) * Vector2::new(contact.u.abs(), contact.v);
            let u_out = if contact.u < 0.0 { -out.x } else { out.x };
            close(u_out, num(rec, "u_out"), 1e-12, &what);
            close(out.y, num(rec, "v_out"), 1e-12, &what);
            let _ = bed;
        }
        assert!(hidden_seen >= 5, "the hidden-arc records are tested");
    }

    #[test]
    fn a_large_sphere_upstream_hides_a_small_one_at_shallow_incidence() {
        // 2-mm spheres with one 8-mm sphere; the small sphere two places
        // behind it is out of sight at 10° but not at 50°: two neighbours
        // are not enough
        let row = BedRow::from_order(&[0.002, 0.008], vec![0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0]);
        let x6 = row.centres()[6];
        let shallow = 10f64.to_radians();
        assert!(visible_offsets(&row, 6, x6, 0.002, shallow, false).is_empty());
        assert!(!visible_offsets(&row, 6, x6, 0.002, 50f64.to_radians(), false).is_empty());
        // its periodic image one period on is the same sphere
        let l = row.length();
        let (a, b) = (
            visible_offsets(&row, 6, x6 + l, 0.002, 0.9, false),
            visible_offsets(&row, 6, x6, 0.002, 0.9, false),
        );
        assert_eq!(a.len(), b.len());
        for ((a0, a1), (b0, b1)) in a.iter().zip(&b) {
            assert!(
                (a0 - b0).abs() < 1e-15 && (a1 - b1).abs() < 1e-15,
                "{a:?} {b:?}"
            );
        }
    }

    #[test]
    fn the_far_shadow_is_the_full_test_to_the_bit() {
        // a bimodal row as the graded preset's and a five-class row as the
        // graded report's widest mixture; contacts on every sphere and its
        // images, at θ_in = 0, at grazing incidence down to round-off, and
        // at any angle, both directions
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let bimodal: Vec<u8> = (0..120).map(|_| u8::from(next() < 0.3)).collect();
        let five = [0.0005, 0.001, 0.004, 0.008, 0.016];
        let mut mixture = Vec::new();
        for (i, (d, f)) in five
            .iter()
            .zip([0.04f64, 0.06, 0.315, 0.36, 0.225])
            .enumerate()
        {
            let n = (f * 0.4 / d).round() as usize;
            mixture.extend(std::iter::repeat_n(i as u8, n));
        }
        for i in (1..mixture.len()).rev() {
            mixture.swap(i, (next() * (i + 1) as f64) as usize);
        }
        let rows = [
            (
                BedRow::from_order(&[0.002, 0.008], bimodal),
                &[0.002, 0.008][..],
            ),
            (BedRow::from_order(&five, mixture), &five[..]),
        ];
        let mut reference = RayScratch::default();
        let bits = |v: &[(f64, f64)]| -> Vec<(u64, u64)> {
            v.iter().map(|(a, b)| (a.to_bits(), b.to_bits())).collect()
        };
        for (row, classes) in &rows {
            let n = row.len();
            let (mut hidden, mut single) = (0, 0);
            for _ in 0..4000 {
                let k = (next() * n as f64) as usize % n;
                let x_k = row.centres()[k] + row.length() * ((next() * 7.0).floor() - 3.0);
                let grain_d = classes[(next() * classes.len() as f64) as usize % classes.len()];
                let pick = next();
                let theta = if pick < 0.15 {
                    0.0
                } else if pick < 0.5 {
                    10f64.powf(-17.0 + 16.0 * next())
                } else {
                    next() * FRAC_PI_2
                };
                let mirrored = next() < 0.5;
                let have = visible_offsets(row, k, x_k, grain_d, theta, mirrored);
                let mut want = Vec::new();
                visible_offsets_every_shelter(
                    row,
                    k,
                    x_k,
                    grain_d,
                    theta,
                    mirrored,
                    &mut reference,
                    &mut want,
                );
                assert_eq!(
                    bits(&have),
                    bits(&want),
                    "n_b {n}, k {k}, x_k {x_k}, d {grain_d}, θ {theta:e}, mirrored {mirrored}: \
                     {have:?} vs {want:?}"
                );
                hidden += usize::from(have.is_empty());
                single += usize::from(have.len() == 1 && have[0].0 == have[0].1);
            }
            assert!(
                hidden > 100 && hidden < 3900 && single > 0,
                "{hidden} {single}"
            );
        }
    }

    /// The visible offsets with every shelter gathered and tested at every
    /// cut by the full test (the entry points compared), the reference of
    /// the far shadow.
    #[allow(clippy::too_many_arguments)]
    fn visible_offsets_every_shelter(
        row: &BedRow,
        k: usize,
        x_k: f64,
        grain_d: f64,
        theta_in: f64,
        mirrored: bool,
        scratch: &mut RayScratch,
        out: &mut Vec<(f64, f64)>,
    ) {
        let (sin, cos) = theta_in.sin_cos();
        let rays = Rays { sin, cos };
        let r = contact_distance(grain_d, row.sphere_diameters()[k]);
        let d_max = row.largest_sphere_diameter();
        let r_max = contact_distance(grain_d, d_max);
        let sgn = if mirrored { -1.0 } else { 1.0 };
        let length = row.length();
        let downstream = r + r_max;
        let window = 2.0 * length + r + r_max;
        let spec_upstream = if sin > 0.0 {
            r + r_max + r_max * cos / sin
        } else {
            f64::INFINITY
        };
        let upstream = spec_upstream.min(window);
        // in the ray frame upstream is dx < 0; unmirrored that is x < x_k
        let (lo, hi) = if mirrored {
            (x_k - downstream, x_k + upstream + length)
        } else {
            (x_k - upstream - length, x_k + downstream)
        };
        let RayScratch {
            shelters,
            near,
            cuts,
            ..
        } = scratch;
        shelters.clear();
        let mut far_top = f64::NEG_INFINITY;
        for (m, x_m) in row.spheres_between(lo, hi) {
            let dx = sgn * (x_m - x_k);
            if m == k && dx.abs() < 0.5 * length {
                continue; // the contacted sphere itself
            }
            let reach = contact_distance(grain_d, row.sphere_diameters()[m]);
            if dx >= -upstream {
                if dx < downstream {
                    shelters.push(Shelter { dx, reach });
                }
            } else if spec_upstream > window && dx >= -upstream - length {
                // the first period beyond the window: the top of the shadow of
                // every image farther upstream
                far_top = far_top.max(dx * sin + reach);
            }
        }
        let hidden_by = |b: f64, t_k: f64, s: &Shelter| {
            let bm = b - s.dx * sin;
            bm.abs() < s.reach && s.dx * cos - (s.reach * s.reach - bm * bm).sqrt() < t_k
        };
        // a shelter whose band of offsets `|b − dx·sin| < reach` misses
        // `[−r, r]` (by more than round-off) hides no ray that reaches arc k
        near.clear();
        near.extend(shelters.iter().copied().filter(|s| {
            let beta = s.dx * sin;
            let slack = 1e-9 * r;
            beta - s.reach < r + slack && beta + s.reach > -r - slack
        }));
        let near = &*near;
        let visible = |b: f64| {
            if b.abs() > r || b < far_top {
                return false;
            }
            let (_, py) = rays.entry(b, r);
            if py < -1e-12 * r {
                return false;
            }
            let t_k = -(r * r - b * b).max(0.0).sqrt();
            !near.iter().any(|s| hidden_by(b, t_k, s))
        };
        visible_pieces(shelters, far_top, r, (sin, cos), cuts, out, visible);
    }

    proptest::proptest! {
        /// The graded bed contact's reject of a sphere whose contact
        /// circle's top lies below the whole segment (by `10⁻⁹` of its
        /// radius): the sphere's full contact test finds nothing, in both
        /// rebound models.
        #[test]
        fn a_segment_above_a_circle_does_not_touch_it(
            x in -0.01f64..0.01, dx in -0.006f64..0.006, rise in 0.0f64..0.004,
            r in 0.001f64..0.01, g in 0.0f64..1e-8, a_lowest in proptest::bool::ANY,
            u in -2.0f64..2.0, va in -2.0f64..2.0, vb in -2.0f64..2.0,
        ) {
            let low = r * (1.0 + 1e-9) * (1.0 + g) + f64::EPSILON * r;
            let (ya, yb) = if a_lowest { (low, low + rise) } else { (low + rise, low) };
            let a = Kinematics { x, y: ya, u, v: va };
            let b = Kinematics { x: x + dx, y: yb, u, v: vb };
            proptest::prop_assert!(a.y.min(b.y) > r * (1.0 + 1e-9));
            for model in [ReboundModel::Stochastic, ReboundModel::Geometric] {
                let hit = sphere_contact(model, &a, &b, b.x - a.x, b.y - a.y, 0.0, r);
                proptest::prop_assert!(hit.is_none(), "{model:?}: {hit:?}");
            }
        }
    }
}
