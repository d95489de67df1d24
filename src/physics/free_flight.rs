//! Free flight between contacts (MODEL.md §3, the paper's Eqs. 1–3),
//! integrated by classical fourth-order Runge–Kutta. The force law itself
//! is [`super::forces`].

use super::flow::Flow;
use super::forces::{acceleration, FluidSample};
use super::grain::{GrainClass, Kinematics};

/// The state's rate of change in the fluid `f` (Eqs. 1–3 by [`acceleration`]).
#[inline(always)]
fn derivative(c: &GrainClass, f: &FluidSample, k: &Kinematics) -> Kinematics {
    let (du, dv) = acceleration(c, f, k);
    Kinematics {
        x: k.u,
        y: k.v,
        u: du,
        v: dv,
    }
}

/// One classical RK4 step of length `h` (s) of Eqs. 1–3 from `k` for a
/// grain of class `c`, the force law evaluated in every stage from what
/// `flow` returns for the grain there.
#[inline]
pub fn rk4_step<F: Flow>(c: &GrainClass, flow: &F, k: &Kinematics, h: f64) -> Kinematics {
    // the first stage at the state the step starts from, which the flow
    // may already know (Flow::sample_at_start)
    let k1 = derivative(c, &flow.sample_at_start(c, k.y), k);
    let s2 = k.add_scaled(&k1, 0.5 * h);
    let k2 = derivative(c, &flow.sample(c, s2.y), &s2);
    let s3 = k.add_scaled(&k2, 0.5 * h);
    let k3 = derivative(c, &flow.sample(c, s3.y), &s3);
    let s4 = k.add_scaled(&k3, h);
    let k4 = derivative(c, &flow.sample(c, s4.y), &s4);
    let h6 = h / 6.0;
    Kinematics {
        x: k.x + h6 * (k1.x + 2.0 * k2.x + 2.0 * k3.x + k4.x),
        y: k.y + h6 * (k1.y + 2.0 * k2.y + 2.0 * k3.y + k4.y),
        u: k.u + h6 * (k1.u + 2.0 * k2.u + 2.0 * k3.u + k4.u),
        v: k.v + h6 * (k1.v + 2.0 * k2.v + 2.0 * k3.v + k4.v),
    }
}
