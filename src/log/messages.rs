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
    /// Turbulent fluctuation `u'` of the step, m/s (MODEL.md §13; only
    /// with `flow.turbulence = "langevin"`, else absent).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub uf: Vec<f64>,
    /// Turbulent fluctuation `v'` of the step, m/s (as `uf`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub vf: Vec<f64>,
}

/// `bedload.FlowProfile`: the coupled fluid column (MODEL.md §12), every
/// `log.flow_every` steps on `/mpt/flow`, plus one at step 0.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FlowProfile {
    /// Time, s.
    pub t: f64,
    /// Step index of the update.
    pub step: u64,
    /// Cell-centre heights above the bed-sphere centres, m.
    pub y: Vec<f64>,
    /// `U_seen` at the centres, m/s.
    pub u: Vec<f64>,
    /// The grains' drag per unit volume of the last update, `ρ·F_j`, N/m³.
    pub f: Vec<f64>,
    /// Fluid stress on the bed `τ_w`, Pa.
    pub tau_wall: f64,
    /// Grain-borne stress `ρ·Σ F_j·Δy`, Pa.
    pub drag: f64,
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
    /// the MessagePack markers written directly (MessagePack specification,
    /// "int", "float", "str", "array", "map"). It is the recorder's most
    /// frequent message, written every step; serde's machinery cost as much
    /// as the step's physics at the paper's size.
    pub fn write_msgpack(&self, out: &mut Vec<u8>) {
        let n = self.id.len();
        // keys, t, step, multi and array headers: under 100 bytes
        out.reserve(100 + n * (5 + 5 * 9));
        // fixmap of 9 (11 with the fluctuations); fixstr "t"; float 64
        let turbulent = !self.uf.is_empty() || !self.vf.is_empty();
        let fields = 9 + u8::from(!self.uf.is_empty()) + u8::from(!self.vf.is_empty());
        out.extend_from_slice(&[0x80 | fields, 0xa1, b't']);
        mp_f64(out, self.t);
        out.extend_from_slice(b"\xa4step");
        mp_uint(out, self.step);
        out.extend_from_slice(b"\xa2id");
        mp_array_len(out, n);
        for &i in &self.id {
            mp_uint(out, u64::from(i));
        }
        out.extend_from_slice(b"\xa1x");
        mp_f64s(out, &self.x);
        out.extend_from_slice(b"\xa2xu");
        mp_f64s(out, &self.xu);
        out.extend_from_slice(b"\xa1y");
        mp_f64s(out, &self.y);
        out.extend_from_slice(b"\xa1u");
        mp_f64s(out, &self.u);
        out.extend_from_slice(b"\xa1v");
        mp_f64s(out, &self.v);
        out.extend_from_slice(b"\xa5multi");
        mp_uint(out, u64::from(self.multi));
        if turbulent {
            self.write_fluctuations(out);
        }
    }

    /// The `uf`, `vf` arrays (MODEL.md §13), each only when not empty.
    #[cold]
    fn write_fluctuations(&self, out: &mut Vec<u8>) {
        if !self.uf.is_empty() {
            out.extend_from_slice(b"\xa2uf");
            mp_f64s(out, &self.uf);
        }
        if !self.vf.is_empty() {
            out.extend_from_slice(b"\xa2vf");
            mp_f64s(out, &self.vf);
        }
    }
}

/// An unsigned integer in its shortest MessagePack form.
#[inline(always)]
fn mp_uint(out: &mut Vec<u8>, v: u64) {
    if v < 128 {
        out.push(v as u8);
    } else if v < 1 << 8 {
        out.extend_from_slice(&[0xcc, v as u8]);
    } else if v < 1 << 16 {
        out.push(0xcd);
        out.extend_from_slice(&(v as u16).to_be_bytes());
    } else if v < 1 << 32 {
        out.push(0xce);
        out.extend_from_slice(&(v as u32).to_be_bytes());
    } else {
        out.push(0xcf);
        out.extend_from_slice(&v.to_be_bytes());
    }
}

/// A MessagePack array header.
#[inline(always)]
fn mp_array_len(out: &mut Vec<u8>, n: usize) {
    if n < 16 {
        out.push(0x90 | n as u8);
    } else if n < 1 << 16 {
        out.push(0xdc);
        out.extend_from_slice(&(n as u16).to_be_bytes());
    } else {
        out.push(0xdd);
        out.extend_from_slice(&(n as u32).to_be_bytes());
    }
}

/// A MessagePack float 64.
#[inline(always)]
fn mp_f64(out: &mut Vec<u8>, x: f64) {
    let mut b = [0xcb; 9];
    b[1..].copy_from_slice(&x.to_be_bytes());
    out.extend_from_slice(&b);
}

/// A MessagePack array of float 64s.
#[inline(always)]
fn mp_f64s(out: &mut Vec<u8>, v: &[f64]) {
    mp_array_len(out, v.len());
    for &x in v {
        mp_f64(out, x);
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
            turbulent in proptest::bool::ANY,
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
                uf: if turbulent { grains.iter().map(|g| g.4 * 0.1).collect() } else { Vec::new() },
                vf: if turbulent { grains.iter().map(|g| g.5 * 0.1).collect() } else { Vec::new() },
            };
            let mut fast = Vec::new();
            s.write_msgpack(&mut fast);
            let serde = rmp_serde::to_vec_named(&s).unwrap();
            proptest::prop_assert_eq!(fast, serde);
        }
    }

    #[test]
    fn state_msgpack_of_a_hundred_thousand_grains() {
        // array lengths of 16 bits and of 32 bits
        for n in [65_535usize, 100_000] {
            let s = State {
                t: 1.5,
                step: 750,
                id: (0..n as u32).collect(),
                x: (0..n).map(|i| i as f64 * 1e-3).collect(),
                xu: (0..n).map(|i| -(i as f64)).collect(),
                y: vec![0.004; n],
                u: vec![1.0; n],
                v: vec![-0.1; n],
                multi: 3,
                uf: vec![0.01; n],
                vf: vec![-0.02; n],
            };
            let mut fast = vec![7u8]; // appends after what is there
            s.write_msgpack(&mut fast);
            assert_eq!(fast[0], 7);
            assert!(fast[1..] == rmp_serde::to_vec_named(&s).unwrap()[..], "{n}");
        }
    }

    #[test]
    fn state_msgpack_small_and_large_integers() {
        for (step, id, multi) in [
            (0u64, 0u32, 0u32),
            (127, 128, 255),
            (256, 65_535, 65_536),
            (u64::MAX, u32::MAX, u32::MAX),
            (1 << 32, 1 << 31, 1 << 16),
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
