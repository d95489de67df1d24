//! The bed scene: the bed spheres in the frame of the stage, the stage's
//! note and the exchange's count.

use super::*;

/// What the 3-D panel of a stage shows: a window of the domain, from the
/// side (x to the right, z up), used by the layouts ([`crate::log::layout`]) for
/// the camera and the grid, and by the bed scene for its notes.
///
/// The window is the whole domain up to [`Framing::MAX_WINDOW_D`] grain
/// diameters (0.4 m at d = 4 mm: a grain about 15 pixels wide across a
/// 1,700-pixel panel, and the saltation layer a third of its height, so
/// that hops can be followed), else the first that much of it; its height
/// reaches `top` (the flow depth of a coupled run, whose profile is drawn,
/// or [`Framing::LAYER_TOP_D`] diameters for the saltation layer).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Framing {
    /// Grain diameter, m.
    pub d: f64,
    /// Domain length `L`, m.
    pub length: f64,
    /// Streamwise extent shown: `[0, width]`, m.
    pub width: f64,
    /// Visible height of the panel, m.
    pub height: f64,
    /// Camera target (centre of the view): x, z, m.
    pub centre: [f64; 2],
    /// Grid spacing, m.
    pub grid_step: f64,
}

impl Framing {
    /// Widest window, grain diameters.
    pub const MAX_WINDOW_D: f64 = 100.0;
    /// Top of the window without a drawn flow profile, grain diameters.
    pub const LAYER_TOP_D: f64 = 8.0;
    /// Width over height of the 3-D panel the layouts assume (it spans the
    /// window's width at the top of a 1920 × 1080 screen: about 1,680 by
    /// 260 pixels beside Lichtblick's sidebar).
    pub const ASPECT: f64 = 6.0;
    /// Vertical field of view, degrees (narrow: nearly orthographic).
    pub const FOVY_DEG: f64 = 15.0;

    /// The window for grains of diameter `d` in a domain of length `length`
    /// whose drawn content reaches `top` (m above the bed-sphere centres).
    pub fn new(d: f64, length: f64, top: f64) -> Framing {
        let width = length.min(Self::MAX_WINDOW_D * d);
        let (left, bottom) = (-2.0 * d, -1.5 * d);
        // room above the content for the notes of the bed scene
        let z_span = top.max(Self::LAYER_TOP_D * d) + 5.0 * d - bottom;
        let height = ((width + 3.0 * d) / Self::ASPECT).max(z_span);
        // the window's left edge at `left`, or the window centred when the
        // height (the flow depth) makes the view wider than it
        let centre = [
            (left + 0.5 * Self::ASPECT * height).min(0.5 * width),
            bottom + 0.5 * height,
        ];
        // the smallest of 1, 2, 5 × 10^k m giving at most 60 lines across
        let raw = width / 60.0;
        let decade = 10f64.powf(raw.log10().floor());
        let grid_step = [1.0, 2.0, 5.0, 10.0]
            .iter()
            .map(|m| m * decade)
            .find(|s| *s >= raw)
            .unwrap_or(10.0 * decade);
        Framing {
            d,
            length,
            width,
            height,
            centre,
            grid_step,
        }
    }

    /// The top of the drawn content for [`Framing::new`]: the flow depth
    /// `depth` when the profile is drawn (`coupled`), raised by a line of
    /// the notes when the [`ExchangeCount`] text is drawn too (`exchange`),
    /// so that it stays above the profile's label; else 0 (the saltation
    /// layer).
    pub fn content_top(d: f64, depth: f64, coupled: bool, exchange: bool) -> f64 {
        match (coupled, exchange) {
            (false, _) => 0.0,
            (true, false) => depth,
            (true, true) => depth + NotePlace::LINE_D * d,
        }
    }

    /// Camera distance for [`Framing::height`] at [`Framing::FOVY_DEG`].
    pub fn distance(&self) -> f64 {
        0.5 * self.height / (0.5 * Self::FOVY_DEG).to_radians().tan()
    }

    /// Where the notes of the bed scene go: near the top of the view.
    pub fn note_place(&self) -> NotePlace {
        NotePlace {
            x: 0.5 * self.width,
            top: self.centre[1] + 0.5 * self.height,
            d: self.d,
        }
    }
}

/// The anchor of the bed scene's notes: centred at `x`, the first line
/// 1.5 `d` below `top` (m), the next ones 1.3 `d` apart. Kept in the note's
/// metadata, so that `convert` writes its note at the same place.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NotePlace {
    /// Centre of the lines, m.
    pub x: f64,
    /// Top of the view, m.
    pub top: f64,
    /// Grain diameter, m (the line spacing).
    pub d: f64,
}

impl NotePlace {
    /// Spacing of the lines, grain diameters.
    pub const LINE_D: f64 = 1.3;

    pub(super) fn line(&self, k: usize) -> Pose {
        Pose::at(
            self.x,
            0.0,
            self.top - (1.5 + Self::LINE_D * k as f64) * self.d,
        )
    }
}

/// What the bed scene's notes say: the stage's span on the time axis, and
/// when the data channels cannot be plotted by Foxglove or Lichtblick.
#[derive(Debug, Clone, PartialEq)]
pub struct StageNote {
    /// `spt` or `mpt`.
    pub stage: &'static str,
    /// Planned duration of the stage, s.
    pub duration: f64,
    /// The other stage of the log and its duration, s, when it has one.
    pub other: Option<(&'static str, f64)>,
    /// Message encoding of the data channels (`msgpack`, `json`).
    pub encoding: &'static str,
    /// The log's file name, when known (the `convert` command names it;
    /// else it says `LOG`).
    pub file: Option<String>,
}

impl StageNote {
    /// The lines of the note.
    pub fn lines(&self) -> Vec<String> {
        let up = |s: &str| s.to_uppercase();
        let mut lines = vec![match self.other {
            Some((other, t)) if t > self.duration => format!(
                "{} stage: t = 0 to {} s. The {} stage plays on to {t} s on this time axis: after {} s these grains stand still",
                up(self.stage), self.duration, up(other), self.duration
            ),
            _ => format!("{} stage: t = 0 to {} s", up(self.stage), self.duration),
        }];
        if self.encoding != crate::log::topics::JSON {
            let (log, out) = match &self.file {
                Some(f) => {
                    let out = std::path::Path::new(f)
                        .with_extension(format!("{}.json.mcap", self.stage))
                        .display()
                        .to_string();
                    (quoted(f), quoted(&out))
                }
                None => ("LOG".to_string(), format!("{}.json.mcap", self.stage)),
            };
            lines.push(format!(
                "The data channels are {}, which Foxglove and Lichtblick do not decode (plots stay empty): bedload convert {log} --stage {} -o {out}",
                self.encoding, self.stage
            ));
        }
        lines
    }

    /// The note as an entity of the bed scene (`note`), its fields in the
    /// metadata so that `convert` can rewrite it ([`renote_bed_scene`]).
    fn entity(&self, t: Time, place: NotePlace) -> Entity {
        let mut metadata = vec![
            KeyValue {
                key: "stage",
                value: self.stage.to_string(),
            },
            KeyValue {
                key: "duration",
                value: self.duration.to_string(),
            },
            KeyValue {
                key: "encoding",
                value: self.encoding.to_string(),
            },
            KeyValue {
                key: "x",
                value: place.x.to_string(),
            },
            KeyValue {
                key: "top",
                value: place.top.to_string(),
            },
            KeyValue {
                key: "d",
                value: place.d.to_string(),
            },
        ];
        if let Some(f) = &self.file {
            metadata.push(KeyValue {
                key: "file",
                value: f.clone(),
            });
        }
        if let Some((other, t)) = self.other {
            metadata.push(KeyValue {
                key: "other_stage",
                value: other.to_string(),
            });
            metadata.push(KeyValue {
                key: "other_duration",
                value: t.to_string(),
            });
        }
        let texts = self
            .lines()
            .into_iter()
            .enumerate()
            .map(|(k, text)| Text {
                pose: place.line(k),
                billboard: true,
                font_size: 14.0,
                scale_invariant: true,
                color: NOTE_COLOR,
                text,
            })
            .collect();
        entity(t, "note".into(), metadata, Vec::new(), texts)
    }
}

/// A file name in single quotes for a POSIX shell (a `'` in it as `'\''`).
fn quoted(f: &str) -> String {
    format!("'{}'", f.replace('\'', "'\\''"))
}

/// The grains in motion at a particle frame of an exchange run (MODEL.md
/// §15), the viewer channel `/mpt/scene/exchange`: one entity `exchange`, a
/// line of text in the 3-D panel under the bed scene's notes, and its
/// numbers in the metadata, which a Plot panel reads (Foxglove and
/// Lichtblick message paths cannot take an array's length, so `N` is not
/// plottable from `/mpt/state`). Viewer only: the data channels hold the
/// same in their events and arrays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ExchangeCount {
    /// Grains in motion: the frame's step's `N`.
    pub n: usize,
    /// Entrainments (`/mpt/pickup`, cause `entrainment`) since the stage's
    /// start.
    pub entrained: u64,
    /// Entrainments since the previous frame.
    pub entrained_since: u64,
    /// Depositions (`/mpt/bed`, `stopped`) since the stage's start.
    pub deposited: u64,
    /// Depositions since the previous frame.
    pub deposited_since: u64,
}

impl ExchangeCount {
    /// The line of the bed scene's notes ([`NotePlace`]) the text is on:
    /// under both possible note lines.
    pub const LINE: usize = 2;

    /// The entity `exchange`: metadata `N`, `entrained`, `deposited` (since
    /// the start), `entrained_since`, `deposited_since` (since the previous
    /// frame) and, only in a frame with an entrainment (a deposition) since
    /// the previous one, `N_entrainment` (`N_deposition`) = `N`: the marks
    /// of the layout's `N(t)` plot.
    pub fn entity(&self, t: Time, place: NotePlace) -> Entity {
        let kv = |key: &'static str, v: u64| KeyValue {
            key,
            value: v.to_string(),
        };
        let n = self.n as u64;
        let mut metadata = vec![
            kv("N", n),
            kv("entrained", self.entrained),
            kv("deposited", self.deposited),
            kv("entrained_since", self.entrained_since),
            kv("deposited_since", self.deposited_since),
        ];
        if self.entrained_since > 0 {
            metadata.push(kv("N_entrainment", n));
        }
        if self.deposited_since > 0 {
            metadata.push(kv("N_deposition", n));
        }
        let text = Text {
            pose: place.line(Self::LINE),
            billboard: true,
            font_size: 14.0,
            scale_invariant: true,
            color: NOTE_COLOR,
            text: format!(
                "N = {n} grains in motion; since t = 0: {} entrained, {} deposited",
                self.entrained, self.deposited
            ),
        };
        entity(t, EXCHANGE_ENTITY.into(), metadata, Vec::new(), vec![text])
    }

    /// The count as it stood at the previous frame (`n` its `N`), with no
    /// events since: written just before this frame's at the same time, so
    /// that `N(t)` is drawn as a step.
    pub fn before(&self) -> ExchangeCount {
        ExchangeCount {
            n: self.n,
            entrained: self.entrained - self.entrained_since,
            entrained_since: 0,
            deposited: self.deposited - self.deposited_since,
            deposited_since: 0,
        }
    }

    /// The scene of the viewer channel: the entity alone.
    pub fn scene(&self, t: Time, place: NotePlace) -> SceneUpdate {
        SceneUpdate {
            deletions: [],
            entities: vec![self.entity(t, place)],
        }
    }
}

/// The id of the [`ExchangeCount`] entity.
pub const EXCHANGE_ENTITY: &str = "exchange";

/// Notes: dark grey.
pub(super) const NOTE_COLOR: Color = Color {
    r: 0.2,
    g: 0.2,
    b: 0.2,
    a: 1.0,
};

/// The bed scene of `convert`'s output: its note rewritten for the output's
/// data `encoding`, without the other stage when only one is kept; the
/// scene is written again from its metadata, so that it is byte for byte
/// the recorder's in that encoding. With `every` > 1 (`convert --every`),
/// the note says that the state and grain frames are thinned, by the
/// product of this stride and any earlier one. `None` when `data` is not a
/// bed scene with a note (it is then copied as it is).
pub fn renote_bed_scene(
    data: &[u8],
    encoding: &'static str,
    alone: bool,
    every: u64,
) -> Option<Vec<u8>> {
    let v: serde_json::Value = serde_json::from_slice(data).ok()?;
    let entities = v.get("entities")?.as_array()?;
    let find = |id: &str| {
        entities
            .iter()
            .find(|e| e.get("id").and_then(|i| i.as_str()) == Some(id))
    };
    let meta = |e: &serde_json::Value| -> Option<std::collections::BTreeMap<String, String>> {
        let kvs = e.get("metadata")?.as_array()?.iter();
        kvs.map(|kv| {
            Some((
                kv.get("key")?.as_str()?.to_string(),
                kv.get("value")?.as_str()?.to_string(),
            ))
        })
        .collect()
    };
    let (bed, note) = (find("bed")?, find("note")?);
    let (bed_meta, note_meta) = (meta(bed)?, meta(note)?);
    let num =
        |m: &std::collections::BTreeMap<String, String>, k: &str| m.get(k)?.parse::<f64>().ok();
    let stage = |k: &str| match note_meta.get(k).map(String::as_str) {
        Some("spt") => Some("spt"),
        Some("mpt") => Some("mpt"),
        _ => None,
    };
    let other = match (
        alone,
        stage("other_stage"),
        num(&note_meta, "other_duration"),
    ) {
        (false, Some(s), Some(t)) => Some((s, t)),
        _ => None,
    };
    let note_v = StageNote {
        stage: stage("stage")?,
        duration: num(&note_meta, "duration")?,
        other,
        encoding,
        file: note_meta.get("file").cloned(),
    };
    let place = NotePlace {
        x: num(&note_meta, "x")?,
        top: num(&note_meta, "top")?,
        d: num(&note_meta, "d")?,
    };
    let n_bed: u32 = bed_meta.get("n_bed")?.parse().ok()?;
    let length = num(&bed_meta, "length_m")?;
    let t: Time = serde_json::from_value(bed.get("timestamp")?.clone()).ok()?;
    // a graded bed (MODEL.md §18): its row from the metadata
    let graded = match (bed_meta.get(CLASS_DIAMETERS_KEY), bed_meta.get(ORDER_KEY)) {
        (Some(d), Some(o)) => Some(BedLook {
            diameters: serde_json::from_str(d).ok()?,
            order: serde_json::from_str(o).ok()?,
        }),
        _ => None,
    };
    if let Some(look) = &graded {
        let classes = look.diameters.len();
        if look.order.len() != n_bed as usize
            || look.order.iter().any(|&c| usize::from(c) >= classes)
        {
            return None;
        }
    } else {
        let d = bed
            .get("spheres")?
            .get(0)
            .map_or(Some(place.d), |s| s.get("size")?.get("x")?.as_f64())?;
        if (d as f32) != (place.d as f32) {
            return None;
        }
    }
    let before: u64 = match note_meta.get(THINNED_KEY) {
        Some(k) => k.parse().ok()?,
        None => 1,
    };
    let mut scene = match &graded {
        Some(look) => graded_bed_scene(t, look, length, &note_v, place),
        None => bed_scene(t, place.d, n_bed, length, &note_v, place),
    };
    let every = before.checked_mul(every.max(1))?;
    if every > 1 {
        let note = scene.entities.iter_mut().find(|e| e.id == "note")?;
        let mut k = note.texts.len();
        if k >= ExchangeCount::LINE {
            k += 1;
        }
        if graded.is_some() {
            // under the legend and the class count
            k = CLASS_COUNT_LINE + 1;
        }
        note.texts.push(Text {
            pose: place.line(k),
            billboard: true,
            font_size: 14.0,
            scale_invariant: true,
            color: NOTE_COLOR,
            text: thinned_line(every),
        });
        note.metadata.push(KeyValue {
            key: THINNED_KEY,
            value: every.to_string(),
        });
    }
    serde_json::to_vec(&scene).ok()
}

/// The key of the note's metadata holding the stride of `convert --every`.
pub const THINNED_KEY: &str = "every";

/// The note's line for a log thinned by `convert --every`.
pub fn thinned_line(every: u64) -> String {
    format!(
        "Thinned by bedload convert --every {every}: every {every}th state message and grain frame kept (events and flow profiles whole; the event plots every {every}th)"
    )
}

/// The bed: `n_bed` spheres of diameter `d` centred at `(k·d, 0, 0)`, and
/// the stage's note ([`StageNote`]) at `place` ([`Framing::note_place`]).
pub fn bed_scene(
    t: Time,
    d: f64,
    n_bed: u32,
    length: f64,
    note: &StageNote,
    place: NotePlace,
) -> SceneUpdate {
    let spheres = (0..n_bed)
        .map(|k| Sphere {
            pose: Pose::at(f64::from(k) * d, 0.0, 0.0),
            size: Vector3 {
                x: d as f32,
                y: d as f32,
                z: d as f32,
            },
            color: BED_COLOR,
        })
        .collect();
    let metadata = vec![
        KeyValue {
            key: "n_bed",
            value: n_bed.to_string(),
        },
        KeyValue {
            key: "length_m",
            value: length.to_string(),
        },
    ];
    SceneUpdate {
        deletions: [],
        entities: vec![
            entity(t, "bed".into(), metadata, spheres, Vec::new()),
            note.entity(t, place),
        ],
    }
}

/// The bed metadata key of a graded bed's class diameters (JSON, m).
pub const CLASS_DIAMETERS_KEY: &str = "class_diameters";
/// The bed metadata key of a graded bed's sphere classes (JSON, row order).
pub const ORDER_KEY: &str = "order";

/// The bed of a graded sediment (MODEL.md §18a): every sphere of the row
/// at its own diameter, in its class's bed colour ([`bed_class_color`]),
/// the class legend under the notes' exchange line ([`LEGEND_LINE`]), and
/// the stage's note. The metadata holds the row (`class_diameters`,
/// `order`), from which `convert` writes the scene again.
pub fn graded_bed_scene(
    t: Time,
    look: &BedLook,
    length: f64,
    note: &StageNote,
    place: NotePlace,
) -> SceneUpdate {
    let metadata = vec![
        KeyValue {
            key: "n_bed",
            value: look.order.len().to_string(),
        },
        KeyValue {
            key: "length_m",
            value: length.to_string(),
        },
        KeyValue {
            key: CLASS_DIAMETERS_KEY,
            value: serde_json::to_string(&look.diameters).unwrap_or_default(),
        },
        KeyValue {
            key: ORDER_KEY,
            value: serde_json::to_string(&look.order).unwrap_or_default(),
        },
    ];
    let legend = Text {
        pose: place.line(LEGEND_LINE),
        billboard: true,
        font_size: 14.0,
        scale_invariant: true,
        color: NOTE_COLOR,
        text: class_legend(&look.diameters),
    };
    SceneUpdate {
        deletions: [],
        entities: vec![
            entity(t, "bed".into(), metadata, look.spheres(), vec![legend]),
            note.entity(t, place),
        ],
    }
}
