//! Foxglove `SceneUpdate` messages (JSON) for the viewer channels.
//!
//! Frame `world`: x streamwise, y across the slot, z up. Only the fields the
//! published schema requires are written, all of them.
//!
//! This module holds the Foxglove message types and the colours; the
//! scenes are in its submodules: the flow line and its profile
//! (`flow.rs`), the bed with the stage's note and the exchange's count
//! (`bed.rs`), the grains with their trails (`grains.rs`), a graded run's
//! classes (`classes.rs`), the running distributions
//! (`distributions.rs`), and the plotted values, rounded (`plots.rs`).

mod bed;
mod classes;
mod distributions;
mod flow;
mod grains;
mod plots;

pub use bed::*;
pub use classes::*;
pub use distributions::*;
pub use flow::*;
pub use grains::*;
pub use plots::*;

use serde::{Deserialize, Serialize};

/// `{sec, nsec}` time stamp or duration.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
pub struct Time {
    /// Whole seconds.
    pub sec: u64,
    /// Nanoseconds, `0..1e9`.
    pub nsec: u32,
}

impl Time {
    /// From integer nanoseconds.
    pub fn from_nanos(ns: u64) -> Time {
        Time {
            sec: ns / 1_000_000_000,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// `foxglove.Vector3`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Vector3 {
    /// x.
    pub x: f32,
    /// y.
    pub y: f32,
    /// z.
    pub z: f32,
}

/// `foxglove.Quaternion`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Quaternion {
    /// x.
    pub x: f32,
    /// y.
    pub y: f32,
    /// z.
    pub z: f32,
    /// w.
    pub w: f32,
}

/// `foxglove.Pose`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Pose {
    /// Position, m.
    pub position: Vector3,
    /// Orientation.
    pub orientation: Quaternion,
}

impl Pose {
    /// A pose at `(x, y, z)` (m) with no rotation; viewer coordinates are
    /// single precision (0.1 µm at 1 m), the data channels keep f64.
    pub fn at(x: f64, y: f64, z: f64) -> Pose {
        Pose {
            position: Vector3 {
                x: x as f32,
                y: y as f32,
                z: z as f32,
            },
            orientation: Quaternion {
                x: 0.0,
                y: 0.0,
                z: 0.0,
                w: 1.0,
            },
        }
    }
}

/// `foxglove.Color`, components in `[0, 1]`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Color {
    /// Red.
    pub r: f32,
    /// Green.
    pub g: f32,
    /// Blue.
    pub b: f32,
    /// Alpha.
    pub a: f32,
}

/// `foxglove.SpherePrimitive`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Sphere {
    /// Centre.
    pub pose: Pose,
    /// Diameters, m.
    pub size: Vector3,
    /// Colour.
    pub color: Color,
}

/// `foxglove.TextPrimitive`.
#[derive(Debug, Clone, Serialize)]
pub struct Text {
    /// Anchor.
    pub pose: Pose,
    /// Always face the camera.
    pub billboard: bool,
    /// Font size (pixels when scale invariant).
    pub font_size: f32,
    /// Same size at any zoom.
    pub scale_invariant: bool,
    /// Colour.
    pub color: Color,
    /// The text.
    pub text: String,
}

/// `foxglove.KeyValuePair`.
#[derive(Debug, Clone, Serialize)]
pub struct KeyValue {
    /// Key.
    pub key: &'static str,
    /// Value.
    pub value: String,
}

/// `foxglove.LinePrimitive` of type `LINE_STRIP` (0).
#[derive(Debug, Clone, Serialize)]
pub struct LineStrip {
    /// `LINE_STRIP` = 0.
    #[serde(rename = "type")]
    pub kind: u8,
    /// Origin of the points.
    pub pose: Pose,
    /// Line width (pixels when scale invariant).
    pub thickness: f32,
    /// Same width at any zoom.
    pub scale_invariant: bool,
    /// The points (`foxglove.Point3`), m.
    pub points: Vec<Vector3>,
    /// Colour of the whole line.
    pub color: Color,
    /// Unused, empty.
    pub colors: [(); 0],
    /// Unused, empty.
    pub indices: [(); 0],
}

/// `foxglove.SceneEntity` with spheres, lines and texts (the other
/// primitive lists are written empty, as the schema requires them).
#[derive(Debug, Clone, Serialize)]
pub struct Entity {
    /// Time stamp.
    pub timestamp: Time,
    /// Frame (`world`).
    pub frame_id: &'static str,
    /// Entity id (unique per topic; a newer entity replaces an older one).
    pub id: String,
    /// Zero: until replaced.
    pub lifetime: Time,
    /// Not locked to the frame.
    pub frame_locked: bool,
    /// Key/value metadata.
    pub metadata: Vec<KeyValue>,
    /// Unused, empty.
    pub arrows: [(); 0],
    /// Unused, empty.
    pub cubes: [(); 0],
    /// The spheres.
    pub spheres: Vec<Sphere>,
    /// Unused, empty.
    pub cylinders: [(); 0],
    /// Lines (a grain's trail).
    pub lines: Vec<LineStrip>,
    /// Unused, empty.
    pub triangles: [(); 0],
    /// Labels.
    pub texts: Vec<Text>,
    /// Unused, empty.
    pub models: [(); 0],
}

/// `foxglove.SceneUpdate` without deletions.
#[derive(Debug, Clone, Serialize)]
pub struct SceneUpdate {
    /// Unused, empty.
    pub deletions: [(); 0],
    /// The entities.
    pub entities: Vec<Entity>,
}

/// Bed spheres: grey (moving grains: by their speed, `speed_color`).
pub const BED_COLOR: Color = Color {
    r: 0.55,
    g: 0.55,
    b: 0.58,
    a: 1.0,
};
const LABEL_COLOR: Color = Color {
    r: 1.0,
    g: 1.0,
    b: 1.0,
    a: 1.0,
};

fn entity(
    t: Time,
    id: String,
    metadata: Vec<KeyValue>,
    spheres: Vec<Sphere>,
    texts: Vec<Text>,
) -> Entity {
    Entity {
        timestamp: t,
        frame_id: "world",
        id,
        lifetime: Time { sec: 0, nsec: 0 },
        frame_locked: false,
        metadata,
        arrows: [],
        cubes: [],
        spheres,
        cylinders: [],
        lines: Vec::new(),
        triangles: [],
        texts,
        models: [],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn note_texts(data: &[u8]) -> Vec<(String, f64, f64)> {
        let v: serde_json::Value = serde_json::from_slice(data).unwrap();
        let note = v["entities"]
            .as_array()
            .unwrap()
            .iter()
            .find(|e| e["id"] == "note")
            .expect("a note entity")
            .clone();
        note["texts"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| {
                let p = &t["pose"]["position"];
                (
                    t["text"].as_str().unwrap().to_string(),
                    p["x"].as_f64().unwrap(),
                    p["z"].as_f64().unwrap(),
                )
            })
            .collect()
    }

    #[test]
    fn a_graded_bed_is_drawn_sphere_by_sphere_and_convert_writes_it_again() {
        let framing = Framing::new(0.005, 0.02, 0.0);
        let place = framing.note_place();
        let note = StageNote {
            stage: "mpt",
            duration: 10.0,
            other: None,
            encoding: "msgpack",
            file: None,
        };
        let look = BedLook {
            diameters: vec![0.002, 0.008],
            order: vec![0, 1, 0, 0, 1],
        };
        let t = Time { sec: 0, nsec: 0 };
        let bed = serde_json::to_vec(&graded_bed_scene(t, &look, 0.022, &note, place)).unwrap();
        let v: serde_json::Value = serde_json::from_slice(&bed).unwrap();
        let spheres = v["entities"][0]["spheres"].as_array().unwrap();
        let x: Vec<f64> = spheres
            .iter()
            .map(|s| s["pose"]["position"]["x"].as_f64().unwrap())
            .collect();
        let want = [0.0, 0.005, 0.01, 0.012, 0.017];
        for (a, b) in x.iter().zip(want) {
            assert!((a - b).abs() < 1e-7, "{x:?}");
        }
        assert_eq!(spheres[1]["size"]["x"].as_f64().unwrap() as f32, 0.008f32);
        let c = bed_class_color(1);
        assert_eq!(spheres[1]["color"]["r"].as_f64().unwrap() as f32, c.r);
        let legend = v["entities"][0]["texts"][0]["text"].as_str().unwrap();
        assert!(legend.contains("2 mm blue, 8 mm orange"), "{legend}");
        // convert to json: the row drawn again, the note for json
        let json = renote_bed_scene(&bed, "json", true, 1).unwrap();
        let w: serde_json::Value = serde_json::from_slice(&json).unwrap();
        assert_eq!(w["entities"][0], v["entities"][0]);
        assert_eq!(note_texts(&json).len(), 1);
        let back = renote_bed_scene(&json, "msgpack", true, 1).unwrap();
        assert!(back == bed);
    }

    #[test]
    fn the_bed_note_marks_the_stage_end_and_msgpack_and_convert_rewrites_it() {
        let framing = Framing::new(0.004, 0.2, 0.0605);
        let note = StageNote {
            stage: "mpt",
            duration: 100.0,
            other: Some(("spt", 200.0)),
            encoding: "msgpack",
            file: None,
        };
        let t = Time { sec: 0, nsec: 0 };
        let place = framing.note_place();
        let bed = serde_json::to_vec(&bed_scene(t, 0.004, 50, 0.2, &note, place)).unwrap();
        let texts = note_texts(&bed);
        assert_eq!(texts.len(), 2);
        assert!(
            texts[0].0.contains("MPT stage: t = 0 to 100 s"),
            "{texts:?}"
        );
        assert!(
            texts[0].0.contains("SPT stage plays on to 200 s"),
            "{texts:?}"
        );
        assert!(texts[1].0.contains("msgpack"), "{texts:?}");
        assert!(texts[1].0.contains("bedload convert LOG --stage mpt"));
        // in the view, below its top, above the flow depth
        let top = place.top;
        for (_, x, z) in &texts {
            assert!(*x > 0.0 && *x < 0.2 && *z < top && *z > 0.0605, "{x} {z}");
        }
        // converted to json, one stage: one line, at the same place
        let json_alone = renote_bed_scene(&bed, "json", true, 1).unwrap();
        let renoted = note_texts(&json_alone);
        assert_eq!(renoted.len(), 1);
        assert_eq!(renoted[0].0, "MPT stage: t = 0 to 100 s");
        assert!((renoted[0].1 - texts[0].1).abs() < 1e-6);
        assert!((renoted[0].2 - texts[0].2).abs() < 1e-6);
        // the bed itself is unchanged
        let v: serde_json::Value = serde_json::from_slice(&json_alone).unwrap();
        let w: serde_json::Value = serde_json::from_slice(&bed).unwrap();
        assert_eq!(v["entities"][0], w["entities"][0]);
        // back to msgpack: the recorder's scene for one stage, byte for byte
        let back = renote_bed_scene(&json_alone, "msgpack", false, 1).unwrap();
        let alone = StageNote {
            other: None,
            ..note.clone()
        };
        let want = serde_json::to_vec(&bed_scene(t, 0.004, 50, 0.2, &alone, place)).unwrap();
        assert!(back == want);
        // a scene without a note is left alone
        let plain = serde_json::to_vec(&grains_scene(
            t,
            0.004,
            false,
            [(1, 0.1, 0.01, 0.5)].into_iter(),
            &Trails::new(),
        ))
        .unwrap();
        assert_eq!(renote_bed_scene(&plain, "json", true, 1), None);
        // a stage that is the longer one: no end mark
        let spt = StageNote {
            stage: "spt",
            duration: 200.0,
            other: Some(("mpt", 100.0)),
            encoding: "json",
            file: None,
        };
        assert_eq!(spt.lines(), vec!["SPT stage: t = 0 to 200 s".to_string()]);
        // a log with a file name: its convert command names it, quoted
        let named = StageNote {
            file: Some("my run.mcap".into()),
            ..note.clone()
        };
        let line = &named.lines()[1];
        assert!(
            line.ends_with("bedload convert 'my run.mcap' --stage mpt -o 'my run.mpt.json.mcap'"),
            "{line}"
        );
        let bed = serde_json::to_vec(&bed_scene(t, 0.004, 50, 0.2, &named, place)).unwrap();
        let back = renote_bed_scene(&bed, "msgpack", false, 1).unwrap();
        assert!(back == bed, "the name survives convert");
    }
}
