//! The grains' scene: one sphere per grain (with its id, when labelled),
//! written per frame without re-allocating.

use std::fmt::Write as _;

use super::*;

/// The entity of one moving grain: `grain/ID` with its id in the metadata, a
/// sphere at `(x, 0, y)` and, with `labels`, its id as a text label just
/// above it.
fn grain_entity(t: Time, d: f64, labels: bool, id: u32, x: f64, y: f64) -> Entity {
    let mut e = entity(
        t,
        format!("grain/{id}"),
        vec![KeyValue {
            key: "id",
            value: id.to_string(),
        }],
        vec![Sphere {
            pose: Pose::at(x, 0.0, y),
            size: Vector3 {
                x: d as f32,
                y: d as f32,
                z: d as f32,
            },
            color: GRAIN_COLOR,
        }],
        vec![Text {
            pose: Pose::at(x, 0.0, label_height(y, d)),
            billboard: true,
            font_size: 14.0,
            scale_invariant: true,
            color: LABEL_COLOR,
            text: id.to_string(),
        }],
    );
    if !labels {
        e.texts.clear();
    }
    e
}

/// Height of a grain's label: just above the sphere.
fn label_height(y: f64, d: f64) -> f64 {
    y + 0.75 * d
}

/// One frame of moving grains, one entity per grain (`grain_entity`).
pub fn grains_scene(
    t: Time,
    d: f64,
    labels: bool,
    grains: impl Iterator<Item = (u32, f64, f64)>,
) -> SceneUpdate {
    SceneUpdate {
        deletions: [],
        entities: grains
            .map(|(id, x, y)| grain_entity(t, d, labels, id, x, y))
            .collect(),
    }
}

/// A value that varies from one grain entity to the next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Slot {
    Sec,
    Nsec,
    Id,
    SphereX,
    SphereZ,
    LabelX,
    LabelZ,
}

/// Writes [`grains_scene`] frames as JSON, byte for byte what `serde_json`
/// makes of them, without building them: the JSON of one grain entity is
/// made once by `serde_json` with a marker in each varying value, and cut at
/// the markers into constant pieces; a frame is then those pieces with the
/// values between them, each value formatted by `serde_json`. (Building and
/// serialising the structs cost 2 µs per grain, 4× the physics of a step.)
#[derive(Debug, Clone)]
pub struct GrainFrames {
    diameter: f64,
    labels: bool,
    /// `{"deletions":[],"entities":[` and `]}`.
    head: String,
    tail: String,
    /// The entity: constant pieces, each followed by a slot (none after the
    /// last); empty if a marker was not found exactly where expected, and
    /// then frames are built and serialised.
    pieces: Vec<(String, Option<Slot>)>,
}

impl GrainFrames {
    /// The template for grains of diameter `d`, m, with or without labels.
    pub fn new(d: f64, labels: bool) -> GrainFrames {
        // markers: values that serde_json writes as unique digit strings
        const SEC: u64 = 7_303_030_303_031;
        const NSEC: u32 = 707_070_707;
        const ID: u32 = 3_717_171_717;
        const FLOATS: [(f32, Slot); 4] = [
            (1_212_121.0, Slot::SphereX),
            (1_313_131.0, Slot::SphereZ),
            (1_414_141.0, Slot::LabelX),
            (1_515_151.0, Slot::LabelZ),
        ];
        let mut e = grain_entity(
            Time {
                sec: SEC,
                nsec: NSEC,
            },
            d,
            labels,
            ID,
            0.0,
            0.0,
        );
        e.spheres[0].pose.position.x = FLOATS[0].0;
        e.spheres[0].pose.position.z = FLOATS[1].0;
        if let Some(text) = e.texts.first_mut() {
            text.pose.position.x = FLOATS[2].0;
            text.pose.position.z = FLOATS[3].0;
        }
        let json = serde_json::to_string(&e).expect("a scene entity serialises");
        let mut marks: Vec<(usize, usize, Slot)> = Vec::new();
        let mut find = |text: String, slot: Slot| {
            for (at, m) in json.match_indices(&text) {
                marks.push((at, at + m.len(), slot));
            }
        };
        find(SEC.to_string(), Slot::Sec);
        find(NSEC.to_string(), Slot::Nsec);
        find(ID.to_string(), Slot::Id);
        for (v, slot) in FLOATS {
            find(serde_json::to_string(&v).expect("a float serialises"), slot);
        }
        marks.sort_by_key(|m| m.0);
        let mut pieces = Vec::new();
        // sec, nsec, the id (entity id, metadata, label), the positions
        if marks.len() != if labels { 9 } else { 6 } {
            marks.clear();
        }
        let mut from = 0;
        for (a, b, slot) in marks {
            pieces.push((json[from..a].to_string(), Some(slot)));
            from = b;
        }
        if from > 0 {
            pieces.push((json[from..].to_string(), None));
        }
        let frame = serde_json::to_string(&SceneUpdate {
            deletions: [],
            entities: vec![e],
        })
        .expect("a scene serialises");
        let at = frame.find(&json).expect("the entity is in its frame");
        GrainFrames {
            diameter: d,
            labels,
            head: frame[..at].to_string(),
            tail: frame[at + json.len()..].to_string(),
            pieces,
        }
    }

    /// Append the JSON of `grains_scene(t, d, grains)` to `out`, with a
    /// deletion of the entity of each grain in `gone` (grains deposited
    /// since the last frame, MODEL.md §15; empty otherwise).
    pub fn write(
        &self,
        out: &mut Vec<u8>,
        t: Time,
        gone: &[u32],
        grains: impl Iterator<Item = (u32, f64, f64)>,
    ) {
        let d = self.diameter;
        let start = out.len();
        if self.pieces.is_empty() {
            let _ = serde_json::to_writer(&mut *out, &grains_scene(t, d, self.labels, grains));
        } else {
            self.write_entities(out, t, grains);
        }
        if !gone.is_empty() {
            // `{"deletions":[` + one MATCHING_ID deletion per grain + the rest
            const EMPTY: &[u8] = b"{\"deletions\":[]";
            if out[start..].starts_with(EMPTY) {
                let rest = out.split_off(start + EMPTY.len() - 1);
                for (k, id) in gone.iter().enumerate() {
                    let sep = if k > 0 { "," } else { "" };
                    let _ = write!(
                        ByteWriter(out),
                        "{sep}{{\"timestamp\":{{\"sec\":{},\"nsec\":{}}},\"type\":0,\"id\":\"grain/{id}\"}}",
                        t.sec, t.nsec
                    );
                }
                out.extend_from_slice(&rest);
            }
        }
    }

    /// The frame's entities by the template.
    fn write_entities(
        &self,
        out: &mut Vec<u8>,
        t: Time,
        grains: impl Iterator<Item = (u32, f64, f64)>,
    ) {
        let d = self.diameter;
        out.extend_from_slice(self.head.as_bytes());
        // integers as serde_json writes them (itoa), each formatted once
        let (mut sec, mut nsec, mut idb) = (
            itoa::Buffer::new(),
            itoa::Buffer::new(),
            itoa::Buffer::new(),
        );
        let (sec, nsec) = (sec.format(t.sec).as_bytes(), nsec.format(t.nsec).as_bytes());
        for (k, (id, x, y)) in grains.enumerate() {
            if k > 0 {
                out.push(b',');
            }
            let id = idb.format(id).as_bytes();
            let (sx, sz) = (x as f32, y as f32);
            let (lx, lz) = (x as f32, label_height(y, d) as f32);
            for (piece, slot) in &self.pieces {
                out.extend_from_slice(piece.as_bytes());
                let float = match slot {
                    None => continue,
                    Some(Slot::Sec) => {
                        out.extend_from_slice(sec);
                        continue;
                    }
                    Some(Slot::Nsec) => {
                        out.extend_from_slice(nsec);
                        continue;
                    }
                    Some(Slot::Id) => {
                        out.extend_from_slice(id);
                        continue;
                    }
                    Some(Slot::SphereX) => sx,
                    Some(Slot::SphereZ) => sz,
                    Some(Slot::LabelX) => lx,
                    Some(Slot::LabelZ) => lz,
                };
                // writing a number into a Vec cannot fail
                let _ = serde_json::to_writer(&mut *out, &float);
            }
        }
        out.extend_from_slice(self.tail.as_bytes());
    }
}

/// `fmt::Write` into a byte buffer.
struct ByteWriter<'a>(&'a mut Vec<u8>);

impl std::fmt::Write for ByteWriter<'_> {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        self.0.extend_from_slice(s.as_bytes());
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_deletes_the_entities_of_grains_gone() {
        let f = GrainFrames::new(0.004, false);
        let t = Time { sec: 3, nsec: 5 };
        let mut out = Vec::new();
        f.write(&mut out, t, &[2, 9], [(4u32, 0.1, 0.006)].into_iter());
        let v: serde_json::Value = serde_json::from_slice(&out).unwrap();
        let del = v["deletions"].as_array().unwrap();
        assert_eq!(del.len(), 2);
        assert_eq!(del[1]["id"], "grain/9");
        assert_eq!(
            (
                del[0]["type"].as_u64(),
                del[0]["timestamp"]["nsec"].as_u64()
            ),
            (Some(0), Some(5))
        );
        assert_eq!(v["entities"][0]["id"], "grain/4");
        // without grains gone, the frame is the plain one
        let (mut a, mut b) = (Vec::new(), Vec::new());
        f.write(&mut a, t, &[], [(4u32, 0.1, 0.006)].into_iter());
        f.write_entities(&mut b, t, [(4u32, 0.1, 0.006)].into_iter());
        assert_eq!(a, b);
    }

    fn both(d: f64, labels: bool, t: Time, grains: &[(u32, f64, f64)]) -> (String, String) {
        let scene = grains_scene(t, d, labels, grains.iter().copied());
        let serde = serde_json::to_string(&scene).unwrap();
        let mut fast = Vec::new();
        GrainFrames::new(d, labels).write(&mut fast, t, &[], grains.iter().copied());
        (serde, String::from_utf8(fast).unwrap())
    }

    #[test]
    fn grain_frames_are_byte_for_byte_serde_json() {
        type Case = (f64, Time, Vec<(u32, f64, f64)>);
        let cases: [Case; 5] = [
            (0.004, Time { sec: 0, nsec: 0 }, vec![]),
            (
                0.004,
                Time {
                    sec: 1,
                    nsec: 10_000_000,
                },
                vec![(0, 0.0786, 0.0179)],
            ),
            (
                0.004,
                Time {
                    sec: 3599,
                    nsec: 998_000_000,
                },
                (0..40)
                    .map(|k| {
                        (
                            k * 7 + 1,
                            0.1 + f64::from(k) * 0.0123456789,
                            0.002 + f64::from(k) * 1e-4,
                        )
                    })
                    .collect(),
            ),
            (
                0.0021,
                Time {
                    sec: u64::MAX / 2,
                    nsec: 999_999_999,
                },
                vec![(u32::MAX, 2686.123456, 1e-9), (5, -0.0, 1e30)],
            ),
            (
                0.004,
                Time { sec: 7, nsec: 5 },
                vec![(3, f64::NAN, f64::INFINITY), (4, 1e-45, 3.4e38)],
            ),
        ];
        for ((d, t, grains), labels) in cases.iter().flat_map(|c| [(c, true), (c, false)]) {
            let (d, t) = (*d, *t);
            let frames = GrainFrames::new(d, labels);
            assert!(!frames.pieces.is_empty(), "d = {d}: no template");
            let (serde, fast) = both(d, labels, t, grains);
            assert_eq!(fast, serde, "d = {d}, t = {t:?}, {} grains", grains.len());
            assert_eq!(serde.contains("\"text\":"), labels && !grains.is_empty());
            // and the fallback without a template
            let plain = GrainFrames {
                pieces: Vec::new(),
                ..frames
            };
            let mut out = Vec::new();
            plain.write(&mut out, t, &[], grains.iter().copied());
            assert_eq!(String::from_utf8(out).unwrap(), serde);
        }
    }

    proptest::proptest! {
        #[test]
        fn grain_frames_match_serde_json_for_any_values(
            d in 1e-4..0.1f64,
            sec in 0u64..100_000,
            nsec in 0u32..1_000_000_000,
            labels in proptest::bool::ANY,
            grains in proptest::collection::vec((proptest::num::u32::ANY, -1e4..1e4f64, 0.0..1.0f64), 0..12),
        ) {
            let (serde, fast) = both(d, labels, Time { sec, nsec }, &grains);
            proptest::prop_assert_eq!(fast, serde);
        }
    }
}
