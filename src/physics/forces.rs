//! The force law of free flight (MODEL.md §3, Eqs. 1–3): a grain's
//! acceleration as a sum of named terms.
//!
//! Each term is one function of the grain's class, its state and the
//! [`FluidSample`] the flow returns for it; [`acceleration`] adds them. The
//! added mass enters through the virtual mass `s + C_M` that every term is
//! divided by (the class's [`MotionCoefficients`]). The two-way coupling's
//! source (MODEL.md §12) uses the same drag term.
//!
//! [`MotionCoefficients`]: super::grain::MotionCoefficients

use super::grain::GrainClass;
use super::grain::Kinematics;

/// What the fluid is at a grain, as the force terms need it: the fluid
/// velocity the grain sees at its centre and, with §17a's lift, the
/// streamwise velocity at its top and bottom, m/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FluidSample {
    /// Streamwise fluid velocity `U`, m/s.
    pub u: f64,
    /// Vertical fluid velocity `V`, m/s (zero in the mean flow, §2).
    pub v: f64,
    /// `U_f(y + d/2)` and `U_f(y − d/2)`, m/s, when the lift is on (MODEL.md
    /// §17a; the flow does not evaluate them otherwise).
    pub top_bottom: Option<(f64, f64)>,
}

impl FluidSample {
    /// A sample without §17a's top and bottom velocities.
    #[inline(always)]
    pub fn at_centre(u: f64, v: f64) -> FluidSample {
        FluidSample {
            u,
            v,
            top_bottom: None,
        }
    }
}

/// The fluid's velocity relative to the grain, `w = (U − u, V − v)`, and its
/// magnitude `|w|`, m/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Relative {
    /// `U − u`, m/s.
    pub u: f64,
    /// `V − v`, m/s.
    pub v: f64,
    /// `|w|`, m/s.
    pub speed: f64,
}

/// The relative velocity of the fluid `f` to the grain in state `k`.
#[inline(always)]
pub fn relative_velocity(f: &FluidSample, k: &Kinematics) -> Relative {
    let u = f.u - k.u;
    let v = f.v - k.v;
    Relative {
        u,
        v,
        speed: (u * u + v * v).sqrt(),
    }
}

/// Drag coefficient times relative speed, `C_D·|w|` with
/// `C_D = C_D∞ + 24/Re`, `Re = d·|w|/ν` (Eq. 3). Written as
/// `C_D∞·|w| + 24·ν/d` so that it stays finite at `|w| = 0`.
#[inline(always)]
pub fn drag_coefficient_times_speed(c: &GrainClass, speed: f64) -> f64 {
    // Eq. 3
    c.drag_coefficient_inf * speed + c.motion.viscous_drag
}

/// Drag over the virtual mass, `K·C_D·|w|·w`, m/s² (Eqs. 1–2, first terms).
#[inline(always)]
pub fn drag(c: &GrainClass, w: &Relative) -> (f64, f64) {
    let rate = c.motion.drag_factor * drag_coefficient_times_speed(c, w.speed);
    (rate * w.u, rate * w.v)
}

/// Submerged weight normal to the bed over the virtual mass, `G_y =
/// (s − 1)·g·cos θ/(s + C_M)`, m/s², acting downward (Eq. 2).
#[inline(always)]
pub fn submerged_weight(c: &GrainClass) -> f64 {
    c.motion.gravity_y
}

/// The weight's component along the slope over the virtual mass, `G_x =
/// (s − 1)·g·sin θ/(s + C_M)`, m/s², acting downstream (Eq. 1).
#[inline(always)]
pub fn slope(c: &GrainClass) -> f64 {
    c.motion.gravity_x
}

/// Shear lift over the virtual mass, `K·C_L·(w_T² − w_B²)`, m/s², upward
/// positive (MODEL.md §17a, Wiberg & Smith 1985), with `w_T = U_f(y + d/2) −
/// u` and `w_B = U_f(y − d/2) − u`: towards the side where the fluid passes
/// the grain faster, so a grain faster than the mean of the two is pushed
/// down. Nothing is clipped. `None` when the lift is off or the sample has no
/// top and bottom velocities.
#[inline(always)]
pub fn lift(c: &GrainClass, f: &FluidSample, k: &Kinematics) -> Option<f64> {
    let factor = c.lift_factor?;
    let (top, bottom) = f.top_bottom?;
    // MODEL §17a: w_T = U_f(y + d/2) − u, w_B = U_f(y − d/2) − u
    let w_t = top - k.u;
    let w_b = bottom - k.u;
    Some(factor * (w_t * w_t - w_b * w_b))
}

/// Accelerations `(du/dt, dv/dt)` of a grain of class `c` in state `k` in
/// the fluid `f`: the sum of the terms (Eqs. 1–2 divided by the virtual
/// mass). Inlined into each RK4 stage, so that one step is one function.
#[inline(always)]
pub fn acceleration(c: &GrainClass, f: &FluidSample, k: &Kinematics) -> (f64, f64) {
    let w = relative_velocity(f, k);
    let (drag_x, drag_y) = drag(c, &w);
    // Eqs. 1–2: drag + slope, drag − weight (+ §17a's lift, vertical only)
    let ay = drag_y - submerged_weight(c);
    match lift(c, f, k) {
        Some(l) => (drag_x + slope(c), ay + l),
        None => (drag_x + slope(c), ay),
    }
}

/// Terminal fall speed in still water, m/s: the `w` at which drag balances
/// submerged weight, `K·C_D(w)·w² = G_y` (bisection on a monotone function).
pub fn settling_velocity(c: &GrainClass) -> f64 {
    let balance = |w: f64| {
        c.motion.drag_factor * drag_coefficient_times_speed(c, w) * w - submerged_weight(c)
    };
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

#[cfg(test)]
mod tests {
    use super::*;

    fn class() -> GrainClass {
        GrainClass::new(0.005, &crate::physics::grain::tests::material())
    }

    #[test]
    fn the_sum_is_drag_plus_weight_and_slope() {
        let c = class();
        let k = Kinematics {
            x: 0.0,
            y: 0.01,
            u: 0.3,
            v: -0.1,
        };
        let f = FluidSample::at_centre(1.0, 0.0);
        let (ax, ay) = acceleration(&c, &f, &k);
        // by hand: w = (0.7, 0.1), |w| = sqrt(0.5); C_D|w| = 0.4|w| + 24e-6/0.005
        let speed = 0.5f64.sqrt();
        let rate = 0.75 / (3.15 * 0.005) * (0.4 * speed + 24e-6 / 0.005);
        let g_y = 1.65 * 9.81 / 3.15;
        assert!((ax - rate * 0.7).abs() < 1e-12);
        assert!((ay - (rate * 0.1 - g_y)).abs() < 1e-12);
    }

    #[test]
    fn a_grain_at_the_fluid_velocity_only_sinks() {
        let c = class();
        let k = Kinematics {
            x: 0.0,
            y: 0.01,
            u: 1.0,
            v: 0.0,
        };
        let (ax, ay) = acceleration(&c, &FluidSample::at_centre(1.0, 0.0), &k);
        assert_eq!(ax, 0.0);
        assert_eq!(ay, -submerged_weight(&c));
    }

    #[test]
    fn at_the_settling_velocity_drag_balances_weight() {
        let c = class();
        let w = settling_velocity(&c);
        let k = Kinematics {
            x: 0.0,
            y: 0.01,
            u: 0.0,
            v: -w,
        };
        let (_, ay) = acceleration(&c, &FluidSample::at_centre(0.0, 0.0), &k);
        assert!(ay.abs() < 1e-9, "{ay}");
    }
}
