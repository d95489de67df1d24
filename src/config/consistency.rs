//! The Table 1 consistency checks (MODEL.md §9): each input against what
//! the others imply.

use super::*;

impl Config {
    /// Table 1 consistency (MODEL.md §9): each derived value beside its input,
    /// and whether they differ by more than 10 %.
    pub fn consistency_checks(&self) -> Vec<ConsistencyCheck> {
        let s = self.particle.density_ratio;
        let g = self.fluid.gravity;
        let d = self.particle.diameter;
        let u_star = self.flow.shear_velocity;
        let checks = [
            (
                "u* (flow.shear_velocity)",
                "sqrt(g·h·I_e)",
                u_star,
                (g * self.flow.depth * self.flow.energy_slope).sqrt(),
                "m/s",
            ),
            (
                "τ* (sizing.tau_star)",
                "u*²/((s−1)·g·d)",
                self.sizing.tau_star,
                u_star * u_star / ((s - 1.0) * g * d),
                "",
            ),
            (
                "U_m (flow.bulk_velocity)",
                "depth mean of the log law",
                self.flow.bulk_velocity,
                self.flow().depth_mean_velocity(),
                "m/s",
            ),
        ];
        checks
            .into_iter()
            .map(
                |(input, derived_from, value, derived, unit)| ConsistencyCheck {
                    input,
                    derived_from,
                    value,
                    derived,
                    unit,
                    warn: (value - derived).abs() > 0.1 * derived.abs(),
                },
            )
            .collect()
    }
}
