//! Graded sediment in the viewer (MODEL.md §18): the class colours, the
//! bed row drawn sphere by sphere at its own diameters, the legend line of
//! the bed scene's note, and the per-class count of the particle frames
//! (the viewer channel `/mpt/scene/classes`).

use super::*;

/// The class colours, finest class first (then repeated): blue, orange,
/// green, red, purple, brown, pink, olive (Tableau 10).
const CLASS_COLORS: [(f32, f32, f32, &str); 8] = [
    (0.12, 0.47, 0.71, "blue"),
    (1.00, 0.50, 0.05, "orange"),
    (0.17, 0.63, 0.17, "green"),
    (0.84, 0.15, 0.16, "red"),
    (0.58, 0.40, 0.74, "purple"),
    (0.55, 0.34, 0.29, "brown"),
    (0.89, 0.47, 0.76, "pink"),
    (0.74, 0.74, 0.13, "olive"),
];

/// How much darker a bed sphere is than a moving grain of its class.
const BED_SHADE: f32 = 0.6;

/// The colour of the moving grains of class `i`.
pub fn class_color(i: usize) -> Color {
    let (r, g, b, _) = CLASS_COLORS[i % CLASS_COLORS.len()];
    Color { r, g, b, a: 1.0 }
}

/// The colour of the bed spheres of class `i`: the class's, darker.
pub fn bed_class_color(i: usize) -> Color {
    let c = class_color(i);
    Color {
        r: c.r * BED_SHADE,
        g: c.g * BED_SHADE,
        b: c.b * BED_SHADE,
        a: 1.0,
    }
}

/// The name of class `i`'s colour.
pub fn class_color_name(i: usize) -> &'static str {
    CLASS_COLORS[i % CLASS_COLORS.len()].3
}

/// A diameter in mm for the viewer's texts (shortest form).
fn mm(d: f64) -> String {
    format!("{}", (d * 1e6).round() / 1e3)
}

/// The note's legend line of a graded run's classes (diameters `d_i`, m)
/// and of the grains' trails, drawn in the class colour (one class: in the
/// speed colour, [`speed_legend`]).
pub fn class_legend(diameters: &[f64]) -> String {
    let classes: Vec<String> = diameters
        .iter()
        .enumerate()
        .map(|(i, &d)| format!("{} mm {}", mm(d), class_color_name(i)))
        .collect();
    format!(
        "every sphere at its own diameter, coloured by class: {} (bed spheres darker); trails (last {TRAIL_S} s) in the class colour",
        classes.join(", ")
    )
}

/// The line of the bed scene's notes the legend is on (under the
/// exchange count's).
pub const LEGEND_LINE: usize = ExchangeCount::LINE + 1;
/// The line of the per-class count.
pub const CLASS_COUNT_LINE: usize = ExchangeCount::LINE + 2;

/// cm²/s per m²/s: the unit of [`ClassCount`]'s `q_i`.
pub const Q_CM2_S: f64 = 1e4;

/// The id of the [`ClassCount`] entity.
pub const CLASSES_ENTITY: &str = "classes";

/// The grains in motion per class at a particle frame of a graded run
/// (MODEL.md §18d): one entity `classes` on `/mpt/scene/classes`, its
/// numbers in the metadata (`N_i`, grains of class `i`; `q_i`, the
/// frame's `A3·d_i²·Σu/L` over them in cm²/s, to four significant digits
/// as the summary prints a rate: in m²/s a plot's tick labels would be
/// decimals of five places), which a Plot panel reads, and a line of text
/// in the 3-D panel. Viewer only: the state's `class` array holds the
/// same.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ClassCount {
    /// `N_i`.
    pub n: Vec<u32>,
    /// `q_i`, m²/s (written in cm²/s).
    pub q: Vec<f64>,
}

impl ClassCount {
    /// The entity at `t`, its text on the notes' [`CLASS_COUNT_LINE`].
    pub fn entity(&self, t: Time, place: NotePlace, diameters: &[f64]) -> Entity {
        let mut metadata = Vec::with_capacity(2 * self.n.len());
        let mut parts = Vec::with_capacity(self.n.len());
        for (i, (&n, &q)) in self.n.iter().zip(&self.q).enumerate() {
            metadata.push(KeyValue {
                key: class_key("N", i),
                value: n.to_string(),
            });
            metadata.push(KeyValue {
                key: class_key("q", i),
                value: round_sig(q * Q_CM2_S, 4).to_string(),
            });
            let d = diameters.get(i).map_or(String::new(), |&d| mm(d));
            parts.push(format!("{d} mm: N = {n}"));
        }
        let text = Text {
            pose: place.line(CLASS_COUNT_LINE),
            billboard: true,
            font_size: 14.0,
            scale_invariant: true,
            color: NOTE_COLOR,
            text: format!("grains in motion by class: {}", parts.join(", ")),
        };
        entity(t, CLASSES_ENTITY.into(), metadata, Vec::new(), vec![text])
    }

    /// The scene of the viewer channel: the entity alone.
    pub fn scene(&self, t: Time, place: NotePlace, diameters: &[f64]) -> SceneUpdate {
        SceneUpdate {
            deletions: [],
            entities: vec![self.entity(t, place, diameters)],
        }
    }
}

/// `N_0` … `N_15`, `q_0` … `q_15`: the metadata keys of [`ClassCount`].
pub fn class_key(what: &str, i: usize) -> &'static str {
    const N: [&str; 16] = [
        "N_0", "N_1", "N_2", "N_3", "N_4", "N_5", "N_6", "N_7", "N_8", "N_9", "N_10", "N_11",
        "N_12", "N_13", "N_14", "N_15",
    ];
    const Q: [&str; 16] = [
        "q_0", "q_1", "q_2", "q_3", "q_4", "q_5", "q_6", "q_7", "q_8", "q_9", "q_10", "q_11",
        "q_12", "q_13", "q_14", "q_15",
    ];
    let keys = if what == "N" { &N } else { &Q };
    keys[i.min(15)]
}

/// A graded bed row as the bed scene draws it: the class diameters and
/// each sphere's class, in row order (sphere 0 at `x = 0`).
#[derive(Debug, Clone, PartialEq)]
pub struct BedLook {
    /// `d_i`, m.
    pub diameters: Vec<f64>,
    /// The class of each sphere.
    pub order: Vec<u8>,
}

impl BedLook {
    /// The spheres: touching, `x_0 = 0`, `x_(k+1) = x_k + (d_(k) +
    /// d_(k+1))/2` (MODEL.md §18a; single precision in the viewer), each
    /// at its diameter and in its class's bed colour.
    pub fn spheres(&self) -> Vec<Sphere> {
        let mut x = 0.0;
        let mut out = Vec::with_capacity(self.order.len());
        for (k, &c) in self.order.iter().enumerate() {
            let d = self.diameters[usize::from(c)];
            if k > 0 {
                let before = self.diameters[usize::from(self.order[k - 1])];
                x += 0.5 * (before + d);
            }
            out.push(Sphere {
                pose: Pose::at(x, 0.0, 0.0),
                size: Vector3 {
                    x: d as f32,
                    y: d as f32,
                    z: d as f32,
                },
                color: bed_class_color(usize::from(c)),
            });
        }
        out
    }
}
