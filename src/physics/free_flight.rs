//! Free flight between contacts (MODEL.md §3, the paper's Eqs. 1–3),
//! integrated by classical fourth-order Runge–Kutta.

use super::flow::Flow;
use super::params::Params;

/// Kinematic state of one grain: centre `(x, y)` in m, velocity `(u, v)` in m/s.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Kinematics {
    /// Streamwise centre, m (not wrapped during a step).
    pub x: f64,
    /// Centre height above the bed-sphere centres, m.
    pub y: f64,
    /// Streamwise velocity, m/s.
    pub u: f64,
    /// Upward velocity, m/s.
    pub v: f64,
}

impl Kinematics {
    /// Linear interpolation between `self` (at 0) and `end` (at 1).
    #[inline]
    pub fn lerp(&self, end: &Kinematics, w: f64) -> Kinematics {
        Kinematics {
            x: self.x + w * (end.x - self.x),
            y: self.y + w * (end.y - self.y),
            u: self.u + w * (end.u - self.u),
            v: self.v + w * (end.v - self.v),
        }
    }

    #[inline]
    fn add_scaled(&self, k: &Kinematics, h: f64) -> Kinematics {
        Kinematics {
            x: self.x + h * k.x,
            y: self.y + h * k.y,
            u: self.u + h * k.u,
            v: self.v + h * k.v,
        }
    }

    /// All four components are finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.u.is_finite() && self.v.is_finite()
    }
}

/// Drag coefficient times relative speed, `C_D·|w|` with
/// `C_D = C_D∞ + 24/Re`, `Re = d·|w|/ν` (Eq. 3). Written as
/// `C_D∞·|w| + 24·ν/d` so that it stays finite at `|w| = 0` (`24·ν/d`
/// precomputed, [`MotionCoefficients::viscous_drag`]).
///
/// [`MotionCoefficients::viscous_drag`]: super::params::MotionCoefficients::viscous_drag
#[inline(always)]
pub fn drag_coefficient_times_speed(p: &Params, speed: f64) -> f64 {
    // Eq. 3
    p.drag_coefficient_inf * speed + p.motion.viscous_drag
}

/// Accelerations `(du/dt, dv/dt)` of a grain (Eqs. 1–2 divided by the
/// virtual mass) in a fluid of velocity `(U, V)` at its height:
/// `K·C_D·|w|·(U − u) + G_x` and `K·C_D·|w|·(V − v) − G_y`.
/// Inlined into each RK4 stage, so that one step is one function.
#[inline(always)]
pub fn acceleration(p: &Params, fluid_u: f64, fluid_v: f64, k: &Kinematics) -> (f64, f64) {
    let wu = fluid_u - k.u;
    let wv = fluid_v - k.v; // V = 0 in the mean flow (§2)
    let speed = (wu * wu + wv * wv).sqrt();
    let c = p.motion.drag_factor * drag_coefficient_times_speed(p, speed);
    // Eqs. 1–2
    (c * wu + p.motion.gravity_x, c * wv - p.motion.gravity_y)
}

/// The state's rate of change in a fluid of velocity `(U, V)`.
#[inline(always)]
fn derivative(p: &Params, fluid_u: f64, fluid_v: f64, k: &Kinematics) -> Kinematics {
    let (du, dv) = acceleration(p, fluid_u, fluid_v, k);
    Kinematics {
        x: k.u,
        y: k.v,
        u: du,
        v: dv,
    }
}

/// The state's rate of change in `flow` at its height.
#[inline(always)]
fn derivative_in<F: Flow>(p: &Params, flow: &F, k: &Kinematics) -> Kinematics {
    derivative(p, flow.velocity(k.y), flow.vertical_velocity(k.y), k)
}

/// One classical RK4 step of length `h` (s) of Eqs. 1–3 from `k`.
#[inline]
pub fn rk4_step<F: Flow>(p: &Params, flow: &F, k: &Kinematics, h: f64) -> Kinematics {
    // the first stage at the state the step starts from, which the flow
    // may already know (Flow::velocity_at_start)
    let k1 = derivative(
        p,
        flow.velocity_at_start(k.y),
        flow.vertical_velocity(k.y),
        k,
    );
    let k2 = derivative_in(p, flow, &k.add_scaled(&k1, 0.5 * h));
    let k3 = derivative_in(p, flow, &k.add_scaled(&k2, 0.5 * h));
    let k4 = derivative_in(p, flow, &k.add_scaled(&k3, h));
    let h6 = h / 6.0;
    Kinematics {
        x: k.x + h6 * (k1.x + 2.0 * k2.x + 2.0 * k3.x + k4.x),
        y: k.y + h6 * (k1.y + 2.0 * k2.y + 2.0 * k3.y + k4.y),
        u: k.u + h6 * (k1.u + 2.0 * k2.u + 2.0 * k3.u + k4.u),
        v: k.v + h6 * (k1.v + 2.0 * k2.v + 2.0 * k3.v + k4.v),
    }
}

/// Terminal fall speed in still water, m/s: the `w` at which drag balances
/// submerged weight, `K·C_D(w)·w² = G_y` (bisection on a monotone function).
pub fn settling_velocity(p: &Params) -> f64 {
    let balance =
        |w: f64| p.motion.drag_factor * drag_coefficient_times_speed(p, w) * w - p.motion.gravity_y;
    let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
    while balance(hi) < 0.0 {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if balance(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}
