//! The real viewer: a short coupled and turbulent log
//! (the `combined` preset) with json data channels, opened with the shipped
//! layout `viewer/bedload-mpt-combined.json` in Lichtblick 1.10.8 (the
//! open-source Foxglove Studio fork) in headless Chromium by
//! `../shared/viewer/look --strict`. Asserts that the viewer decodes every
//! data topic (its Data Source Info panel lists each with its schema and
//! message count), lists no problem, that the plotted values at t = 5 s
//! (the legends of the windowed heights and fluctuations plots, the event
//! plots and the stress plot) are the log's own values rounded in their
//! units (mm, cm/s), of five digits at most, that the heights and
//! velocities plots' tick labels are at most three digits wide, that
//! the distributions' plots name the sample and contact counts of the last
//! second of the log in their legends, that the 3-D panel's title states
//! the colour scale and the trails, and that the panel draws the grains,
//! their trails and the flow line (pixels of their colours in its
//! screenshot); then an exchange log (MODEL.md §15) with
//! `viewer/bedload-mpt-exchange.json`, whose N(t) panel must show the `N`
//! of the step at 5 s.
//!
//! `look` installs Debian's chromium and npm's puppeteer-core on first use
//! (1-2 minutes); if that fails, or `look` is missing, this test fails and
//! says why. It never passes without having run the viewer. A plain clone
//! has no `../shared`: the test is `#[ignore]`d in `cargo test`, and
//! `tests/run.sh` runs it when `look` is there, else names it as not run.

use bedload::plan::Plan;
use std::path::PathBuf;
use std::process::Command;

use serde_json::Value;
use tempfile::TempDir;

use super::common::{record_to_bytes, repo_file};
use bedload::log::messages::{BedCollision, FlowProfile, ParticleCollision, State};

/// `look`, beside the repository in `shared/viewer/`.
fn look() -> PathBuf {
    repo_file("../shared/viewer/look")
}

/// Run `look LOG --layout LAYOUT --at 5 --strict --out OUT_DIR`: whether it
/// succeeded, and what it printed (stdout, then stderr).
fn run_look(
    look: &std::path::Path,
    log: &std::path::Path,
    layout: &std::path::Path,
    out_dir: &std::path::Path,
) -> (bool, String) {
    let out = Command::new(look)
        .arg(log)
        .arg("--layout")
        .arg(layout)
        .args(["--at", "5", "--strict", "--out"])
        .arg(out_dir)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", look.display()));
    let text = format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.success(), text)
}

/// The value the viewer's Plot legend shows for the series labelled
/// `label` (its path when it has no label): the line after it.
fn legend_value(panel: &str, label: &str) -> Option<f64> {
    legend_text(panel, label)?.parse().ok()
}

/// The text of that value, as the legend shows it.
fn legend_text<'a>(panel: &'a str, label: &str) -> Option<&'a str> {
    let mut lines = panel.lines().map(str::trim);
    lines.find(|l| *l == label)?;
    lines.next()
}

/// A height (m) as the plotted values write it: mm, to 0.1 mm.
fn mm_text(y: f64) -> String {
    fixed(y * 1e3, 1)
}

/// A velocity (m/s) as the plotted values write it: cm/s, to 0.1 cm/s.
fn cm_text(u: f64) -> String {
    fixed(u * 1e2, 1)
}

/// The width in pixels of the widest y tick label of a Plot panel's
/// screenshot: from the first column right of the panel's border (column
/// 0) with ink (grey below 180) between the title bar and the x axis's
/// labels, to the first four columns without ink (the plot area starts
/// after them). The viewer fits that strip to its widest label, and the
/// border covers the label's first pixel column: a label of five glyphs
/// (`0.030`) is 28 pixels wide there, and its leading `0` reads as part
/// of the border; one of at most three digits at most 17.
fn tick_label_width(png_path: &std::path::Path) -> usize {
    let file = std::fs::File::open(png_path)
        .unwrap_or_else(|e| panic!("no screenshot {}: {e}", png_path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let (w, h, step) = (
        info.width as usize,
        info.height as usize,
        info.color_type.samples(),
    );
    assert!(
        step >= 3 && h > 60 && w > 100,
        "{:?} {w}x{h}",
        info.color_type
    );
    let grey = |x: usize, y: usize| {
        let p = &buf[(y * w + x) * step..];
        (u32::from(p[0]) + u32::from(p[1]) + u32::from(p[2])) / 3
    };
    let ink: Vec<bool> = (0..80)
        .map(|x| (30..h - 20).any(|y| grey(x, y) < 180))
        .collect();
    let first = (1..70)
        .find(|&x| ink[x])
        .unwrap_or_else(|| panic!("no tick labels in {}", png_path.display()));
    let end = (first..76)
        .find(|&x| !ink[x..x + 4].iter().any(|&i| i))
        .unwrap_or(76);
    end - first
}

/// Pixels of a screenshot that `hue` accepts (by r, g, b): the panel
/// lights its spheres, so their pixels are shades of the entity's colour.
fn pixels_where(png_path: &std::path::Path, hue: impl Fn(i32, i32, i32) -> bool) -> usize {
    let file = std::fs::File::open(png_path)
        .unwrap_or_else(|e| panic!("no screenshot {}: {e}", png_path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let step = info.color_type.samples();
    assert!(step >= 3, "{:?}", info.color_type);
    buf[..info.buffer_size()]
        .chunks(step)
        .filter(|p| hue(i32::from(p[0]), i32::from(p[1]), i32::from(p[2])))
        .count()
}

#[test]
#[ignore = "needs ../shared/viewer/look: tests/run.sh runs it when present"]
fn lichtblick_decodes_and_plots_a_json_log_with_the_shipped_layout() {
    let look = look();
    assert!(
        look.is_file(),
        "the viewer tool {} is missing: this test needs the shared/ folder beside the repository \
         (as CI has it)",
        look.display()
    );
    let cfg = bedload::config::Config::build(
        "combined",
        None,
        &[
            "spt.duration=2".into(),
            "mpt.duration=6".into(),
            "log.encoding=json".into(),
        ],
    )
    .unwrap();
    let (_, bytes) = record_to_bytes(&cfg);
    let dir = TempDir::new().unwrap();
    let log = dir.path().join("viewer.mcap");
    std::fs::write(&log, &bytes).unwrap();
    let out_dir = dir.path().join("look");
    let layout = repo_file("viewer/bedload-mpt-combined.json");
    let (ok, text) = run_look(&look, &log, &layout, &out_dir);
    assert!(
        ok,
        "look --strict failed (a chromium or puppeteer-core install that failed says so here; \
         problems listed by the viewer also fail it):\n{text}"
    );
    let report: Value = serde_json::from_str(
        &std::fs::read_to_string(out_dir.join("report.json"))
            .unwrap_or_else(|e| panic!("look wrote no report.json ({e}):\n{text}")),
    )
    .unwrap();

    // 1. every data topic decoded: listed with its schema and message count
    let summary = mcap::Summary::read(&bytes).unwrap().expect("summary");
    let counts = &summary.stats.as_ref().unwrap().channel_message_counts;
    let listed: Vec<(String, String, u64)> = report["topics"]
        .as_array()
        .expect("topics in report.json")
        .iter()
        .map(|t| {
            let count = t[2].as_str().unwrap().replace(',', "").parse().unwrap();
            (
                t[0].as_str().unwrap().to_string(),
                t[1].as_str().unwrap().to_string(),
                count,
            )
        })
        .collect();
    let mut data_topics = 0;
    for ch in summary.channels.values() {
        let schema = ch.schema.as_ref().map(|s| s.name.clone()).unwrap();
        let n = counts[&ch.id];
        assert!(
            listed.contains(&(ch.topic.clone(), schema.clone(), n)),
            "the viewer did not decode {} ({schema}, {n} messages): it lists {listed:?}",
            ch.topic
        );
        data_topics += usize::from(!ch.topic.contains("/scene/"));
    }
    assert_eq!(
        data_topics, 8,
        "state, bed and pickup per stage, collision, flow"
    );

    // 2. no problem listed
    assert_eq!(report["problems"], Value::Array(Vec::new()), "{text}");

    // 3. the plotted values at 5 s are the log's: the last message at or
    //    before it, on the windowed and the event and flow plots
    let (mut state, mut bed, mut coll, mut flow) = (None, None, None, None);
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.log_time > 5_000_000_000 {
            continue;
        }
        match m.channel.topic.as_str() {
            "/mpt/state" => {
                // the plotted values are the particle frames'
                let s = serde_json::from_slice::<State>(&m.data).unwrap();
                if s.step % u64::from(cfg.log.scene_every) == 0 {
                    state = Some(s);
                }
            }
            "/mpt/bed" => bed = Some(serde_json::from_slice::<BedCollision>(&m.data).unwrap()),
            "/mpt/collision" => {
                coll = Some(serde_json::from_slice::<ParticleCollision>(&m.data).unwrap())
            }
            "/mpt/flow" => flow = Some(serde_json::from_slice::<FlowProfile>(&m.data).unwrap()),
            _ => {}
        }
    }
    let (state, bed) = (state.expect("a state"), bed.expect("a bed contact"));
    let (coll, flow) = (coll.expect("a collision"), flow.expect("a flow profile"));
    // the legends show the log's values rounded in their units (heights
    // in mm, velocities in cm/s, the stresses to 0.001 Pa), few digits
    // (the data channels' own values have up to 17)
    let checks: [(&str, &str, String); 9] = [
        ("Plot!heights", "y (mm) grain 2", mm_text(state.y[2])),
        ("Plot!velocities", "u (cm/s) grain 0", cm_text(state.u[0])),
        (
            "Plot!fluctuations",
            "u' (cm/s) grain 1",
            cm_text(state.uf[1]),
        ),
        (
            "Plot!fluctuations_v",
            "v' (cm/s) grain 0",
            cm_text(state.vf[0]),
        ),
        ("Plot!event_heights", "bed contact y (mm)", mm_text(bed.y)),
        (
            "Plot!event_heights",
            "particle collision yi (mm)",
            mm_text(coll.yi),
        ),
        ("Plot!event_velocities", "v_out (cm/s)", cm_text(bed.v_out)),
        ("Plot!stress", "tau_wall (Pa)", fixed(flow.tau_wall, 3)),
        ("Plot!stress", "drag (Pa)", fixed(flow.drag, 3)),
    ];
    for (id, label, want) in checks {
        let panel = report["panels"][id]
            .as_str()
            .unwrap_or_else(|| panic!("no panel {id} in the page"));
        let shown = legend_text(panel, label)
            .unwrap_or_else(|| panic!("no value for {label} in {id}: {panel:?}"));
        assert_eq!(shown, want, "{id} {label}: shown {shown}, logged {want}");
        let digits = shown.chars().filter(char::is_ascii_digit).count();
        assert!(digits <= 5, "{id} {label}: {shown} has {digits} digits");
    }
    // the tick labels of the heights and velocities plots are whole: at
    // most three digits wide, no decimal whose leading 0 the border covers
    for id in ["Plot!heights", "Plot!event_heights", "Plot!velocities"] {
        let shot = out_dir.join(format!("panel-{}.png", id.replace('!', "_")));
        let width = tick_label_width(&shot);
        assert!(
            width <= 17,
            "{id}: tick labels {width} px wide (more than three digits) in {}",
            shot.display()
        );
    }
    // the two x-y plots of the current message: their series are listed,
    // labelled with their units
    for (id, path) in [
        ("Plot!grains", "y (mm) at x (m)"),
        ("Plot!profile", "y (mm) at U (m/s)"),
    ] {
        let panel = report["panels"][id].as_str().unwrap_or("");
        assert!(panel.contains(path), "{id}: {panel:?}");
    }

    // the running distributions (viewer channel): p(y)'s legend names the
    // window and its sample count, the grains of the state messages of the
    // last second; the velocities-out plot its bed contacts
    let (mut samples, mut contacts) = (0usize, 0usize);
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.log_time <= 4_000_000_000 || m.log_time > 5_000_000_000 {
            continue;
        }
        match m.channel.topic.as_str() {
            "/mpt/state" => samples += serde_json::from_slice::<State>(&m.data).unwrap().id.len(),
            "/mpt/bed" => contacts += 1,
            _ => {}
        }
    }
    for (id, label, want) in [
        (
            "Plot!dist_p",
            "samples (last 1 s)",
            format!("n = {samples}"),
        ),
        (
            "Plot!dist_u",
            "samples (last 1 s)",
            format!("n = {samples}"),
        ),
        (
            "Plot!dist_impact",
            "contacts (last 1 s)",
            format!("n = {contacts}"),
        ),
    ] {
        let panel = report["panels"][id]
            .as_str()
            .unwrap_or_else(|| panic!("no panel {id} in the page"));
        let mut lines = panel.lines().map(str::trim);
        assert!(lines.any(|l| l == label), "{id}: no {label} in {panel:?}");
        assert_eq!(lines.next(), Some(want.as_str()), "{id}: {panel:?}");
    }

    // the 3-D panel's title states the colour scale and the trails
    let scene_text = report["panels"]["3D!scene"].as_str().unwrap_or("");
    assert!(
        scene_text.contains("grain colour: speed 0 m/s (yellow) to 2 m/s")
            && scene_text.contains("trail: its path over the last 0.2 s"),
        "{scene_text:?}"
    );

    // 4. the 3-D panel draws the grains (yellow to red-orange by speed:
    //    `scene::speed_color`, lit; every shade passes this test) and the
    //    mean flow line (blue: FLOW_COLOR) with its label; the bed and the
    //    grid are grey, the background white
    let shot = out_dir.join("panel-3D_scene.png");
    let grains = pixels_where(&shot, |r, g, b| r > g + 40 && g > b + 20);
    let line = pixels_where(&shot, |r, g, b| b > r + 80 && b > g + 40);
    assert!(grains > 300, "{grains} grain pixels in {}", shot.display());
    assert!(line > 300, "{line} blue pixels in {}", shot.display());
    // the trails: the grains' colours at `TRAIL_ALPHA` over the white
    // background, paler than a lit sphere's shades (the edges of spheres
    // pass too: in pictures without trails, under 8 % of the grains'
    // pixels; with them, more than the grains')
    let trails = pixels_where(&shot, |r, g, b| {
        r > 235 && g > 180 && g < 235 && b > 120 && b < 215 && r > g + 15 && g > b + 10
    });
    assert!(
        trails > 300 && 3 * trails > grains,
        "{trails} trail pixels, {grains} grain pixels in {}",
        shot.display()
    );

    // 5. an exchange log (MODEL.md §15) with its shipped layout: the N(t)
    //    panel shows the N of the viewer channel's last count at 5 s, which
    //    is the length of that step's state
    exchange_log_in_the_viewer(&look, dir.path());
}

/// Part 5 of the test above.
fn exchange_log_in_the_viewer(look: &std::path::Path, dir: &std::path::Path) {
    let cfg = bedload::config::Config::build(
        "exchange",
        None,
        &[
            "spt.duration=1".into(),
            "mpt.duration=6".into(),
            "log.encoding=json".into(),
        ],
    )
    .unwrap();
    let (_, bytes) = record_to_bytes(&cfg);
    let log = dir.join("exchange.mcap");
    std::fs::write(&log, &bytes).unwrap();
    let out_dir = dir.join("look-exchange");
    let layout = repo_file("viewer/bedload-mpt-exchange.json");
    let (ok, text) = run_look(look, &log, &layout, &out_dir);
    assert!(ok, "look --strict failed:\n{text}");
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("report.json")).unwrap())
            .unwrap();
    assert_eq!(report["problems"], Value::Array(Vec::new()), "{text}");
    let listed = report["topics"].to_string();
    assert!(listed.contains("/mpt/scene/exchange"), "{listed}");
    // the last count and state at or before 5 s
    let (mut count, mut state) = (None, None);
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.log_time > 5_000_000_000 {
            continue;
        }
        match m.channel.topic.as_str() {
            "/mpt/scene/exchange" => {
                let v: Value = serde_json::from_slice(&m.data).unwrap();
                let n = v["entities"][0]["metadata"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .find(|kv| kv["key"] == "N")
                    .and_then(|kv| kv["value"].as_str()?.parse::<f64>().ok())
                    .expect("N in the count");
                count = Some((m.log_time, n));
            }
            "/mpt/state" => {
                let s: State = serde_json::from_slice(&m.data).unwrap();
                state = Some((m.log_time, s));
            }
            _ => {}
        }
    }
    let ((t_count, n), (t_state, state)) = (count.expect("a count"), state.expect("a state"));
    assert_eq!(t_count, t_state, "a frame at the last step before 5 s");
    assert_eq!(n, state.id.len() as f64);
    let panel = report["panels"]["Plot!exchange"]
        .as_str()
        .unwrap_or_else(|| panic!("no N(t) panel: {text}"));
    let shown = legend_value(panel, "N (grains)").unwrap_or_else(|| panic!("no N in {panel:?}"));
    assert_eq!(shown, n, "N(t) panel at 5 s: {panel:?}");
    let heights = report["panels"]["Plot!heights"].as_str().unwrap_or("");
    let y0 = legend_text(heights, "y (mm) index 0").unwrap_or_else(|| panic!("{heights:?}"));
    assert_eq!(y0, mm_text(state.y[0]), "{heights:?}");
}

/// The layouts shipped in `viewer/` are `bedload layout`'s output, byte for
/// byte, and a log's layout is its variant's.
#[test]
fn shipped_layouts_are_the_generated_ones() {
    use bedload::layouts::{shipped_command, shipped_spec, SHIPPED};
    use bedload::log::layout::layout_text;
    let mut names = Vec::new();
    for (stage, variant) in SHIPPED {
        let spec = shipped_spec(stage, variant).unwrap();
        let path = repo_file(&format!("viewer/{}", spec.file_name()));
        let shipped =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(
            shipped == layout_text(&spec),
            "{} is not what `{} > {}` writes: run that",
            path.display(),
            shipped_command(stage, variant),
            path.display()
        );
        names.push(spec.file_name());
    }
    let mut listed: Vec<String> = std::fs::read_dir(repo_file("viewer"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".json"))
        .collect();
    listed.sort();
    names.sort();
    assert_eq!(listed, names, "viewer/ holds exactly the shipped layouts");

    // a log's layout: its variant, its own L, d and depth
    use bedload::layouts::spec_of_log;
    use bedload::log::topics::Stage;
    for (preset, coupled, turbulent, exchange) in [
        ("short", false, false, false),
        ("combined", true, true, false),
        ("exchange", false, false, true),
    ] {
        let cfg = bedload::config::Config::build(
            preset,
            None,
            &["spt.duration=0.2".into(), "mpt.duration=0.1".into()],
        )
        .unwrap();
        let (summary, bytes) = record_to_bytes(&cfg);
        let dir = TempDir::new().unwrap();
        let log = dir.path().join("a log.mcap");
        std::fs::write(&log, &bytes).unwrap();
        let spec = spec_of_log(&log, Stage::Mpt).unwrap();
        assert_eq!(
            (spec.coupled, spec.turbulent, spec.exchange),
            (coupled, turbulent, exchange),
            "{preset}"
        );
        let z = summary.sizing.as_ref().expect("sizing");
        assert_eq!(spec.length, z.length, "{preset}");
        assert_eq!(spec.diameter, cfg.particle.diameter);
        assert_eq!(spec.depth, cfg.flow.depth);
        let spt = spec_of_log(&log, Stage::Spt).unwrap();
        assert_eq!(
            (spt.coupled, spt.length),
            (false, cfg.spt_length()),
            "{preset}"
        );
    }
}

/// An exchange log's viewer channel `/mpt/scene/exchange` (what the N(t)
/// panel plots): at each particle frame, `N` is the length of the state
/// of that step, the totals are the entrainment and deposition messages so
/// far, the marks are there exactly when one happened since the previous
/// frame; the channel has one message per particle frame, and a run
/// without exchange has no such channel.
#[test]
fn the_exchange_viewer_channel_counts_what_the_data_channels_hold() {
    use super::pin::decode_data;
    let cfg = bedload::config::Config::build(
        "exchange",
        None,
        &["spt.duration=0.5".into(), "mpt.duration=3".into()],
    )
    .unwrap();
    let (_, bytes) = record_to_bytes(&cfg);
    let (mut n, mut entrained, mut deposited) = (None, 0u64, 0u64);
    let (mut since_e, mut since_d) = (0u64, 0u64);
    let (mut frames, mut counts, mut marks) = (0, 0, [0, 0]);
    // N(t) as a step: before a frame's count with events since the last,
    // the last frame's count again at the frame's time (the step's foot)
    let (mut last_n, mut feet, mut footed) = (None::<u64>, 0, false);
    // in time order, a frame's count after the data of its instant (the
    // writer may chunk the viewer channels apart from the data)
    let mut all: Vec<_> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .collect();
    all.sort_by_key(|m| (m.log_time, m.channel.topic == "/mpt/scene/exchange"));
    for m in all {
        match m.channel.topic.as_str() {
            "/mpt/state" => {
                let v = decode_data(&m.channel.message_encoding, &m.data);
                n = Some(v["id"].as_array().unwrap().len() as u64);
            }
            "/mpt/pickup" => {
                let v = decode_data(&m.channel.message_encoding, &m.data);
                if v["cause"] == "entrainment" {
                    entrained += 1;
                    since_e += 1;
                }
            }
            "/mpt/bed" => {
                let v = decode_data(&m.channel.message_encoding, &m.data);
                if v["stopped"] == true {
                    deposited += 1;
                    since_d += 1;
                }
            }
            "/mpt/scene/particles" => frames += 1,
            "/mpt/scene/exchange" => {
                counts += 1;
                let v: Value = serde_json::from_slice(&m.data).unwrap();
                let e = &v["entities"][0];
                assert_eq!(e["id"], "exchange");
                let meta: std::collections::BTreeMap<String, u64> = e["metadata"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|kv| {
                        (
                            kv["key"].as_str().unwrap().to_string(),
                            kv["value"].as_str().unwrap().parse().unwrap(),
                        )
                    })
                    .collect();
                let n = n.expect("a state before the frame");
                let t = m.log_time;
                if since_e + since_d > 0 && meta["entrained_since"] + meta["deposited_since"] == 0 {
                    assert!(!footed, "t = {t} ns: one foot per step");
                    assert_eq!(Some(meta["N"]), last_n, "t = {t} ns: the foot");
                    assert_eq!(meta["entrained"], entrained - since_e, "t = {t} ns");
                    assert_eq!(meta["deposited"], deposited - since_d, "t = {t} ns");
                    assert!(
                        !meta.contains_key("N_entrainment") && !meta.contains_key("N_deposition")
                    );
                    (feet, footed) = (feet + 1, true);
                    continue;
                }
                if since_e + since_d > 0 && last_n.is_some() {
                    assert!(footed, "t = {t} ns: a step without its foot");
                }
                (last_n, footed) = (Some(n), false);
                assert_eq!(meta["N"], n, "t = {t} ns");
                assert_eq!(meta["entrained"], entrained, "t = {t} ns");
                assert_eq!(meta["deposited"], deposited, "t = {t} ns");
                assert_eq!(meta["entrained_since"], since_e, "t = {t} ns");
                assert_eq!(meta["deposited_since"], since_d, "t = {t} ns");
                assert_eq!(meta.get("N_entrainment"), (since_e > 0).then_some(&n));
                assert_eq!(meta.get("N_deposition"), (since_d > 0).then_some(&n));
                marks[0] += usize::from(since_e > 0);
                marks[1] += usize::from(since_d > 0);
                let text = e["texts"][0]["text"].as_str().unwrap();
                assert!(
                    text.starts_with(&format!("N = {n} grains in motion")),
                    "{text}"
                );
                (since_e, since_d) = (0, 0);
            }
            _ => {}
        }
    }
    assert_eq!(
        counts,
        frames + feet,
        "one count per particle frame and step"
    );
    assert!(feet > 0, "no steps drawn");
    assert!(frames > 100, "{frames} frames");
    assert!(
        marks[0] > 0 && marks[1] > 0 && entrained > 0 && deposited > 0,
        "{marks:?} {entrained} {deposited}"
    );
    // the paper case: no exchange, no count channel
    let cfg = bedload::config::Config::build(
        "short",
        None,
        &["spt.duration=0.2".into(), "mpt.duration=0.1".into()],
    )
    .unwrap();
    let (_, bytes) = record_to_bytes(&cfg);
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert!(summary
        .channels
        .values()
        .all(|c| c.topic != "/mpt/scene/exchange"));
}

/// The values of the entity `id` under `key` in a viewer message.
fn meta_values(data: &[u8], id: &str, key: &str) -> Vec<String> {
    let v: Value = serde_json::from_slice(data).unwrap();
    v["entities"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["id"] == id)
        .flat_map(|e| e["metadata"].as_array().unwrap().clone())
        .filter(|kv| kv["key"] == key)
        .map(|kv| kv["value"].as_str().unwrap().to_string())
        .collect()
}

/// `v` to `decimals` places as the plotted values write it (no `-0`).
fn fixed(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    if s.parse::<f64>().unwrap() == 0.0 {
        format!("{:.decimals$}", 0.0)
    } else {
        s
    }
}

/// The plotted values (`/STAGE/scene/plots`, `/STAGE/scene/contacts`,
/// `/mpt/scene/collisions`, the flow's on `/mpt/scene/flow`) are the data
/// channels' values of the same instant, rounded in their units: heights
/// to 0.1 mm, velocities to 0.1 cm/s, x to the mm, stresses to 0.001 Pa,
/// one message per frame and per event.
#[test]
fn the_plotted_values_are_the_data_channels_rounded() {
    use super::pin::decode_data;
    use std::collections::BTreeMap;
    let cfg = bedload::config::Config::build(
        "combined",
        None,
        &["spt.duration=0.5".into(), "mpt.duration=1".into()],
    )
    .unwrap();
    let (_, bytes) = record_to_bytes(&cfg);
    let mut all: Vec<_> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .collect();
    // at one instant, the data before the viewer's copies
    all.sort_by_key(|m| (m.log_time, m.channel.topic.contains("/scene/")));
    // by stage (both start at t = 0)
    let (mut state, mut bed) = (BTreeMap::new(), BTreeMap::new());
    let (mut coll, mut flow) = (None, None);
    let mut checked = [0usize; 4];
    let mm = |y: f64| fixed(y * 1e3, 1);
    let cm = |u: f64| fixed(u * 1e2, 1);
    let f64s = |v: &Value| -> Vec<f64> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    for m in &all {
        let topic = m.channel.topic.as_str();
        let stage = &topic[..4];
        let data = || decode_data(&m.channel.message_encoding, &m.data);
        match topic {
            "/spt/state" | "/mpt/state" => {
                state.insert(stage, data());
            }
            "/spt/bed" | "/mpt/bed" => {
                bed.insert(stage, data());
            }
            "/mpt/collision" => coll = Some(data()),
            "/mpt/flow" => flow = Some(data()),
            "/spt/scene/plots" | "/mpt/scene/plots" => {
                let s = &state[stage];
                assert_eq!(
                    s["t"].as_f64().map(|t| (t * 1e9).round() as u64),
                    Some(m.log_time)
                );
                let (y, u, uf) = (f64s(&s["y"]), f64s(&s["u"]), f64s(&s["uf"]));
                let x = f64s(&s["x"]);
                let get = |k: &str| meta_values(&m.data, "grains", k);
                assert_eq!(get("y"), y.iter().map(|&v| mm(v)).collect::<Vec<_>>());
                let xs: Vec<String> = x.iter().map(|&v| fixed(v, 3)).collect();
                assert_eq!(get("x"), xs);
                for i in 0..y.len().min(3) {
                    assert_eq!(get(&format!("y_{i}")), [mm(y[i])], "{topic}");
                    assert_eq!(get(&format!("u_{i}")), [cm(u[i])], "{topic}");
                    assert_eq!(get(&format!("uf_{i}")), [cm(uf[i])], "{topic}");
                }
                checked[0] += 1;
            }
            "/spt/scene/contacts" | "/mpt/scene/contacts" => {
                let b = bed.remove(stage).expect("its bed contact first");
                let get = |k: &str| meta_values(&m.data, "bed", k);
                assert_eq!(get("y"), [mm(b["y"].as_f64().unwrap())]);
                assert_eq!(get("u_out"), [cm(b["u_out"].as_f64().unwrap())]);
                assert_eq!(get("v_out"), [cm(b["v_out"].as_f64().unwrap())]);
                checked[1] += 1;
            }
            "/mpt/scene/collisions" => {
                let c = coll.take().expect("its collision first");
                let yi = meta_values(&m.data, "collision", "yi");
                assert_eq!(yi, [mm(c["yi"].as_f64().unwrap())]);
                checked[2] += 1;
            }
            "/mpt/scene/flow" => {
                let f = flow.take().expect("its flow profile first");
                let get = |k: &str| meta_values(&m.data, "flow", k);
                for k in ["tau_wall", "drag"] {
                    assert_eq!(get(k), [fixed(f[k].as_f64().unwrap(), 3)], "{k}");
                }
                let ys: Vec<String> = f64s(&f["y"]).iter().map(|&v| mm(v)).collect();
                let us: Vec<String> = f64s(&f["u"]).iter().map(|&v| fixed(v, 3)).collect();
                assert_eq!(get("y"), ys);
                assert_eq!(get("U"), us);
                checked[3] += 1;
            }
            _ => {}
        }
    }
    assert!(checked.iter().all(|&n| n > 0), "{checked:?}");
}
