//! The flow line: `U(y)` drawn over the bed, with its labels.

use super::*;

/// `foxglove.SceneEntity` with lines and texts (the mean flow profile).
#[derive(Debug, Clone, Serialize)]
pub struct LineEntity {
    /// Time stamp.
    pub timestamp: Time,
    /// Frame (`world`).
    pub frame_id: &'static str,
    /// Entity id.
    pub id: &'static str,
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
    /// Unused, empty.
    pub spheres: [(); 0],
    /// Unused, empty.
    pub cylinders: [(); 0],
    /// The lines.
    pub lines: Vec<LineStrip>,
    /// Unused, empty.
    pub triangles: [(); 0],
    /// Labels.
    pub texts: Vec<Text>,
    /// Unused, empty.
    pub models: [(); 0],
}

/// A `foxglove.SceneUpdate` of line entities.
#[derive(Debug, Clone, Serialize)]
pub struct LineScene {
    /// Unused, empty.
    pub deletions: [(); 0],
    /// The entities.
    pub entities: Vec<LineEntity>,
}

/// The id of the flow line's entity on `/mpt/scene/flow`.
pub const FLOW_ENTITY: &str = "flow";

/// Drawing scale of the mean flow profile: metres of x per m/s of `U`.
pub const FLOW_SCALE: f64 = 0.05;

/// Height of the flow line's label above the line's top, grain diameters
/// (its 14-pixel text clear of the line's end, and below the third line of
/// the bed scene's notes: `Framing::content_top`).
pub const FLOW_LABEL_D: f64 = 0.9;

/// Flow profile: blue.
const FLOW_COLOR: Color = Color {
    r: 0.12,
    g: 0.47,
    b: 0.85,
    a: 1.0,
};

/// The mean flow profile of a coupled run as a line strip in the plane of
/// the grains: the point `(x0 + FLOW_SCALE·U(y), 0, y)` for every
/// `every`-th cell, with the axis `x = x0` and a label giving the scale,
/// [`FLOW_LABEL_D`] grain diameters (`d`, m) above the line's top, so that
/// the line does not cross it. Its metadata carries the values the
/// layout's flow plots read, rounded (`scene::plots`): after the drawing
/// scale, `tau_wall` and `drag` (Pa, to 0.001 Pa, as the summary prints
/// them) and, cell by cell, `y` (mm, to 0.1 mm) and `U` (m/s, to
/// 0.001 m/s) of every cell.
pub fn flow_scene(
    t: Time,
    x0: f64,
    (y, u): (&[f64], &[f64]),
    (tau_wall, drag): (f64, f64),
    every: usize,
    d: f64,
) -> LineScene {
    let every = every.max(1);
    let mut metadata = Vec::with_capacity(3 + 2 * y.len());
    metadata.push(KeyValue {
        key: "scale_m_per_m_s",
        value: FLOW_SCALE.to_string(),
    });
    metadata.push(KeyValue {
        key: "tau_wall",
        value: Fixed(tau_wall, 3).to_string(),
    });
    metadata.push(KeyValue {
        key: "drag",
        value: Fixed(drag, 3).to_string(),
    });
    for (&y, &u) in y.iter().zip(u) {
        metadata.push(KeyValue {
            key: "y",
            value: mm(y).to_string(),
        });
        metadata.push(KeyValue {
            key: "U",
            value: Fixed(u, 3).to_string(),
        });
    }
    let pts: Vec<Vector3> = y
        .iter()
        .zip(u)
        .step_by(every)
        .map(|(&y, &u)| Vector3 {
            x: (x0 + FLOW_SCALE * u) as f32,
            y: 0.0,
            z: y as f32,
        })
        .collect();
    let top = y.last().copied().unwrap_or(0.0);
    let u_top = u.last().copied().unwrap_or(0.0);
    let axis = vec![
        Vector3 {
            x: x0 as f32,
            y: 0.0,
            z: 0.0,
        },
        Vector3 {
            x: x0 as f32,
            y: 0.0,
            z: top as f32,
        },
    ];
    let line = |points: Vec<Vector3>, thickness: f32, color: Color| LineStrip {
        kind: 0,
        pose: Pose::at(0.0, 0.0, 0.0),
        thickness,
        scale_invariant: true,
        points,
        color,
        colors: [],
        indices: [],
    };
    LineScene {
        deletions: [],
        entities: vec![LineEntity {
            timestamp: t,
            frame_id: "world",
            id: FLOW_ENTITY,
            lifetime: Time { sec: 0, nsec: 0 },
            frame_locked: false,
            metadata,
            arrows: [],
            cubes: [],
            spheres: [],
            cylinders: [],
            lines: vec![line(pts, 3.0, FLOW_COLOR), line(axis, 1.0, BED_COLOR)],
            triangles: [],
            texts: vec![Text {
                // centred over the line's top half, so that it stays in a
                // view that starts just left of x0
                pose: Pose::at(x0 + 0.5 * FLOW_SCALE * u_top, 0.0, top + FLOW_LABEL_D * d),
                billboard: true,
                font_size: 14.0,
                scale_invariant: true,
                color: FLOW_COLOR,
                text: format!("mean flow U(y): {} m per m/s", FLOW_SCALE),
            }],
            models: [],
        }],
    }
}
