//! Limits that refuse a run before it starts, naming the field, rather
//! than fail late: a step count no run could finish, a log larger than a
//! disk holds, a flow so fast that one step's contact search would not
//! finish, and a cap on the grains in motion below what the sizing will
//! give. The bounds are far beyond every documented case (the paper's run
//! is 10⁵ steps per stage, a 40 MB log, and a grain moves 0.7 d per step).

use crate::config::{Config, ConfigError};
use crate::formulas;

/// Most steps of one stage: 10⁹ (10,000 times the paper's; days of wall
/// time at the recorder's speed, and the bound below which step counts
/// and simulated times stay exact).
pub const MAX_STAGE_STEPS: f64 = 1e9;

/// Largest estimated log: 1 TB.
pub const MAX_LOG_BYTES: f64 = 1e12;

/// Bytes per SPT step in the log (one grain; measured ~80 B compressed at
/// the default settings, taken twice for the estimate).
const SPT_BYTES_PER_STEP: f64 = 160.0;

/// Bytes per grain and MPT step (measured ~62 B compressed, taken twice).
const MPT_BYTES_PER_GRAIN_STEP: f64 = 128.0;

/// Farthest the flow may carry a grain in one step, in d: 100 (the
/// paper's flow carries one 0.7 d). Beyond it one step's bed contact
/// search runs over as many bed spheres as the grain passes.
pub const MAX_STEP_TRAVEL_D: f64 = 100.0;

/// The checks of this module, in order (called by [`Config::validate`]).
pub fn check(c: &Config) -> Result<(), ConfigError> {
    step_counts(c)?;
    step_travel(c)?;
    let n = n_lower_bound(c);
    max_particles(c, n)?;
    log_size(c, n)
}

fn refuse(field: &str, value: f64, allowed: String) -> ConfigError {
    ConfigError::OutOfRange {
        field: field.to_string(),
        value: num(value),
        allowed,
    }
}

/// A number as written, or in exponent form when very large or small.
fn num(v: f64) -> String {
    if v != 0.0 && !(1e-4..1e9).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}

/// The field to name for a stage's step count: its duration, or `time.dt`
/// when the duration alone would not exceed the bound at the paper's Δt.
fn steps_field(c: &Config, duration_field: &'static str, duration: f64) -> (&'static str, f64) {
    let scaled = c.scaled.is_some();
    let long = duration / Config::paper().time.dt > MAX_STAGE_STEPS;
    match (scaled, long) {
        (true, true) => (
            if duration_field == "spt.duration" {
                "scaled.spt_duration_tg"
            } else {
                "scaled.mpt_duration_tg"
            },
            duration,
        ),
        (true, false) => ("scaled.dt_tg", c.time.dt),
        (false, true) => (duration_field, duration),
        (false, false) => ("time.dt", c.time.dt),
    }
}

fn step_counts(c: &Config) -> Result<(), ConfigError> {
    for (field, duration) in [
        ("spt.duration", c.spt.duration),
        ("mpt.duration", c.mpt.duration),
    ] {
        let steps = duration / c.time.dt;
        if steps > MAX_STAGE_STEPS {
            let (name, value) = steps_field(c, field, duration);
            return Err(refuse(
                name,
                value,
                format!(
                    "{field} / time.dt = {} s / {} s = {steps:.3e} steps, more than the {MAX_STAGE_STEPS:.0e} steps a stage may take (docs/robustness.md, Limits)",
                    num(duration),
                    num(c.time.dt)
                ),
            ));
        }
    }
    Ok(())
}

fn step_travel(c: &Config) -> Result<(), ConfigError> {
    let d = c.particle.diameter;
    let travel = c.flow.bulk_velocity * c.time.dt / d;
    if travel > MAX_STEP_TRAVEL_D {
        let (field, value) = match &c.scaled {
            Some(s) => ("scaled.shields", s.shields),
            None => ("time.dt", c.time.dt),
        };
        return Err(refuse(
            field,
            value,
            format!(
                "a flow that carries a grain at most {MAX_STEP_TRAVEL_D} d per step: the bulk velocity {:.4e} m/s × Δt {} s = {travel:.3e} d, and one step's contact search would pass as many bed spheres (docs/robustness.md, Limits)",
                c.flow.bulk_velocity,
                num(c.time.dt)
            ),
        ));
    }
    Ok(())
}

/// The least `N` the sizing can give (MODEL.md §8.2): `sizing.n_particles`
/// if set, else `q_B·L/(A₃·d²·ū)` at an SPT mean velocity `ū` of twice the
/// bulk velocity, which no grain reaches.
pub fn n_lower_bound(c: &Config) -> u32 {
    if let Some(n) = c.sizing.n_particles {
        return n;
    }
    let d = c.particle.diameter;
    let q_b = c.sizing.formula.dimensionless_rate(c.sizing.tau_star)
        * formulas::transport_scale(c.particle.density_ratio, c.fluid.gravity, d);
    let flux = formulas::transport_rate(d, 2.0 * c.flow.bulk_velocity, 1.0);
    let l = c.sizing.length.unwrap_or(c.sizing.nominal_length);
    let n = (q_b * l / flux).floor();
    if n.is_finite() {
        (n.min(f64::from(u32::MAX)) as u32).max(2)
    } else {
        2
    }
}

fn max_particles(c: &Config, n: u32) -> Result<(), ConfigError> {
    match c.exchange.max_particles {
        Some(cap) if cap < n => Err(refuse(
            "exchange.max_particles",
            f64::from(cap),
            format!(
                "at least the MPT stage's initial N, which the sizing makes at least {n} here{}",
                if c.sizing.n_particles.is_some() {
                    " (sizing.n_particles)"
                } else {
                    " (q_B·L over the flux of a grain at twice the bulk velocity, MODEL §8.2)"
                }
            ),
        )),
        _ => Ok(()),
    }
}

/// The log's estimated size, bytes, for an MPT stage of at least `n` grains.
pub fn log_estimate(c: &Config, n: u32) -> f64 {
    let spt = c.spt.duration / c.time.dt;
    let mpt = c.mpt.duration / c.time.dt;
    spt * SPT_BYTES_PER_STEP + mpt * f64::from(n) * MPT_BYTES_PER_GRAIN_STEP
}

fn log_size(c: &Config, n: u32) -> Result<(), ConfigError> {
    let bytes = log_estimate(c, n);
    if bytes > MAX_LOG_BYTES {
        let spt = c.spt.duration / c.time.dt * SPT_BYTES_PER_STEP;
        let (field, value) = if spt * 2.0 > bytes {
            ("spt.duration", c.spt.duration)
        } else {
            ("mpt.duration", c.mpt.duration)
        };
        return Err(refuse(
            field,
            value,
            format!(
                "a log the disk can hold: this run's is estimated at {:.3e} bytes (at least {n} grains in the MPT stage), more than the {:.0e} bytes a run may write (docs/robustness.md, Limits)",
                bytes, MAX_LOG_BYTES
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with(sets: &[&str]) -> Result<Config, ConfigError> {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Config::build("paper", None, &sets)
    }

    #[test]
    fn the_paper_is_far_inside_every_limit() {
        let c = Config::paper();
        assert!(c.spt.duration / c.time.dt * 1e3 < MAX_STAGE_STEPS);
        assert!(c.flow.bulk_velocity * c.time.dt / c.particle.diameter < 1.0);
        assert!(log_estimate(&c, n_lower_bound(&c)) * 1e3 < MAX_LOG_BYTES);
        assert!(check(&c).is_ok());
    }

    #[test]
    fn limits_name_their_field() {
        let field = |sets: &[&str]| match with(sets) {
            Err(ConfigError::OutOfRange { field, .. }) => field,
            other => panic!("{sets:?}: {other:?}"),
        };
        assert_eq!(field(&["time.dt=1e-8"]), "time.dt");
        assert_eq!(field(&["mpt.duration=1e300"]), "mpt.duration");
        assert_eq!(
            field(&["exchange.max_particles=1"]),
            "exchange.max_particles"
        );
        // the sized N of the paper is far above the lower bound's 2
        assert!(n_lower_bound(&Config::paper()) >= 2);
    }
}
