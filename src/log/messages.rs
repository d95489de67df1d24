//! Log messages: plain serde structs mirroring `LOG-FORMAT.md` (format 1).
//!
//! Field names and units are binding (see the format page). Every struct is
//! written on its own channel as a MessagePack map keyed by the field names
//! (`rmp_serde::to_vec_named`) or as a JSON object (`serde_json`), the
//! channel's encoding (see `encoding`). These types know nothing of the physics:
//! the recorder converts physics events into them.

use serde::{Deserialize, Serialize};

use super::encoding::{Encode, EncodeError, Encoding, JsonMap, MapSink, MsgpackMap};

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
    /// The step's entrainment candidates not made because the bed there was
    /// covered (MODEL.md §15; only with `bed.exchange = "rate"`, else absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub blocked: Option<u32>,
    /// The step's entrainment candidates not made because `N` was at its
    /// cap (as `blocked`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub capped: Option<u32>,
    /// The class index of each grain, id order (MODEL.md §18; only with
    /// more than one class, else absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub class: Option<Vec<u8>>,
    /// Pairs of grains overlapping at the step's end (MODEL.md §18b; as
    /// `class`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub overlaps: Option<u32>,
    /// The step's `blocked` by the candidates' class, class order (MODEL.md
    /// §18c; only with more than one class and `bed.exchange = "rate"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub blocked_class: Option<Vec<u32>>,
    /// The step's `capped` by the candidates' class (as `blocked_class`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub capped_class: Option<Vec<u32>>,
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
    /// The grain's class (MODEL.md §18; only with more than one class).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub class: Option<u8>,
    /// The contacted bed sphere's index in the row (as `class`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sphere: Option<u32>,
    /// The visible arc was empty and the true tangent was used (MODEL.md
    /// §18b; as `class`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hidden: Option<bool>,
}

/// Why a grain was picked up (`bedload.Pickup.cause`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PickupCause {
    /// The §7 pick-up after a stop, and the SPT start.
    Rebound,
    /// A grain entrained from the bed (MODEL.md §15).
    Entrainment,
}

/// `bedload.Pickup`: a pick-up after a stop (and the start of the SPT
/// stage), or an entrainment from the bed (MODEL.md §15).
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
    /// Why (only with `bed.exchange = "rate"`; a reader takes an absent
    /// cause as `rebound`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cause: Option<PickupCause>,
    /// The grain's class (MODEL.md §18; only with more than one class).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub class: Option<u8>,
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
    /// Streamwise velocity of `i` before the collision (Eq. 12), m/s.
    pub ui_in: f64,
    /// Upward velocity of `i` before, m/s.
    pub vi_in: f64,
    /// Streamwise velocity of `j` before, m/s.
    pub uj_in: f64,
    /// Upward velocity of `j` before, m/s.
    pub vj_in: f64,
    /// Streamwise velocity of `i` after (Eq. 12), m/s.
    pub ui_out: f64,
    /// Upward velocity of `i` after, m/s.
    pub vi_out: f64,
    /// Streamwise velocity of `j` after, m/s.
    pub uj_out: f64,
    /// Upward velocity of `j` after, m/s.
    pub vj_out: f64,
    /// The class of `i` (MODEL.md §18; only with more than one class).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub class_i: Option<u8>,
    /// The class of `j` (as `class_i`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub class_j: Option<u8>,
}

impl State {
    /// The fields, in order, to a map sink: the one list behind both
    /// encodings of the recorder's most frequent message (written every
    /// step; serde's machinery cost as much as the step's physics at the
    /// paper's size). A new field is one more line here.
    #[inline(always)]
    pub fn write_fields<S: MapSink>(&self, s: &mut S) -> Result<(), EncodeError> {
        s.begin(
            9 + u8::from(!self.uf.is_empty())
                + u8::from(!self.vf.is_empty())
                + u8::from(self.blocked.is_some())
                + u8::from(self.capped.is_some())
                + u8::from(self.class.is_some())
                + u8::from(self.overlaps.is_some())
                + u8::from(self.blocked_class.is_some())
                + u8::from(self.capped_class.is_some()),
        );
        s.f64("t", self.t);
        s.uint("step", self.step);
        s.u32s("id", &self.id);
        s.f64s("x", &self.x);
        s.f64s("xu", &self.xu);
        s.f64s("y", &self.y);
        s.f64s("u", &self.u);
        s.f64s("v", &self.v);
        s.uint("multi", u64::from(self.multi));
        // the fluctuations (MODEL.md §13), each only when not empty
        if !self.uf.is_empty() {
            s.f64s("uf", &self.uf);
        }
        if !self.vf.is_empty() {
            s.f64s("vf", &self.vf);
        }
        // the exchange counts (MODEL.md §15), each only when present
        if let Some(b) = self.blocked {
            s.uint("blocked", u64::from(b));
        }
        if let Some(c) = self.capped {
            s.uint("capped", u64::from(c));
        }
        // graded sediment (MODEL.md §18), only with more than one class
        if let Some(c) = &self.class {
            s.u8s("class", c);
        }
        if let Some(o) = self.overlaps {
            s.uint("overlaps", u64::from(o));
        }
        if let Some(b) = &self.blocked_class {
            s.u32s("blocked_class", b);
        }
        if let Some(c) = &self.capped_class {
            s.u32s("capped_class", c);
        }
        s.end()
    }

    /// Append this message as MessagePack to `out`: byte for byte what
    /// `rmp_serde::encode::write_named` makes of it.
    pub fn write_msgpack(&self, out: &mut Vec<u8>) {
        let n = self.id.len();
        // keys, t, step, multi and array headers: under 100 bytes
        out.reserve(100 + n * (5 + 5 * 9));
        // MessagePack cannot fail
        let _ = self.write_fields(&mut MsgpackMap(out));
    }

    /// Append this message as JSON to `out`: byte for byte what
    /// `serde_json::to_writer` makes of it; a non-finite number is an error
    /// naming its field (the bytes appended are then not valid data).
    pub fn write_json(&self, out: &mut Vec<u8>) -> Result<(), EncodeError> {
        out.reserve(80 + self.id.len() * (11 + 5 * 24));
        self.write_fields(&mut JsonMap::new(out))
    }
}

impl Encode for State {
    fn encode(&self, enc: Encoding, out: &mut Vec<u8>) -> Result<(), EncodeError> {
        match enc {
            Encoding::Msgpack => {
                self.write_msgpack(out);
                Ok(())
            }
            Encoding::Json => self.write_json(out),
        }
    }
}

impl Encode for BedCollision {}
impl Encode for Pickup {}
impl Encode for ParticleCollision {}
impl Encode for FlowProfile {}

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
            exchange in proptest::option::of((proptest::num::u32::ANY, proptest::num::u32::ANY)),
            graded in proptest::option::of((proptest::num::u8::ANY, proptest::num::u32::ANY)),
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
                blocked: exchange.map(|e| e.0),
                capped: exchange.map(|e| e.1),
                // class indices across the one-byte boundary of MessagePack
                class: graded.map(|g| grains.iter().map(|x| (x.0 as u8).wrapping_add(g.0)).collect()),
                overlaps: graded.map(|g| g.1),
                blocked_class: graded.zip(exchange).map(|(g, e)| vec![e.0, g.1, 0]),
                capped_class: graded.zip(exchange).map(|(g, e)| vec![e.1, u32::from(g.0)]),
            };
            let mut fast = Vec::new();
            s.write_msgpack(&mut fast);
            let serde = rmp_serde::to_vec_named(&s).unwrap();
            proptest::prop_assert_eq!(fast, serde);
            // JSON: serde_json's bytes when every float is finite, and the
            // same values back
            let mut json = Vec::new();
            let finite = [s.t].iter().chain(&s.x).all(|x| x.is_finite());
            match s.write_json(&mut json) {
                Ok(()) => {
                    proptest::prop_assert!(finite);
                    proptest::prop_assert_eq!(&json, &serde_json::to_vec(&s).unwrap());
                    let back: State = serde_json::from_slice(&json).unwrap();
                    proptest::prop_assert_eq!(back, s);
                }
                Err(e) => proptest::prop_assert!(!finite, "{}", e),
            }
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
                blocked: Some(3),
                capped: Some(0),
                class: Some((0..n).map(|i| (i % 3) as u8).collect()),
                overlaps: Some(70_000),
                blocked_class: Some(vec![1, 2, 0]),
                capped_class: Some(vec![0, 0, 0]),
            };
            let mut fast = vec![7u8]; // appends after what is there
            s.write_msgpack(&mut fast);
            assert_eq!(fast[0], 7);
            assert!(fast[1..] == rmp_serde::to_vec_named(&s).unwrap()[..], "{n}");
        }
    }

    #[test]
    fn state_json_refuses_non_finite_numbers() {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let s = State {
                id: vec![0, 1],
                x: vec![0.5, 0.6],
                xu: vec![0.5, 0.6],
                y: vec![0.004, 0.005],
                u: vec![1.0, 1.1],
                v: vec![-0.1, bad],
                ..State::default()
            };
            let e = s.write_json(&mut Vec::new()).unwrap_err();
            assert!(e.to_string().contains("`v`"), "{e}");
        }
    }

    #[test]
    fn state_json_extreme_floats_round_trip() {
        let xs = vec![
            f64::MIN_POSITIVE,
            5e-324,
            f64::MAX,
            -0.0,
            0.1 + 0.2,
            1e21,
            1e-7,
            123456789.0,
        ];
        let n = xs.len();
        let s = State {
            t: 0.30000000000000004,
            step: u64::MAX,
            id: (0..n as u32).map(|i| i * 500_000_000).collect(),
            x: xs.clone(),
            xu: xs.clone(),
            y: xs.clone(),
            u: xs.clone(),
            v: xs.clone(),
            multi: u32::MAX,
            uf: xs,
            vf: Vec::new(),
            blocked: Some(u32::MAX),
            capped: None,
            class: Some(vec![0, 1, 255, 15, 16, 127, 128, 2]),
            overlaps: Some(0),
            blocked_class: Some(vec![u32::MAX, 0]),
            capped_class: None,
        };
        let mut json = Vec::new();
        s.write_json(&mut json).unwrap();
        assert_eq!(json, serde_json::to_vec(&s).unwrap());
        let back: State = serde_json::from_slice(&json).unwrap();
        for (a, b) in back.x.iter().zip(&s.x) {
            assert_eq!(a.to_bits(), b.to_bits(), "{a} {b}");
        }
        assert_eq!(back, s);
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
