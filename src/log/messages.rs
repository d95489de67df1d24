//! Log messages: plain serde structs mirroring `LOG-FORMAT.md` (format 1).
//!
//! Field names and units are binding (see the format page). Every struct is
//! serialised with `rmp_serde::to_vec_named` (a MessagePack map keyed by the
//! field names) on its own channel. These types know nothing of the physics:
//! the recorder converts physics events into them.

use serde::{Deserialize, Serialize};

/// `bedload.State`: the end-of-step state of every particle (struct of arrays,
/// ordered by id). Step 0 is the initial state.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Time, s.
    pub t: f64,
    /// Step index.
    pub step: u64,
    /// Particle ids, stable for the run.
    pub id: Vec<u32>,
    /// Centre, streamwise, wrapped into `[0, L)`, m.
    pub x: Vec<f64>,
    /// Centre, streamwise, unwrapped, m.
    pub xu: Vec<f64>,
    /// Centre height above the bed-sphere centres, m.
    pub y: Vec<f64>,
    /// Streamwise velocity, m/s.
    pub u: Vec<f64>,
    /// Upward velocity, m/s.
    pub v: Vec<f64>,
    /// Particles that took part in more than one event in this step.
    pub multi: u32,
}

/// `bedload.BedCollision`: one contact with the bed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BedCollision {
    /// Contact instant, s.
    pub t: f64,
    /// Step that contains the contact.
    pub step: u64,
    /// Particle id.
    pub id: u32,
    /// Centre at contact, wrapped, m.
    pub x: f64,
    /// Centre at contact, unwrapped, m.
    pub xu: f64,
    /// Centre height at contact, m.
    pub y: f64,
    /// Incoming velocity, m/s.
    pub u_in: f64,
    /// Incoming velocity, m/s.
    pub v_in: f64,
    /// Outgoing velocity (Eq. 4), m/s.
    pub u_out: f64,
    /// Outgoing velocity (Eq. 4), m/s.
    pub v_out: f64,
    /// Incidence angle, rad.
    pub theta_in: f64,
    /// Angle of the (hypothetical) repulsive plane, rad.
    pub alpha: f64,
    /// The uniform random number drawn for Eq. 5; absent in geometric mode.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub xi: Option<f64>,
    /// Whether the particle stopped (deposition) instead of rebounding.
    pub stopped: bool,
}

/// `bedload.Pickup`: a pick-up after a stop (and the start of the SPT stage).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pickup {
    /// Time, s.
    pub t: f64,
    /// Step that contains the pick-up.
    pub step: u64,
    /// Particle id.
    pub id: u32,
    /// Centre, wrapped, m.
    pub x: f64,
    /// Centre, unwrapped, m.
    pub xu: f64,
    /// Centre height, m.
    pub y: f64,
    /// Velocity given at pick-up, m/s.
    pub u: f64,
    /// Velocity given at pick-up, m/s.
    pub v: f64,
}

/// `bedload.ParticleCollision`: one particle–particle contact (Eqs. 7–12).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParticleCollision {
    /// Contact instant, s.
    pub t: f64,
    /// Step that contains the contact.
    pub step: u64,
    /// Id of the first particle (the lower id).
    pub i: u32,
    /// Id of the second particle.
    pub j: u32,
    /// Contact instant as a fraction of the whole step.
    pub r_c: f64,
    /// Tangent angle of Eq. 11, rad.
    pub phi: f64,
    /// Centre of `i` at contact, wrapped, m.
    pub xi: f64,
    /// Centre of `i` at contact, m.
    pub yi: f64,
    /// Centre of `j` at contact, wrapped, m.
    pub xj: f64,
    /// Centre of `j` at contact, m.
    pub yj: f64,
    /// Velocities before and after (Eq. 12), m/s.
    pub ui_in: f64,
    pub vi_in: f64,
    pub uj_in: f64,
    pub vj_in: f64,
    pub ui_out: f64,
    pub vi_out: f64,
    pub uj_out: f64,
    pub vj_out: f64,
}

impl State {
    /// Append this message as MessagePack to `out`: byte for byte what
    /// `rmp_serde::encode::write_named` makes of it (a map keyed by the
    /// field names, in their order; integers in their shortest form), with
    /// `rmp`'s encoders called directly. It is the recorder's most frequent
    /// message, written every step; serde's machinery cost as much as the
    /// step's physics at the paper's size.
    pub fn write_msgpack(&self, out: &mut Vec<u8>) {
        use rmp::encode::{write_array_len, write_f64, write_map_len, write_str, write_uint};
        // writing into a Vec cannot fail
        let f64s = |out: &mut Vec<u8>, key: &str, v: &[f64]| {
            let _ = write_str(out, key);
            let _ = write_array_len(out, v.len() as u32);
            for &x in v {
                let _ = write_f64(out, x);
            }
        };
        let _ = write_map_len(out, 9);
        let _ = write_str(out, "t");
        let _ = write_f64(out, self.t);
        let _ = write_str(out, "step");
        let _ = write_uint(out, self.step);
        let _ = write_str(out, "id");
        let _ = write_array_len(out, self.id.len() as u32);
        for &i in &self.id {
            let _ = write_uint(out, u64::from(i));
        }
        f64s(out, "x", &self.x);
        f64s(out, "xu", &self.xu);
        f64s(out, "y", &self.y);
        f64s(out, "u", &self.u);
        f64s(out, "v", &self.v);
        let _ = write_str(out, "multi");
        let _ = write_uint(out, u64::from(self.multi));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    proptest::proptest! {
        #[test]
        fn state_msgpack_is_rmp_serde_byte_for_byte(
            t in proptest::num::f64::ANY,
            step in proptest::num::u64::ANY,
            multi in proptest::num::u32::ANY,
            grains in proptest::collection::vec(
                (proptest::num::u32::ANY, proptest::num::f64::ANY, -1e4..1e4f64, 0.0..1.0f64, -3.0..3.0f64, -3.0..3.0f64),
                0..40,
            ),
        ) {
            let s = State {
                t,
                step,
                id: grains.iter().map(|g| g.0).collect(),
                x: grains.iter().map(|g| g.1).collect(),
                xu: grains.iter().map(|g| g.2).collect(),
                y: grains.iter().map(|g| g.3).collect(),
                u: grains.iter().map(|g| g.4).collect(),
                v: grains.iter().map(|g| g.5).collect(),
                multi,
            };
            let mut fast = Vec::new();
            s.write_msgpack(&mut fast);
            let serde = rmp_serde::to_vec_named(&s).unwrap();
            proptest::prop_assert_eq!(fast, serde);
        }
    }

    #[test]
    fn state_msgpack_small_and_large_integers() {
        for (step, id, multi) in [
            (0u64, 0u32, 0u32),
            (127, 128, 255),
            (256, 65_535, 65_536),
            (u64::MAX, u32::MAX, u32::MAX),
        ] {
            let s = State {
                step,
                id: vec![id],
                x: vec![0.5],
                xu: vec![0.5],
                y: vec![0.004],
                u: vec![1.0],
                v: vec![-0.1],
                multi,
                ..State::default()
            };
            let mut fast = Vec::new();
            s.write_msgpack(&mut fast);
            assert_eq!(
                fast,
                rmp_serde::to_vec_named(&s).unwrap(),
                "{step} {id} {multi}"
            );
        }
    }
}
