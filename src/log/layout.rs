//! Lichtblick / Foxglove layouts for a stage of a log (`bedload layout`,
//! and the files shipped in `viewer/`, which are this module's output for
//! the paper's presets; `tests/suite/viewer.rs` checks they are equal).
//!
//! One layout per stage and variant: the panels every run has (the 3-D
//! view, every grain's height against x now, windowed plots of three
//! grains' heights and velocities, the events split by unit, Data Source
//! Info; in MPT, the running distributions of `/mpt/scene/distributions`),
//! plus the flow panels of a coupled run (the profile line in the
//! 3-D view, `U(y)` of the current `/mpt/flow` message, `tau_wall` and
//! `drag` over time) and the fluctuations of a turbulent one (`uf`, `vf`).
//! The plots read no data channel: they read the viewer channels'
//! rounded copies (`scene::plots`; the flow's on `/mpt/scene/flow`), in
//! mm and cm/s, so that legends show short numbers and tick labels are
//! whole numbers. The 3-D camera and grid come from `Framing`: the log's `L`, `d` and,
//! when the profile is drawn, the flow depth. Panel ids are stable: the
//! viewer test reads the panels by id.

use serde_json::{json, Value};

use super::scene::{
    class_key, class_legend, speed_legend, Framing, BED_EVENT, CLASSES_ENTITY, COLLISION_EVENT,
    DIST_IMPACT, DIST_P, DIST_U, DIST_WINDOW_S, EXCHANGE_ENTITY, FLOW_ENTITY, HEIGHT_BIN_D,
    HEIGHT_TOP_D, PLOTS_ENTITY, VELOCITY_BIN, VELOCITY_RANGE,
};
use super::topics::{
    Stage, TOPIC_MPT_SCENE_CLASSES, TOPIC_MPT_SCENE_DISTRIBUTIONS, TOPIC_MPT_SCENE_EXCHANGE,
    TOPIC_MPT_SCENE_FLOW,
};

/// Width of the following window of the heights, velocities and
/// fluctuation plots, s (about seven hops of a grain), or the stage's
/// duration when shorter.
pub const HOP_WINDOW_S: f64 = 2.0;
/// Width of the following window of the event plots, s, or the stage's
/// duration when shorter.
pub const EVENT_WINDOW_S: f64 = 10.0;
/// Panels per row below the 3-D view.
const ROW_PANELS: usize = 5;

/// What a layout is for.
#[derive(Debug, Clone, PartialEq)]
pub struct LayoutSpec {
    /// The stage whose topics it shows.
    pub stage: Stage,
    /// Grain diameter `d`, m.
    pub diameter: f64,
    /// The stage's domain length `L`, m (the nominal `L0` of the paper's
    /// preset for a shipped MPT layout: see `length_known`).
    pub length: f64,
    /// `length` is the log's `L` (a layout made for a log, or the SPT's
    /// fixed domain), so the titles may state it; a shipped MPT layout's is
    /// the nominal `L0` (a run sizes its own, 0.188 m for the presets), and
    /// its titles say `L` without a number.
    pub length_known: bool,
    /// The stage's duration, s (the plots' windows are no wider).
    pub duration: f64,
    /// Flow depth `h`, m (the top of the drawn profile of a coupled run).
    pub depth: f64,
    /// A coupled MPT stage (`/mpt/flow`, `/mpt/scene/flow`; MODEL.md §12).
    pub coupled: bool,
    /// Turbulent fluctuations (`uf`, `vf` in the state; MODEL.md §13).
    pub turbulent: bool,
    /// Entrainment and deposition (`bed.exchange = "rate"`, MODEL.md §15;
    /// MPT only): `N` changes, counted in the particle frames.
    pub exchange: bool,
    /// A graded sediment's class diameters `d_i`, m (MODEL.md §18; MPT
    /// only; empty with one class): the per-class `N_i` and `q_i` plots.
    pub classes: Vec<f64>,
}

impl LayoutSpec {
    /// The window the 3-D panel shows (and the bed scene's note is placed
    /// for: the recorder frames the same way).
    pub fn framing(&self) -> Framing {
        let top = Framing::content_top(self.diameter, self.depth, self.coupled, self.exchange);
        Framing::new(self.diameter, self.length, top)
    }

    /// The width of the windowed plots of the grains, s.
    pub fn hop_window(&self) -> f64 {
        window(HOP_WINDOW_S, self.duration)
    }

    /// The width of the event plots' window, s.
    pub fn event_window(&self) -> f64 {
        window(EVENT_WINDOW_S, self.duration)
    }

    /// `L = 0.188 m` when the length is known, else `L`.
    fn l_named(&self) -> String {
        if self.length_known {
            format!("L = {} m", round3(self.length))
        } else {
            "L".to_string()
        }
    }

    /// The file name of a shipped layout: `bedload-mpt.json`,
    /// `bedload-mpt-coupled.json`, ...
    pub fn file_name(&self) -> String {
        let variant = match (self.coupled, self.turbulent) {
            (false, false) => "",
            (true, false) => "-coupled",
            (false, true) => "-turbulent",
            (true, true) => "-combined",
        };
        let exchange = if self.exchange { "-exchange" } else { "" };
        format!("bedload-{}{variant}{exchange}.json", self.stage.name())
    }
}

/// A following window of `w` s, or `duration` when that is shorter (and
/// positive).
fn window(w: f64, duration: f64) -> f64 {
    if duration > 0.0 && duration < w {
        duration
    } else {
        w
    }
}

const COLOURS: [&str; 4] = ["#e6194b", "#3cb44b", "#4363d8", "#f58231"];

/// One series of a plot.
struct Series {
    path: String,
    /// Legend label (empty: the path).
    label: String,
    line: bool,
}

fn series(path: String, label: &str) -> Series {
    Series {
        path,
        label: label.to_string(),
        line: true,
    }
}

fn points(path: String) -> Series {
    Series {
        path,
        label: String::new(),
        line: false,
    }
}

/// A Plot panel against time; `window`: a following view of that many s.
fn plot(title: &str, series: &[Series], window: Option<f64>) -> Value {
    let paths: Vec<Value> = series
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let mut p = json!({
                "value": s.path,
                "enabled": true,
                "timestampMethod": "receiveTime",
                "color": COLOURS[i % COLOURS.len()],
            });
            if !s.label.is_empty() {
                p["label"] = json!(s.label);
            }
            if !s.line {
                p["showLine"] = json!(false);
            }
            p
        })
        .collect();
    let mut v = json!({
        "paths": paths,
        "showXAxisLabels": true,
        "showYAxisLabels": true,
        "showLegend": true,
        // floating in a corner of the plot, not a band above it
        "legendDisplay": "floating",
        "showPlotValuesInLegend": true,
        "isSynced": true,
        "xAxisVal": "timestamp",
        "sidebarDimension": 240,
        "foxglovePanelTitle": title,
    });
    if let Some(w) = window {
        v["followingViewWidth"] = json!(w);
    }
    v
}

/// An x–y Plot of the latest message: `y` against `x`, paired by index.
fn current_xy(title: &str, x: &str, y: &str, line: bool) -> Value {
    let mut v = plot(title, &[series(y.to_string(), "")], None);
    v["paths"][0]["showLine"] = json!(line);
    v["xAxisVal"] = json!("currentCustom");
    v["xAxisPath"] = json!({"value": x, "enabled": true});
    v["sidebarDimension"] = json!(0);
    v
}

/// Fix a plot's axis to `lo..hi` (`"X"` or `"Y"`), where the quantity has a
/// natural range, so that it does not follow the data during playback.
fn fix_axis(v: &mut Value, axis: &str, lo: f64, hi: f64) {
    v[format!("min{axis}Value")] = json!(lo);
    v[format!("max{axis}Value")] = json!(hi);
}

fn three_d(spec: &LayoutSpec) -> Value {
    let s = spec.stage.name();
    let f = spec.framing();
    let distance = f.distance();
    let mut topics = json!({
        format!("/{s}/scene/bed"): {"visible": true},
        format!("/{s}/scene/particles"): {"visible": true},
    });
    if spec.coupled {
        topics[TOPIC_MPT_SCENE_FLOW] = json!({"visible": true});
    }
    if spec.exchange {
        topics[TOPIC_MPT_SCENE_EXCHANGE] = json!({"visible": true});
    }
    if !spec.classes.is_empty() {
        topics[TOPIC_MPT_SCENE_CLASSES] = json!({"visible": true});
    }
    // the grid: a square in the x–z plane (rolled 90° about x), behind the
    // grains (y = d, the camera looks along +y), from x = 0 to its size
    let size = (f.width / f.grid_step).ceil() * f.grid_step;
    let divisions = (size / f.grid_step).round() as u64;
    let shown = if f.width < spec.length {
        format!(
            "x = 0 to {} m of {}, the rest off to the right",
            round3(f.width),
            spec.l_named()
        )
    } else if spec.length_known {
        format!("the whole {}", spec.l_named())
    } else {
        "the whole domain".to_string()
    };
    let flow = if spec.coupled {
        ", mean flow U(y) (blue)"
    } else {
        ""
    };
    let count = if spec.exchange {
        "; N grains in motion in the text"
    } else {
        ""
    };
    let colours = if spec.classes.is_empty() {
        speed_legend()
    } else {
        class_legend(&spec.classes)
    };
    json!({
        "followTf": "world",
        "followMode": "follow-none",
        "cameraState": {
            // from the side (phi 90: horizontal, looking along +y, x to the
            // right, z up), a narrow field of view: nearly orthographic
            "distance": distance,
            "perspective": true,
            "phi": 90,
            "thetaOffset": 0,
            "target": [0, 0, 0],
            "targetOffset": [f.centre[0], 0, f.centre[1]],
            "targetOrientation": [0, 0, 0, 1],
            "fovy": Framing::FOVY_DEG,
            "near": distance / 20.0,
            "far": distance * 20.0,
        },
        "scene": {"backgroundColor": "#ffffff", "enableStats": false},
        "transforms": {"frame:world": {"visible": false}},
        "layers": {
            "grid": {
                "layerId": "foxglove.Grid",
                "instanceId": "grid",
                "label": format!("grid {} m", f.grid_step),
                "visible": true,
                "frameLocked": true,
                "frameId": "world",
                "size": size,
                "divisions": divisions,
                "lineWidth": 1,
                "color": "#d0d0d0",
                "position": [0.5 * size, spec.diameter, 0],
                "rotation": [90, 0, 0],
                "order": 1,
            }
        },
        "topics": topics,
        "foxglovePanelTitle": format!(
            "{}: grains, bed{}{flow}, from the side; {}; grid {} m; {shown}{count}",
            s.to_uppercase(),
            if spec.classes.is_empty() { " (grey)" } else { "" },
            colours,
            f.grid_step
        ),
    })
}

/// A length to the millimetre, for titles.
fn round3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

/// Split `panels` into a row (or column) of equal parts.
fn split(direction: &str, panels: &[Value]) -> Value {
    match panels {
        [] => Value::Null,
        [one] => one.clone(),
        [first, rest @ ..] => json!({
            "direction": direction,
            "splitPercentage": 100.0 / panels.len() as f64,
            "first": first,
            "second": split(direction, rest),
        }),
    }
}

/// The layout for `spec` (Lichtblick / Foxglove layout JSON: Layouts →
/// Import): the 3-D view, the grains, the events, and a panel or two per
/// model option the log has.
pub fn layout(spec: &LayoutSpec) -> Value {
    let g = Grains::of(spec);
    let mut p = Panels::default();
    p.add("3D!scene", three_d(spec));
    grain_panels(spec, &g, &mut p);
    event_panels(spec, &mut p);
    if spec.stage == Stage::Mpt {
        distribution_panels(spec, &mut p);
    }
    if spec.turbulent {
        let (u, v) = fluctuations_panels(spec, &g);
        p.add("Plot!fluctuations", u);
        p.add("Plot!fluctuations_v", v);
    }
    if spec.coupled {
        coupled_panels(spec, &mut p);
    }
    if spec.exchange {
        p.add("Plot!exchange", exchange_panel());
    }
    if !spec.classes.is_empty() {
        let (n, q) = class_panels(&spec.classes);
        p.add("Plot!classes_n", n);
        p.add("Plot!classes_q", q);
    }
    p.add("SourceInfo!info", json!({}));
    p.arranged()
}

/// The panels of a layout by id, in the order they are placed.
#[derive(Default)]
struct Panels {
    config: serde_json::Map<String, Value>,
    ids: Vec<&'static str>,
}

impl Panels {
    fn add(&mut self, id: &'static str, v: Value) {
        self.config.insert(id.to_string(), v);
        self.ids.push(id);
    }

    /// The first panel (the 3-D view) across the top; the rest in rows of
    /// at most [`ROW_PANELS`] below it, as even as they go.
    fn arranged(self) -> Value {
        let rest: Vec<Value> = self.ids[1..].iter().map(|p| json!(p)).collect();
        let n_rows = rest.len().div_ceil(ROW_PANELS).max(1);
        let per = rest.len().div_ceil(n_rows);
        let rows: Vec<Value> = rest.chunks(per.max(1)).map(|r| split("row", r)).collect();
        let rows = split("column", &rows);
        json!({
            "configById": self.config,
            "globalVariables": {},
            "userNodes": {},
            "playbackConfig": {"speed": 1.0},
            "layout": {
                "direction": "column",
                "splitPercentage": 30,
                "first": self.ids[0],
                "second": rows,
            },
        })
    }
}

/// The grains a layout follows by index, and how its labels name them.
struct Grains {
    /// `/spt` or `/mpt`.
    s: String,
    indices: &'static [usize],
    /// "grain", or "index" with exchange (index i is not one grain: ids
    /// leave and join).
    grain: &'static str,
    /// The panels' words for the grains followed.
    which: &'static str,
}

impl Grains {
    fn of(spec: &LayoutSpec) -> Grains {
        let indices: &[usize] = match spec.stage {
            Stage::Spt => &[0],
            Stage::Mpt => &[0, 1, 2],
        };
        let (which, grain) = match (spec.stage, spec.exchange) {
            (Stage::Spt, _) => ("the grain", "grain"),
            (Stage::Mpt, true) => (
                "the grains at indices 0-2 (by id; they change as grains leave)",
                "index",
            ),
            (Stage::Mpt, false) => ("grains 0-2", "grain"),
        };
        Grains {
            s: format!("/{}", spec.stage.name()),
            indices,
            grain,
            which,
        }
    }

    /// The plotted values' topic, `/STAGE/scene/plots`.
    fn plots(&self) -> String {
        format!("{}/scene/plots", self.s)
    }

    /// One series per grain of the plotted values' `KEY_I` (the state's
    /// field at index `I`, rounded: `scene::plots`), labelled short (so
    /// that the legend has room for the values).
    fn series(&self, key: &str, prefix: &str) -> Vec<Series> {
        let grain = self.grain;
        self.indices
            .iter()
            .map(|i| {
                series(
                    meta_path(&self.plots(), PLOTS_ENTITY, &format!("{key}_{i}")),
                    &format!("{prefix}{grain} {i}"),
                )
            })
            .collect()
    }
}

/// The path of the values under `key` of the entity `id` of a viewer
/// channel's `topic` (one per item when the key repeats).
fn meta_path(topic: &str, id: &str, key: &str) -> String {
    format!("{topic}.entities[:]{{id==\"{id}\"}}.metadata[:]{{key==\"{key}\"}}.value")
}

/// The flow depth in mm, for the titles of heights in mm.
fn depth_mm(spec: &LayoutSpec) -> f64 {
    (spec.depth * 1e4).round() / 10.0
}

/// The top of an axis of heights in mm from 0 to the depth: the depth up
/// to the whole mm, so that the top tick label is a whole number (the
/// viewer writes the axis's ends as tick labels; 61 for h = 60.5 mm).
fn depth_axis_mm(spec: &LayoutSpec) -> f64 {
    depth_mm(spec).ceil()
}

/// Every grain now, and the heights and velocities of the grains followed,
/// from the plotted values of the frames (`/STAGE/scene/plots`: heights in
/// mm, velocities in cm/s, rounded).
fn grain_panels(spec: &LayoutSpec, g: &Grains, p: &mut Panels) {
    let (topic, which) = (g.plots(), g.which);
    let mut now = current_xy(
        &format!(
            "every grain now: height y (mm, 0 to h = {} mm) against x (m, 0 to {}), {topic}",
            depth_mm(spec),
            spec.l_named()
        ),
        &meta_path(&topic, PLOTS_ENTITY, "x"),
        &meta_path(&topic, PLOTS_ENTITY, "y"),
        false,
    );
    now["paths"][0]["label"] = json!("y (mm) at x (m)");
    fix_axis(&mut now, "X", 0.0, spec.length);
    fix_axis(&mut now, "Y", 0.0, depth_axis_mm(spec));
    p.add("Plot!grains", now);
    let w = spec.hop_window();
    p.add(
        "Plot!heights",
        plot(
            &format!("heights y (mm) of {which}, last {w} s, {topic}"),
            &g.series("y", "y (mm) "),
            Some(w),
        ),
    );
    p.add(
        "Plot!velocities",
        plot(
            &format!("velocities u (cm/s) of {which}, last {w} s, {topic}"),
            &g.series("u", "u (cm/s) "),
            Some(w),
        ),
    );
}

/// The events' heights and the bed contacts' velocities out, from the
/// plotted values of the events (`/STAGE/scene/contacts`,
/// `/mpt/scene/collisions`: heights in mm, velocities in cm/s, rounded).
fn event_panels(spec: &LayoutSpec, p: &mut Panels) {
    let contacts = spec.stage.scene_contacts_topic();
    let labelled = |topic: &str, id: &str, key: &str, label: &str| Series {
        label: label.to_string(),
        ..points(meta_path(topic, id, key))
    };
    let mut heights = vec![labelled(&contacts, BED_EVENT, "y", "bed contact y (mm)")];
    let mut which = format!("bed contacts, {contacts}");
    if spec.stage == Stage::Mpt {
        let collisions = spec.stage.scene_collisions_topic();
        heights.push(labelled(
            &collisions,
            COLLISION_EVENT,
            "yi",
            "particle collision yi (mm)",
        ));
        which = format!("bed contacts, particle collisions, {contacts}, {collisions}");
    }
    let w = spec.event_window();
    let mut h = plot(
        &format!("event heights y (mm, 0 to h): {which}; last {w} s"),
        &heights,
        Some(w),
    );
    fix_axis(&mut h, "Y", 0.0, depth_axis_mm(spec));
    p.add("Plot!event_heights", h);
    p.add(
        "Plot!event_velocities",
        plot(
            &format!("bed contacts: velocities out (cm/s); last {w} s, {contacts}"),
            &[
                labelled(&contacts, BED_EVENT, "u_out", "u_out (cm/s)"),
                labelled(&contacts, BED_EVENT, "v_out", "v_out (cm/s)"),
            ],
            Some(w),
        ),
    );
}

/// The path of the values under `key` of the distributions' entity `id`
/// (one per bin: `scene::Distributions`).
fn dist_path(id: &str, key: &str) -> String {
    format!(
        "{TOPIC_MPT_SCENE_DISTRIBUTIONS}.entities[:]{{id==\"{id}\"}}.metadata[:]{{key==\"{key}\"}}.value"
    )
}

/// The running distributions of the MPT stage's viewer channel
/// `/mpt/scene/distributions` (MODEL.md §11, over the last
/// [`DIST_WINDOW_S`]): `p(y)`, `u(y)`, and the bed contacts' velocities
/// out, each an x–y plot of the latest message, its last series the
/// window's sample count (text: no marks). Heights up to
/// [`HEIGHT_TOP_D`] d.
fn distribution_panels(spec: &LayoutSpec, p: &mut Panels) {
    let topic = TOPIC_MPT_SCENE_DISTRIBUTIONS;
    // a graded run's heights are in units of d_m (MODEL.md §18a)
    let d = if spec.classes.is_empty() { "d" } else { "d_m" };
    let legend = |id: &str, label: &str| Series {
        label: label.to_string(),
        ..points(dist_path(id, "legend"))
    };
    let xy = |title: String, id: &str, x: &str, ys: Vec<Series>| {
        let mut v = plot(&title, &ys, None);
        v["xAxisVal"] = json!("currentCustom");
        v["xAxisPath"] = json!({"value": dist_path(id, x), "enabled": true});
        v["sidebarDimension"] = json!(0);
        v
    };
    let heights = |id: &str, label: &str| series(dist_path(id, "y_d"), label);
    let top = HEIGHT_TOP_D;
    let mut py = xy(
        format!(
            "existence probability p(y) (1/{d}), bins of {HEIGHT_BIN_D} {d}, last {DIST_WINDOW_S} s, {topic}"
        ),
        DIST_P,
        "p",
        vec![
            heights(DIST_P, &format!("y/{d} (bins) at p (1/{d})")),
            legend(DIST_P, &format!("samples (last {DIST_WINDOW_S} s)")),
        ],
    );
    fix_axis(&mut py, "Y", 0.0, top);
    py["minXValue"] = json!(0.0);
    p.add("Plot!dist_p", py);
    let mut uy = xy(
        format!("mean velocity u(y) (m/s) per height bin, last {DIST_WINDOW_S} s, {topic}"),
        DIST_U,
        "u",
        vec![
            heights(DIST_U, &format!("y/{d} (bins) at u (m/s)")),
            legend(DIST_U, &format!("samples (last {DIST_WINDOW_S} s)")),
        ],
    );
    fix_axis(&mut uy, "Y", 0.0, top);
    p.add("Plot!dist_u", uy);
    let mut v = xy(
        format!(
            "bed contacts' velocities out: densities (1/(m/s)), bins of {VELOCITY_BIN} m/s, last {DIST_WINDOW_S} s, {topic}"
        ),
        DIST_IMPACT,
        "velocity",
        vec![
            series(dist_path(DIST_IMPACT, "u_out"), "u_out (1/(m/s))"),
            series(dist_path(DIST_IMPACT, "v_out"), "v_out (1/(m/s))"),
            legend(DIST_IMPACT, &format!("contacts (last {DIST_WINDOW_S} s)")),
        ],
    );
    fix_axis(&mut v, "X", VELOCITY_RANGE.0, VELOCITY_RANGE.1);
    v["minYValue"] = json!(0.0);
    p.add("Plot!dist_impact", v);
}

/// The fluctuations `u'` and `v'` of the grains followed, in two plots
/// (MODEL.md §13: their scales differ).
fn fluctuations_panels(spec: &LayoutSpec, g: &Grains) -> (Value, Value) {
    let (topic, which) = (g.plots(), g.which);
    let w = spec.hop_window();
    let panel = |key: &str, name: &str| {
        plot(
            &format!("fluctuation seen {name} (cm/s) of {which}, last {w} s, {topic}"),
            &g.series(key, &format!("{name} (cm/s) ")),
            Some(w),
        )
    };
    (panel("uf", "u'"), panel("vf", "v'"))
}

/// The coupled column's mean flow now and its stress partition (MODEL.md
/// §12), from the values `/mpt/scene/flow` carries with each `/mpt/flow`
/// message, rounded (heights in mm).
fn coupled_panels(spec: &LayoutSpec, p: &mut Panels) {
    let topic = TOPIC_MPT_SCENE_FLOW;
    let mut profile = current_xy(
        &format!(
            "mean flow now: height y (mm, 0 to h = {} mm) against U (m/s), {topic}",
            depth_mm(spec)
        ),
        &meta_path(topic, FLOW_ENTITY, "U"),
        &meta_path(topic, FLOW_ENTITY, "y"),
        true,
    );
    profile["paths"][0]["label"] = json!("y (mm) at U (m/s)");
    fix_axis(&mut profile, "Y", 0.0, depth_axis_mm(spec));
    p.add("Plot!profile", profile);
    p.add(
        "Plot!stress",
        plot(
            &format!("stress partition (Pa): tau_wall, drag, {topic}"),
            &[
                series(meta_path(topic, FLOW_ENTITY, "tau_wall"), "tau_wall (Pa)"),
                series(meta_path(topic, FLOW_ENTITY, "drag"), "drag (Pa)"),
            ],
            None,
        ),
    );
}

/// `N(t)` with the entrainments and depositions (MODEL.md §15). `N` is the
/// length of the state's arrays, which a message path cannot take: a
/// viewer channel counts it (`scene::ExchangeCount`).
fn exchange_panel() -> Value {
    let count = |key: &str| {
        format!(
            "{TOPIC_MPT_SCENE_EXCHANGE}.entities[:]{{id==\"{EXCHANGE_ENTITY}\"}}.metadata[:]{{key==\"{key}\"}}.value"
        )
    };
    let mut n = vec![series(count("N"), "N (grains)")];
    for (key, label) in [
        ("N_entrainment", "entrainment"),
        ("N_deposition", "deposition"),
    ] {
        let mut p = points(count(key));
        p.label = label.to_string();
        n.push(p);
    }
    let mut v = plot(
        &format!(
            "grains in motion N (steps), entrainments and depositions (marks, at the N after them), {TOPIC_MPT_SCENE_EXCHANGE}"
        ),
        &n,
        None,
    );
    // N blue; entrainments green, depositions black: marks of 3 px
    // (Lichtblick draws points of 1.2 × the line size), small enough that
    // the step shows between them when events come every few frames
    for (k, (colour, size)) in [(COLOURS[2], 1.5), ("#1a9e3a", 2.5), ("#000000", 2.5)]
        .into_iter()
        .enumerate()
    {
        v["paths"][k]["color"] = json!(colour);
        v["paths"][k]["lineSize"] = json!(size);
    }
    v
}

/// The grains in motion `N_i(t)` and the transport rates `q_i(t)` per
/// class of a graded run (MODEL.md §18d), from the viewer channel
/// `/mpt/scene/classes` (`scene::ClassCount`), each class in its colour.
fn class_panels(diameters: &[f64]) -> (Value, Value) {
    let path = |key: &str| {
        format!(
            "{TOPIC_MPT_SCENE_CLASSES}.entities[:]{{id==\"{CLASSES_ENTITY}\"}}.metadata[:]{{key==\"{key}\"}}.value"
        )
    };
    let panel = |what: &str, title: &str, unit: &str| {
        let series: Vec<Series> = diameters
            .iter()
            .enumerate()
            .map(|(i, &d)| {
                series(
                    path(class_key(what, i)),
                    &format!("{what}_{i} {} mm {unit}", (d * 1e6).round() / 1e3),
                )
            })
            .collect();
        let mut v = plot(
            &format!("{title}, per class, {TOPIC_MPT_SCENE_CLASSES}"),
            &series,
            None,
        );
        for i in 0..diameters.len() {
            v["paths"][i]["color"] = json!(hex_of(i));
        }
        v
    };
    (
        panel("N", "grains in motion N_i", "(grains)"),
        panel(
            "q",
            "transport rate q_i = A3·d_i²·Σu/L (cm²/s) of the frame",
            "(cm²/s)",
        ),
    )
}

/// The hex colour of class `i` as the scene draws it.
fn hex_of(i: usize) -> String {
    let c = super::scene::class_color(i);
    let byte = |x: f32| (x * 255.0).round() as u8;
    format!("#{:02x}{:02x}{:02x}", byte(c.r), byte(c.g), byte(c.b))
}

/// The layout as the shipped files hold it: pretty JSON, one trailing
/// newline.
pub fn layout_text(spec: &LayoutSpec) -> String {
    let mut s = serde_json::to_string_pretty(&layout(spec)).expect("a layout serialises");
    s.push('\n');
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::scene::NotePlace;

    fn spec(stage: Stage, length: f64, coupled: bool, turbulent: bool) -> LayoutSpec {
        LayoutSpec {
            stage,
            diameter: 0.004,
            length,
            length_known: true,
            duration: 100.0,
            depth: 0.0605,
            coupled,
            turbulent,
            exchange: false,
            classes: Vec::new(),
        }
    }

    #[test]
    fn the_window_is_the_domain_up_to_its_widest_and_reaches_the_depth() {
        let short = spec(Stage::Mpt, 0.2, false, false).framing();
        assert_eq!(short.width, 0.2);
        let long = spec(Stage::Mpt, 54.0, false, false).framing();
        assert!((long.width - 0.4).abs() < 1e-12, "{}", long.width);
        // the camera sees the window: its width at the assumed aspect
        for f in [short, long] {
            let half_w = 0.5 * Framing::ASPECT * f.height;
            assert!(f.centre[0] - half_w <= 0.0 && f.centre[0] + half_w >= f.width);
            assert!(f.centre[1] - 0.5 * f.height < -0.002);
            assert!(f.width / f.grid_step <= 60.0 && f.width / f.grid_step >= 12.0);
        }
        let coupled = spec(Stage::Mpt, 0.2, true, false).framing();
        assert!(coupled.centre[1] + 0.5 * coupled.height > 0.0605 + 0.004);
        // the exchange count's line (the notes' third) stays above the
        // profile's label at the depth (observed overlapping it at 0.9 d)
        let line = |f: Framing| {
            let p = f.note_place();
            p.top - (1.5 + 2.0 * NotePlace::LINE_D) * p.d
        };
        let counted = LayoutSpec {
            exchange: true,
            classes: Vec::new(),
            ..spec(Stage::Mpt, 0.2, true, false)
        };
        assert!(line(counted.framing()) > 0.0605 + 2.0 * 0.004);
        assert!(line(coupled) < 0.0605 + 2.0 * 0.004);
        let distance = coupled.distance();
        let seen = 2.0 * distance * (0.5 * Framing::FOVY_DEG).to_radians().tan();
        assert!((seen - coupled.height).abs() < 1e-12);
    }

    #[test]
    fn variants_add_their_panels_on_their_topics() {
        let ids = |v: &Value| -> Vec<String> {
            v["configById"]
                .as_object()
                .unwrap()
                .keys()
                .cloned()
                .collect()
        };
        let base = layout(&spec(Stage::Mpt, 0.2, false, false));
        let both = layout(&spec(Stage::Mpt, 0.2, true, true));
        let exchange = layout(&LayoutSpec {
            exchange: true,
            classes: Vec::new(),
            ..spec(Stage::Mpt, 0.2, false, false)
        });
        assert!(ids(&exchange).contains(&"Plot!exchange".to_string()));
        assert!(!ids(&both).contains(&"Plot!exchange".to_string()));
        let n = exchange["configById"]["Plot!exchange"]["paths"].to_string();
        for key in ["N", "N_entrainment", "N_deposition"] {
            let path = format!(
                "/mpt/scene/exchange.entities[:]{{id==\\\"exchange\\\"}}.metadata[:]{{key==\\\"{key}\\\"}}.value"
            );
            assert!(n.contains(&path), "{path} not in {n}");
        }
        // the events as points, N as a line
        assert_eq!(n.matches("\"showLine\":false").count(), 2, "{n}");
        for id in ["Plot!profile", "Plot!stress", "Plot!fluctuations"] {
            assert!(!ids(&base).contains(&id.to_string()), "{id}");
            assert!(ids(&both).contains(&id.to_string()), "{id}");
        }
        let text = both.to_string();
        assert!(text.contains("\"/mpt/scene/flow\":{\"visible\":true}"));
        assert!(text.contains("{key==\\\"tau_wall\\\"}") && text.contains("{key==\\\"uf_0\\\"}"));
        assert!(!base.to_string().contains("/mpt/scene/flow"));
        let spt = layout(&spec(Stage::Spt, 0.2, false, true)).to_string();
        assert!(
            spt.contains("/spt/scene/plots.") && spt.contains("uf_0") && !spt.contains("/mpt/")
        );
        assert!(!spt.contains("collision"));
        // every panel of the configs is placed in the layout tree, once
        for v in [&base, &both, &exchange] {
            let tree = v["layout"].to_string();
            for id in ids(v) {
                assert_eq!(tree.matches(&format!("\"{id}\"")).count(), 1, "{id}");
            }
        }
    }

    #[test]
    fn a_graded_layout_plots_each_class_apart_in_its_colour() {
        let graded = layout(&LayoutSpec {
            exchange: true,
            classes: vec![0.002, 0.008],
            ..spec(Stage::Mpt, 0.204, false, false)
        });
        let c = &graded["configById"];
        for (id, key) in [("Plot!classes_n", "N"), ("Plot!classes_q", "q")] {
            let paths = c[id]["paths"].as_array().unwrap();
            assert_eq!(paths.len(), 2, "{id}");
            for (i, p) in paths.iter().enumerate() {
                let want = format!(
                    "/mpt/scene/classes.entities[:]{{id==\"classes\"}}.metadata[:]{{key==\"{key}_{i}\"}}.value"
                );
                assert_eq!(p["value"].as_str(), Some(want.as_str()));
            }
            assert_ne!(paths[0]["color"], paths[1]["color"]);
        }
        assert_eq!(c["Plot!classes_n"]["paths"][0]["color"], "#1f78b5");
        let title = c["3D!scene"]["foxglovePanelTitle"].as_str().unwrap();
        assert!(title.contains("2 mm blue, 8 mm orange"), "{title}");
        assert!(c["3D!scene"]["topics"]["/mpt/scene/classes"]["visible"] == true);
        let tree = graded["layout"].to_string();
        assert!(tree.contains("\"Plot!classes_q\""));
        // the distributions' heights in units of d_m
        let p = c["Plot!dist_p"]["foxglovePanelTitle"].as_str().unwrap();
        assert!(p.contains("(1/d_m), bins of 0.25 d_m"), "{p}");
        assert_eq!(
            c["Plot!dist_u"]["paths"][0]["label"],
            "y/d_m (bins) at u (m/s)"
        );
        // one class: none of it
        let one = layout(&spec(Stage::Mpt, 0.2, false, false));
        let p = one["configById"]["Plot!dist_p"]["foxglovePanelTitle"]
            .as_str()
            .unwrap();
        assert!(p.contains("(1/d), bins of 0.25 d,"), "{p}");
        assert!(!one.to_string().contains("classes"));
    }

    #[test]
    fn every_plot_reads_rounded_values_of_a_viewer_channel_not_a_data_channel() {
        let mut variants = Vec::new();
        for (coupled, turbulent) in [(false, false), (true, true)] {
            variants.push(spec(Stage::Mpt, 0.188, coupled, turbulent));
            variants.push(spec(Stage::Spt, 0.2, false, turbulent));
        }
        variants.push(LayoutSpec {
            exchange: true,
            classes: vec![0.002, 0.008],
            ..spec(Stage::Mpt, 0.204, true, false)
        });
        for s in &variants {
            let v = layout(s);
            for (id, panel) in v["configById"].as_object().unwrap() {
                let x = panel["xAxisPath"]["value"].as_str();
                let paths = panel["paths"].as_array().into_iter().flatten();
                for path in paths.map(|p| p["value"].as_str().unwrap()).chain(x) {
                    let topic = path.split('.').next().unwrap();
                    assert!(topic.contains("/scene/"), "{id} plots {path}");
                    assert!(path.ends_with(".value"), "{id} plots {path}");
                }
            }
            // heights in mm and velocities in cm/s
            let c = &v["configById"];
            assert!(c["Plot!heights"]["paths"].to_string().contains("y (mm) "));
            assert!(c["Plot!velocities"]["paths"]
                .to_string()
                .contains("u (cm/s) "));
            let events = c["Plot!event_velocities"]["paths"].to_string();
            assert!(events.contains("u_out (cm/s)"), "{events}");
        }
    }

    #[test]
    fn natural_ranges_are_fixed_units_labelled_and_the_spt_names_its_grain() {
        let both = layout(&spec(Stage::Mpt, 0.188, true, true));
        let c = &both["configById"];
        let grains = &c["Plot!grains"];
        assert_eq!(
            (grains["minXValue"].as_f64(), grains["maxXValue"].as_f64()),
            (Some(0.0), Some(0.188))
        );
        // heights in mm, from 0 to the depth up to the whole mm
        assert_eq!(grains["maxYValue"].as_f64(), Some(61.0));
        assert_eq!(c["Plot!profile"]["maxYValue"].as_f64(), Some(61.0));
        assert_eq!(c["Plot!event_heights"]["maxYValue"].as_f64(), Some(61.0));
        assert_eq!(c["Plot!event_heights"]["minYValue"].as_f64(), Some(0.0));
        // u' and v' apart, each labelled with its unit
        let u = c["Plot!fluctuations"]["paths"].to_string();
        let v = c["Plot!fluctuations_v"]["paths"].to_string();
        assert!(u.contains("uf_2") && !u.contains("vf_"), "{u}");
        assert!(v.contains("vf_2") && !v.contains("uf_"), "{v}");
        assert!(v.contains("v' (cm/s) grain 0"), "{v}");
        // every series of every plot has a label with a unit in brackets
        // (N and the event marks: counts, named)
        for (id, panel) in c.as_object().unwrap() {
            for p in panel["paths"].as_array().into_iter().flatten() {
                let label = p["label"].as_str().unwrap_or_else(|| panic!("{id}: {p}"));
                assert!(label.contains(" ("), "{id}: {label}");
            }
            if panel.get("legendDisplay").is_some() {
                assert_eq!(panel["legendDisplay"], "floating", "{id}");
            }
        }
        let spt = layout(&spec(Stage::Spt, 0.2, false, false)).to_string();
        assert!(
            !spt.contains("grains 0-2") && spt.contains("of the grain"),
            "{spt}"
        );
        // N(t): marks larger than the line
        let ex = layout(&LayoutSpec {
            exchange: true,
            classes: Vec::new(),
            ..spec(Stage::Mpt, 0.188, false, false)
        });
        let n = &ex["configById"]["Plot!exchange"]["paths"];
        assert!(n[1]["lineSize"].as_f64() > n[0]["lineSize"].as_f64());
    }
}
