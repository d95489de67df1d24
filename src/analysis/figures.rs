//! Figures (plotters), PNG or SVG, each with axis labels and units, the
//! analysis options in a caption line, and the logs it shows.
//!
//! | file | what |
//! |---|---|
//! | `fig10_existence_probability` | p(y) of SPT and MPT (paper Fig. 10) |
//! | `fig11_velocity_profile` | mean u against height (paper Fig. 11) |
//! | `fig12_normalised_profile` | u / u(ref) against height (paper Fig. 12) |
//! | `fig08_snapshots` | ten consecutive MPT snapshots with ids and the bed (paper Fig. 8) |
//! | `fig09_trajectories` | a few MPT grains, height against unwrapped distance, collisions marked (paper Fig. 9) |
//! | `contact_heights` | histogram of particle-collision contact heights |
//! | `saltation_lengths`, `saltation_heights` | saltation histograms |
//! | `window_convergence` | L1 distance of consecutive windows' p |
//! | `exchange_series` | exchange logs (MODEL.md §16): mean N and q per window against time |
//! | `lives_step_lengths`, `lives_residence_times` | histograms of the complete lives' Λ and T_r |
//! | `q_star_formulas` | q* of exchange logs at the flow's θ against MPM, Wong & Parker and FLvB |
//! | `graded_w_star` | graded logs (MODEL.md §18d): each class's W_i* at its φ on Wilcock & Crowe's W*(φ) |
//! | `graded_shares` | graded logs: p_i/F_i' against d_i/d_m', the model's and Wilcock & Crowe's |
//! | `graded_existence_probability` | graded logs: p(y) of every class, heights in the log's d (d_m) |
//!
//! With several logs, the pooled curve is drawn thick with a band of ±1
//! standard deviation between logs, and each log thin. Profile points come
//! from bins with at least [`MIN_COUNT`] samples. Text is drawn with the
//! bundled DejaVu Sans (`assets/fonts/`), so no system font is needed.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

use crate::analysis::accumulate::Bins;
use crate::analysis::pool::Pooled;
use crate::analysis::replay::StageResult;
use crate::analysis::summary::window_l1;
use crate::analysis::tables::{bin_spread, normalised};
use crate::analysis::{AnalysisError, LogResult, Options};
use crate::log::topics::Stage;

/// Fewest samples a bin needs for its mean velocity to be drawn.
pub const MIN_COUNT: u64 = 20;

static FONT: Once = Once::new();

fn register() {
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
        // The bundled font is valid; if registration ever failed, text would
        // be missing but nothing else would break.
        let _ = register_font("sans-serif", FontStyle::Normal, bytes);
    });
}

/// Output format of the figures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PlotFormat {
    /// PNG bitmaps.
    Png,
    /// SVG vector files.
    Svg,
    /// No figures.
    None,
}

type R = Result<(), String>;

trait S<T> {
    fn s(self) -> Result<T, String>;
}
impl<T, E: std::fmt::Display> S<T> for Result<T, E> {
    fn s(self) -> Result<T, String> {
        self.map_err(|e| e.to_string())
    }
}

/// A line through `pts` with a dot at each, in the legend as `label`.
fn line_with_points<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    pts: &[(f64, f64)],
    col: RGBColor,
    label: String,
) -> R {
    chart
        .draw_series(LineSeries::new(pts.to_vec(), col.stroke_width(2)))
        .s()?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2)));
    chart
        .draw_series(pts.iter().map(|&p| Circle::new(p, 2, col.filled())))
        .s()?;
    Ok(())
}

/// The legend box of a chart, upper right.
fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
) -> R {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font(("sans-serif", 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .s()
}

const SPT_C: RGBColor = RGBColor(31, 119, 180);
const MPT_C: RGBColor = RGBColor(214, 39, 40);
const GRAIN_C: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

fn stage_color(s: Stage) -> RGBColor {
    match s {
        Stage::Spt => SPT_C,
        Stage::Mpt => MPT_C,
    }
}

/// Draws a figure in memory and writes it through an [`Output`]
/// (crate::output::Output): a figure file appears whole or not at all.
macro_rules! render {
    ($fmt:expr, $path:expr, $size:expr, $f:expr) => {{
        let path: &Path = $path;
        let size: (u32, u32) = $size;
        let r: R = match $fmt {
            PlotFormat::Png => {
                let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
                let drawn = {
                    let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
                    ($f)(&root).and_then(|_| root.present().s())
                };
                drawn
                    .and_then(|_| encode_png(&rgb, size))
                    .and_then(|png| crate::output::write_whole(path, &png).s())
            }
            PlotFormat::Svg => {
                let mut svg = String::new();
                let drawn = {
                    let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
                    ($f)(&root).and_then(|_| root.present().s())
                };
                drawn.and_then(|_| crate::output::write_whole(path, svg.as_bytes()).s())
            }
            PlotFormat::None => Ok(()),
        };
        r.map_err(|e| AnalysisError::Output {
            path: path.display().to_string(),
            what: e,
        })
    }};
}

/// An 8-bit RGB image as PNG bytes.
fn encode_png(rgb: &[u8], (w, h): (u32, u32)) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        // as plotters' own encoder writes them: adaptive filtering per row
        enc.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
        let mut wr = enc.write_header().s()?;
        wr.write_image_data(rgb).s()?;
        wr.finish().s()?;
    }
    Ok(out)
}

/// Splits off a caption strip at the bottom, draws it, returns the plot area.
fn with_caption<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    caption: &str,
) -> Result<DrawingArea<DB, Shift>, String> {
    root.fill(&WHITE).s()?;
    let (_, h) = root.dim_in_pixel();
    let lines: Vec<&str> = caption.lines().collect();
    let strip = 8 + 16 * lines.len() as u32;
    let (top, bottom) = root.split_vertically(h.saturating_sub(strip));
    for (k, l) in lines.iter().enumerate() {
        bottom
            .draw(&Text::new(
                l.to_string(),
                (10, 4 + 16 * k as i32),
                ("sans-serif", 13).into_font().color(&RGBColor(80, 80, 80)),
            ))
            .s()?;
    }
    Ok(top)
}

/// The data of one figure's curves: per stage, the pooled (or single) result,
/// the per-log results and the per-bin spread.
struct StageCurves<'a> {
    stage: Stage,
    main: &'a StageResult,
    logs: Vec<&'a StageResult>,
    spread: Option<Vec<(f64, f64, f64)>>,
}

fn curves<'a>(pooled: &'a [Pooled<'a>], o: &Options) -> Vec<StageCurves<'a>> {
    let mut v = Vec::new();
    for p in pooled {
        if p.logs.len() == 1 {
            v.push(StageCurves {
                stage: p.stage,
                main: p.logs[0],
                logs: Vec::new(),
                spread: None,
            });
        } else {
            v.push(StageCurves {
                stage: p.stage,
                main: &p.merged,
                logs: p.logs.clone(),
                spread: Some(bin_spread(&p.logs, o.ref_height)),
            });
        }
    }
    v
}

/// What a profile figure plots: `value(result, bin)` on x against the bin
/// centre on y, with the spread component `spread_of` of the between-log
/// spread as a band; bins below [`MIN_COUNT`] samples are left out when
/// `need_count`.
struct ProfileSpec<'a> {
    title: String,
    x_desc: String,
    caption: String,
    value: &'a dyn Fn(&StageResult, usize) -> f64,
    spread_of: fn((f64, f64, f64)) -> f64,
    need_count: bool,
}

impl ProfileSpec<'_> {
    fn shown(&self, r: &StageResult, i: usize) -> bool {
        !self.need_count || r.profile.count[i] >= MIN_COUNT
    }
    /// `(value, bin centre)` of the bins shown with a finite value.
    fn points(&self, r: &StageResult) -> Vec<(f64, f64)> {
        let bins = r.profile.bins;
        (0..bins.n)
            .filter(|&i| self.shown(r, i))
            .map(|i| ((self.value)(r, i), bins.centre(i)))
            .filter(|p| p.0.is_finite())
            .collect()
    }
    /// The ±1 sd band between logs, as a closed polygon.
    fn band(&self, r: &StageResult, spread: &[(f64, f64, f64)]) -> Vec<(f64, f64)> {
        let bins = r.profile.bins;
        let (mut lo, mut hi) = (Vec::new(), Vec::new());
        for i in (0..bins.n).filter(|&i| self.shown(r, i)) {
            let (v, s) = ((self.value)(r, i), (self.spread_of)(spread[i]));
            if v.is_finite() && s.is_finite() {
                lo.push((v - s, bins.centre(i)));
                hi.push((v + s, bins.centre(i)));
            }
        }
        hi.reverse();
        lo.extend(hi);
        lo
    }
}

/// A profile figure (Figs. 10–12): one curve per stage, with the logs of a
/// pooled stage and their ±1 sd band behind it.
fn profile_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    spec: &ProfileSpec<'_>,
    cs: &[StageCurves<'_>],
    o: &Options,
) -> R {
    let area = with_caption(root, &spec.caption)?;
    let Some(bins) = cs.first().map(|c| c.main.profile.bins) else {
        return Ok(());
    };
    let pts_all: Vec<Vec<(f64, f64)>> = cs.iter().map(|c| spec.points(c.main)).collect();
    let (mut xmin, mut xmax, mut ymax) = (0.0f64, 0.0f64, bins.lo + 1.0);
    for p in pts_all.iter().flatten() {
        xmin = xmin.min(p.0);
        xmax = xmax.max(p.0);
        if p.0 != 0.0 {
            ymax = ymax.max(p.1 + bins.width);
        }
    }
    ymax = ymax.min(bins.hi());
    let pad = 0.05 * (xmax - xmin).max(1e-12);
    let mut chart = ChartBuilder::on(&area)
        .caption(&spec.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d((xmin - pad)..(xmax + pad), bins.lo..ymax)
        .s()?;
    chart
        .configure_mesh()
        .x_desc(&spec.x_desc)
        .y_desc(o.height_origin.axis_label())
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .draw()
        .s()?;
    for (c, pts) in cs.iter().zip(&pts_all) {
        let col = stage_color(c.stage);
        if let Some(sp) = &c.spread {
            let band = spec.band(c.main, sp);
            if band.len() > 2 {
                chart
                    .draw_series(std::iter::once(Polygon::new(band, col.mix(0.18).filled())))
                    .s()?;
            }
            for r in &c.logs {
                chart
                    .draw_series(LineSeries::new(
                        spec.points(r),
                        col.mix(0.45).stroke_width(1),
                    ))
                    .s()?;
            }
        }
        let label = if c.logs.len() > 1 {
            format!(
                "{} pooled ({} logs, band ±1 sd)",
                c.stage.name().to_uppercase(),
                c.logs.len()
            )
        } else {
            c.stage.name().to_uppercase()
        };
        line_with_points(&mut chart, pts, col, label)?;
    }
    legend(&mut chart)
}

fn histogram_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    caption: &str,
    series: &[(String, RGBColor, Bins, Vec<f64>)],
) -> R {
    let area = with_caption(root, caption)?;
    let Some(b0) = series.first().map(|s| s.2) else {
        return Ok(());
    };
    let ymax = series
        .iter()
        .flat_map(|s| s.3.iter().copied())
        .filter(|x| x.is_finite())
        .fold(0.0f64, f64::max)
        .max(1e-12)
        * 1.1;
    let mut chart = ChartBuilder::on(&area)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(b0.lo..b0.hi(), 0.0..ymax)
        .s()?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .draw()
        .s()?;
    for (label, col, b, v) in series {
        let col = *col;
        chart
            .draw_series(
                (0..b.n)
                    .filter(|&i| v[i].is_finite() && v[i] > 0.0)
                    .map(|i| {
                        Rectangle::new(
                            [(b.edge(i), 0.0), (b.edge(i + 1), v[i])],
                            col.mix(0.35).filled(),
                        )
                    }),
            )
            .s()?;
        // Outline as a step line.
        let mut step = Vec::with_capacity(2 * b.n + 2);
        step.push((b.lo, 0.0));
        for (i, &y) in v.iter().enumerate() {
            let y = if y.is_finite() { y } else { 0.0 };
            step.push((b.edge(i), y));
            step.push((b.edge(i + 1), y));
        }
        step.push((b.hi(), 0.0));
        chart
            .draw_series(LineSeries::new(step, col.stroke_width(2)))
            .s()?
            .label(label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2)));
    }
    legend(&mut chart)
}

/// Fig. 8. Heights are `y/d − off`, `off` the height origin's offset above
/// the bed-sphere centres (`HeightOrigin::offset`), like every other figure.
fn snapshots_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    r: &StageResult,
    label: &str,
    caption: &str,
    off: f64,
    y_label: &str,
) -> R {
    let area = with_caption(root, caption)?;
    let d = r.run.d;
    let (l, ytop) = snapshot_extent(r);
    let (area, title_area) = {
        let (_, h) = area.dim_in_pixel();
        let (t, a) = area.split_vertically(36.min(h));
        (a, t)
    };
    title_area
        .draw(&Text::new(
            format!(
                "Fig. 8: MPT snapshots, {label} (ids labelled, bed grey, every {:.3} s)",
                snapshot_interval(r)
            ),
            (12, 8),
            ("sans-serif", 20),
        ))
        .s()?;
    let panels = area.split_evenly((r.snapshots.len().max(1), 1));
    for (s, p) in r.snapshots.iter().zip(panels.iter()) {
        let mut chart = ChartBuilder::on(p)
            .margin(4)
            .x_label_area_size(22)
            .y_label_area_size(44)
            .build_cartesian_2d(-0.5..(l + 0.5), (-0.6 - off)..(ytop - off))
            .s()?;
        chart
            .configure_mesh()
            .disable_mesh()
            .y_labels(3)
            .x_labels(10)
            .label_style(("sans-serif", 11))
            .y_desc(y_label)
            .axis_desc_style(("sans-serif", 11))
            .draw()
            .s()?;
        let (px0, _) = chart.backend_coord(&(0.0, 0.0));
        let (px1, _) = chart.backend_coord(&(1.0, 0.0));
        let rad = ((px1 - px0) as f64 * 0.5).max(1.0) as i32;
        let nb = l.round() as i64;
        chart
            .draw_series(
                (0..nb)
                    .map(|k| Circle::new((k as f64, -off), rad, RGBColor(170, 170, 170).filled())),
            )
            .s()?;
        for i in 0..s.id.len() {
            let c = GRAIN_C[s.id[i] as usize % GRAIN_C.len()];
            let (x, y) = (s.x[i] / d, s.y[i] / d - off);
            chart
                .draw_series(std::iter::once(Circle::new((x, y), rad, c.filled())))
                .s()?;
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{}", s.id[i]),
                    (x, y + 0.6),
                    ("sans-serif", 12).into_font().color(&BLACK),
                )))
                .s()?;
        }
        chart
            .draw_series(std::iter::once(Text::new(
                format!("t = {:.3} s", s.t),
                (-0.3, ytop - off - 0.4),
                ("sans-serif", 12),
            )))
            .s()?;
    }
    Ok(())
}

/// Length of the control volume and top of the panels, in d (heights above
/// the bed-sphere centres).
fn snapshot_extent(r: &StageResult) -> (f64, f64) {
    let d = r.run.d;
    let l = r.length.as_ref().map(|x| x.0 / d).unwrap_or_else(|| {
        r.snapshots
            .iter()
            .flat_map(|s| s.x.iter())
            .fold(1.0f64, |a, &x| a.max(x / d + 1.0))
            .ceil()
    });
    let ytop = r
        .snapshots
        .iter()
        .flat_map(|s| s.y.iter())
        .fold(4.0f64, |a, &y| a.max(y / d + 1.0))
        .ceil();
    (l, ytop)
}

/// Figure size giving the snapshot panels equal scales in x and y.
fn snapshot_size(r: &StageResult) -> (u32, u32) {
    let (l, ytop) = snapshot_extent(r);
    let w = 1300u32;
    let px_per_d = (w as f64 - 60.0) / (l + 1.0);
    let panel = ((ytop + 0.6) * px_per_d) as u32 + 30;
    (w, 36 + 60 + panel * r.snapshots.len().max(1) as u32)
}

fn snapshot_interval(r: &StageResult) -> f64 {
    if r.snapshots.len() >= 2 {
        r.snapshots[1].t - r.snapshots[0].t
    } else {
        0.0
    }
}

/// The `n` grains with the most particle collisions in the span (ties: lower id).
fn chosen_trajectories(r: &StageResult, n: usize) -> Vec<&crate::analysis::replay::Trajectory> {
    let mut t: Vec<_> = r
        .trajectories
        .iter()
        .filter(|t| !t.points.is_empty())
        .collect();
    t.sort_by_key(|t| (std::cmp::Reverse(t.collisions.len()), t.id));
    t.truncate(n);
    t.sort_by_key(|t| t.id);
    t
}

/// Fig. 9, heights `y/d − off` as in [`snapshots_figure`]. (About 80
/// lines: one chart built, then its series drawn; split, the chart would
/// have to be passed between functions with its backend's type.)
fn trajectories_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    trajectories: &[&crate::analysis::replay::Trajectory],
    d: f64,
    off: f64,
    label: &str,
    caption: &str,
    y_label: &str,
) -> R {
    let area = with_caption(root, caption)?;
    let (mut x0, mut x1, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, 2.0f64);
    for t in trajectories {
        for &(x, y) in t.points.iter().chain(&t.collisions).chain(&t.contacts) {
            x0 = x0.min(x / d);
            x1 = x1.max(x / d);
            y1 = y1.max(y / d);
        }
    }
    if !x0.is_finite() {
        x0 = 0.0;
        x1 = 1.0;
    }
    let mut chart = ChartBuilder::on(&area)
        .caption(
            format!("Fig. 9: trajectories of MPT grains, {label}"),
            ("sans-serif", 22),
        )
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d((x0 - 1.0)..(x1 + 1.0), (0.5 - off)..(y1 + 0.5 - off))
        .s()?;
    chart
        .configure_mesh()
        .x_desc("unwrapped distance x_u/d")
        .y_desc(format!("centre height {y_label}"))
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .draw()
        .s()?;
    for t in trajectories {
        let c = GRAIN_C[t.id as usize % GRAIN_C.len()];
        chart
            .draw_series(LineSeries::new(
                t.points.iter().map(|&(x, y)| (x / d, y / d - off)),
                c.stroke_width(2),
            ))
            .s()?
            .label(format!(
                "grain {} ({} collisions)",
                t.id,
                t.collisions.len()
            ))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        chart
            .draw_series(
                t.collisions
                    .iter()
                    .map(|&(x, y)| Cross::new((x / d, y / d - off), 6, BLACK.stroke_width(2))),
            )
            .s()?;
        chart
            .draw_series(
                t.contacts
                    .iter()
                    .map(|&(x, y)| Circle::new((x / d, y / d - off), 3, c.filled())),
            )
            .s()?;
    }
    // Legend entries for the markers.
    chart
        .draw_series(std::iter::empty::<Cross<(f64, f64), i32>>())
        .s()?
        .label("particle collision (×)")
        .legend(|(x, y)| Cross::new((x + 10, y), 5, BLACK.stroke_width(2)));
    chart
        .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
        .s()?
        .label("bed contact (•)")
        .legend(|(x, y)| Circle::new((x + 10, y), 3, BLACK.filled()));
    legend(&mut chart)
}

fn convergence_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    logs: &[LogResult],
    caption: &str,
) -> R {
    let area = with_caption(root, caption)?;
    let mut series = Vec::new();
    let (mut tmax, mut ymax) = (1.0f64, 1e-3f64);
    for l in logs {
        for r in &l.stages {
            let spw = r.windows.steps_per_window as f64;
            let pts: Vec<(f64, f64)> = window_l1(r)
                .into_iter()
                .filter(|p| p.1.is_finite())
                .map(|(w, v)| {
                    (
                        (r.k0 - 1) as f64 * r.run.dt + (w as f64 + 1.0) * spw * r.run.dt,
                        v,
                    )
                })
                .collect();
            for p in &pts {
                tmax = tmax.max(p.0);
                ymax = ymax.max(p.1);
            }
            series.push((
                format!("{} {}", r.stage.name().to_uppercase(), l.label),
                stage_color(r.stage),
                pts,
            ));
        }
    }
    let mut chart = ChartBuilder::on(&area)
        .caption(
            "Window convergence: L1 distance of consecutive windows' p(y)",
            ("sans-serif", 22),
        )
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..tmax * 1.02, 0.0..ymax * 1.1)
        .s()?;
    chart
        .configure_mesh()
        .x_desc("end of window t (s)")
        .y_desc("Σ|p_w − p_(w−1)|·Δ (dimensionless)")
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .draw()
        .s()?;
    for (k, (label, col, pts)) in series.into_iter().enumerate() {
        let col = if logs.len() > 1 {
            GRAIN_C[k % GRAIN_C.len()]
        } else {
            col
        };
        line_with_points(&mut chart, &pts, col, label)?;
    }
    legend(&mut chart)
}

/// Histogram of a saltation quantity per stage (pooled over logs), 30 bins
/// from 0 (or the smallest value) to the largest value.
fn saltation_series(
    cs: &[StageCurves<'_>],
    f: &dyn Fn(&crate::analysis::saltation::Saltation) -> f64,
) -> Vec<(String, RGBColor, Bins, Vec<f64>)> {
    // Two passes over the stores (range, then counts): no list of values.
    let (mut lo, mut hi_seen) = (0.0f64, f64::NEG_INFINITY);
    for c in cs {
        c.main.saltations.for_each(|s| {
            let x = f(s);
            if x.is_finite() {
                lo = lo.min(x);
                hi_seen = hi_seen.max(x);
            }
        });
    }
    let lo = lo.floor();
    let hi = hi_seen.max(lo + 1.0);
    let n = 30usize;
    let width = ((hi - lo) / n as f64).max(1e-9);
    let Ok(bins) = Bins::new(lo, lo + n as f64 * width, width) else {
        return Vec::new();
    };
    cs.iter()
        .filter_map(|c| {
            let mut count = vec![0u64; n];
            let mut len = 0usize;
            c.main.saltations.for_each(|s| {
                let x = f(s);
                if x.is_finite() {
                    let i = bins.locate(x).unwrap_or(n - 1).min(n - 1);
                    count[i] += 1;
                    len += 1;
                }
            });
            (len > 0).then_some((c.stage, count, len))
        })
        .map(|(s, count, len)| {
            let dens = count
                .iter()
                .map(|&c| c as f64 / len as f64 / width)
                .collect();
            (
                format!("{} ({} saltations)", s.name().to_uppercase(), len),
                stage_color(s),
                bins,
                dens,
            )
        })
        .collect()
}

/// Where the figures go: the folder, the format and the files written.
struct Sink<'a> {
    dir: &'a Path,
    fmt: PlotFormat,
    written: Vec<PathBuf>,
}

impl Sink<'_> {
    /// The path of figure `name` (noted as written).
    fn path(&mut self, name: &str) -> PathBuf {
        let ext = match self.fmt {
            PlotFormat::Svg => "svg",
            _ => "png",
        };
        let p = self.dir.join(format!("{name}.{ext}"));
        self.written.push(p.clone());
        p
    }
}

/// Default figure size, pixels.
const SIZE: (u32, u32) = (900, 720);

/// Renders every figure into `dir`; returns the files written.
pub fn write_all(
    dir: &Path,
    fmt: PlotFormat,
    logs: &[LogResult],
    pooled: &[Pooled<'_>],
    o: &Options,
) -> Result<Vec<PathBuf>, AnalysisError> {
    if fmt == PlotFormat::None {
        return Ok(Vec::new());
    }
    register();
    let mut sink = Sink {
        dir,
        fmt,
        written: Vec::new(),
    };
    let caption = figure_caption(logs, o);
    let cs = curves(pooled, o);
    if !cs.is_empty() {
        profile_figures(&mut sink, &cs, o, &caption)?;
        saltation_figures(&mut sink, &cs, &caption)?;
    }
    contact_height_figure(&mut sink, &cs, o, &caption)?;
    snapshot_and_trajectory_figures(&mut sink, logs, o, &caption)?;
    flow_figures(&mut sink, logs, &caption)?;
    exchange_figures(&mut sink, logs, &caption)?;
    graded_figures(&mut sink, logs, pooled, o, &caption)?;
    if logs
        .iter()
        .any(|l| l.stages.iter().any(|r| !window_l1(r).is_empty()))
    {
        render!(fmt, &sink.path("window_convergence"), SIZE, |root: &_| {
            convergence_figure(root, logs, &caption)
        })?;
    }
    Ok(sink.written)
}

/// The caption every figure carries: the options, the zero level, the logs
/// and whether any is partial.
fn figure_caption(logs: &[LogResult], o: &Options) -> String {
    let mut zl: Vec<String> = logs
        .iter()
        .map(|l| format!("{}", l.params.zero_level))
        .collect();
    zl.dedup();
    let zl = format!(" (zero level {} d below crests)", zl.join("/"));
    let names: Vec<&str> = logs.iter().map(|l| l.label.as_str()).collect();
    let mut names_s = names.join(", ");
    if names_s.len() > 110 {
        names_s = format!(
            "{} logs: {}, …",
            names.len(),
            names[..2.min(names.len())].join(", ")
        );
    }
    let partial = if logs.iter().any(|l| l.truncation.is_some()) {
        " — PARTIAL (truncated log)"
    } else {
        ""
    };
    let class = match (o.class, logs.iter().find_map(|l| l.stage(Stage::Mpt))) {
        (Some(c), Some(r)) => format!(
            "\n--by class: the grains of class {c} only; d = d_i = {} mm in every height and length",
            r.run.d * 1e3
        ),
        _ => String::new(),
    };
    format!("{}\nlogs: {names_s}{partial}{class}", o.caption(&zl))
}

/// Figs. 10–12: existence probability, mean velocity, normalised velocity.
fn profile_figures(
    sink: &mut Sink<'_>,
    cs: &[StageCurves<'_>],
    o: &Options,
    caption: &str,
) -> Result<(), AnalysisError> {
    let ref_h = o.ref_height;
    let counted = format!("{caption}\nbins with ≥ {MIN_COUNT} samples");
    let norm = |r: &StageResult, i: usize| normalised(r, ref_h)[i];
    let specs = [
        (
            "fig10_existence_probability",
            ProfileSpec {
                title: "Fig. 10: existence probability of particle centres".into(),
                x_desc: "p (1/d)".into(),
                caption: caption.to_string(),
                value: &|r, i| r.profile.p(i),
                spread_of: |s| s.0,
                need_count: false,
            },
        ),
        (
            "fig11_velocity_profile",
            ProfileSpec {
                title: "Fig. 11: mean particle velocity".into(),
                x_desc: "mean u (m/s)".into(),
                caption: counted.clone(),
                value: &|r, i| r.profile.mean_u(i),
                spread_of: |s| s.1,
                need_count: true,
            },
        ),
        (
            "fig12_normalised_profile",
            ProfileSpec {
                title: format!("Fig. 12: mean particle velocity normalised at y/d = {ref_h}"),
                x_desc: format!("u / u(y/d = {ref_h}) (dimensionless)"),
                caption: counted,
                value: &norm,
                spread_of: |s| s.2,
                need_count: true,
            },
        ),
    ];
    for (name, spec) in &specs {
        render!(sink.fmt, &sink.path(name), SIZE, |root: &_| {
            profile_figure(root, spec, cs, o)
        })?;
    }
    Ok(())
}

/// Histograms of saltation lengths and heights.
fn saltation_figures(
    sink: &mut Sink<'_>,
    cs: &[StageCurves<'_>],
    caption: &str,
) -> Result<(), AnalysisError> {
    type Of = dyn Fn(&crate::analysis::saltation::Saltation) -> f64;
    let figures: [(&str, &str, &str, &Of); 2] = [
        (
            "saltation_lengths",
            "Saltation lengths",
            "saltation length (d)",
            &|s| s.length,
        ),
        (
            "saltation_heights",
            "Saltation heights (highest centre − d)",
            "saltation height (d)",
            &|s| s.height,
        ),
    ];
    for (name, title, xd, f) in figures {
        let series = saltation_series(cs, f);
        if series.is_empty() {
            continue;
        }
        render!(sink.fmt, &sink.path(name), SIZE, |root: &_| {
            histogram_figure(
                root,
                title,
                xd,
                "probability density (1/d)",
                caption,
                &series,
            )
        })?;
    }
    Ok(())
}

/// MODEL.md §14: the Fig. 13 analogue of a coupled run and the turbulent
/// fluctuations by height of a turbulent one (each only when the logs have
/// them).
fn flow_figures(
    sink: &mut Sink<'_>,
    logs: &[LogResult],
    caption: &str,
) -> Result<(), AnalysisError> {
    let flow_rows = crate::analysis::flow::flow_rows(logs);
    if !flow_rows.is_empty() {
        render!(
            sink.fmt,
            &sink.path("fig13_flow_profile"),
            SIZE,
            |root: &_| { flow_figure(root, &flow_rows, caption) }
        )?;
    }
    let turb: Vec<(String, crate::analysis::flow::TurbRow)> = logs
        .iter()
        .filter_map(|l| {
            let r = l.stage(Stage::Mpt)?;
            let t = r.turbulence.as_ref()?;
            Some(
                (0..t.bins.n)
                    .map(|i| (l.label.clone(), t.row(i)))
                    .collect::<Vec<_>>(),
            )
        })
        .flatten()
        .filter(|(_, r)| r.count >= MIN_COUNT)
        .collect();
    if !turb.is_empty() {
        let u_star = logs
            .iter()
            .find_map(|l| l.flow_params.map(|p| p.run.u_star));
        render!(
            sink.fmt,
            &sink.path("turbulence_profile"),
            SIZE,
            |root: &_| { turbulence_figure(root, &turb, u_star.unwrap_or(1.0), caption) }
        )?;
    }
    Ok(())
}

/// Particle-collision contact heights of the MPT stage.
fn contact_height_figure(
    sink: &mut Sink<'_>,
    cs: &[StageCurves<'_>],
    o: &Options,
    caption: &str,
) -> Result<(), AnalysisError> {
    let Some(c) = cs.iter().find(|c| c.stage == Stage::Mpt) else {
        return Ok(());
    };
    let ch = &c.main.coll;
    if ch.count == 0 {
        return Ok(());
    }
    let dens: Vec<f64> = (0..ch.height.bins.n)
        .map(|i| ch.height.density(i))
        .collect();
    let series = vec![(
        format!("MPT ({} collisions)", ch.count),
        MPT_C,
        ch.height.bins,
        dens,
    )];
    render!(sink.fmt, &sink.path("contact_heights"), SIZE, |root: &_| {
        histogram_figure(
            root,
            "Particle-collision contact heights (mean of the two centres)",
            o.height_origin.axis_label(),
            "probability density (1/d)",
            caption,
            &series,
        )
    })
}

/// Figs. 8 and 9, from the first log that has MPT snapshots / trajectories.
fn snapshot_and_trajectory_figures(
    sink: &mut Sink<'_>,
    logs: &[LogResult],
    o: &Options,
    caption: &str,
) -> Result<(), AnalysisError> {
    let axis = o.height_origin.axis_label();
    let with = |has: &dyn Fn(&StageResult) -> bool| {
        logs.iter()
            .find_map(|l| l.stage(Stage::Mpt).filter(|r| has(r)).map(|r| (l, r)))
    };
    if let Some((l, r)) = with(&|r| !r.snapshots.is_empty()) {
        let caption = format!("{caption}\nsnapshots from t = {} s", o.snapshot_at);
        let offset = o.height_origin.offset(l.params.zero_level);
        render!(
            sink.fmt,
            &sink.path("fig08_snapshots"),
            snapshot_size(r),
            |root: &_| { snapshots_figure(root, r, &l.label, &caption, offset, axis) }
        )?;
    }
    if let Some((l, r)) = with(&|r| r.trajectories.iter().any(|t| !t.points.is_empty())) {
        let chosen = chosen_trajectories(r, o.trajectory_grains);
        let caption = format!(
            "{caption}\nt = {} s to {} s; the {} grains with the most particle collisions in that span",
            o.snapshot_at,
            o.snapshot_at + o.trajectory_span,
            chosen.len()
        );
        let offset = o.height_origin.offset(l.params.zero_level);
        render!(
            sink.fmt,
            &sink.path("fig09_trajectories"),
            (1200u32, 600u32),
            |root: &_| {
                trajectories_figure(root, &chosen, r.run.d, offset, &l.label, &caption, axis)
            }
        )?;
    }
    Ok(())
}

/// Fig. 13 analogue (MODEL.md §14): `U/u*` against `y/d`, the coupled
/// column's time mean (per log, or pooled with ±1 sd between logs) beside
/// the clear-water log law. (About 80 lines for the same reason as
/// [`trajectories_figure`].)
fn flow_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    rows: &[crate::analysis::flow::FlowRow],
    caption: &str,
) -> R {
    let area = with_caption(
        root,
        &format!("{caption}\ncoupled column (MODEL §12), time mean of U_seen after --skip; heights above the bed-sphere centres"),
    )?;
    let pooled = rows.iter().any(|r| r.log == "pooled");
    let shown: Vec<&crate::analysis::flow::FlowRow> = rows
        .iter()
        .filter(|r| !pooled || r.log == "pooled")
        .filter(|r| r.y_over_d <= 12.0)
        .collect();
    let xmax = shown
        .iter()
        .map(|r| r.u_log_over_u_star.max(r.u_over_u_star))
        .fold(1.0f64, f64::max)
        * 1.05;
    let mut chart = ChartBuilder::on(&area)
        .caption(
            "Fig. 13: fluid velocity, coupled vs clear water",
            ("sans-serif", 22),
        )
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..xmax, 0.0..12.0)
        .s()?;
    chart
        .configure_mesh()
        .x_desc("U / u* (dimensionless)")
        .y_desc("y / d (centre height above bed-sphere centres)")
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .draw()
        .s()?;
    let first = shown.first().map(|r| r.log.clone()).unwrap_or_default();
    let law: Vec<(f64, f64)> = shown
        .iter()
        .filter(|r| r.log == first)
        .map(|r| (r.u_log_over_u_star, r.y_over_d))
        .collect();
    chart
        .draw_series(LineSeries::new(law, BLACK.stroke_width(2)))
        .s()?
        .label("clear-water log law (MODEL §2)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    let mut labels: Vec<&str> = shown.iter().map(|r| r.log.as_str()).collect();
    labels.dedup();
    for (k, label) in labels.iter().enumerate() {
        let col = if pooled {
            MPT_C
        } else {
            GRAIN_C[(k + 1) % GRAIN_C.len()]
        };
        let pts: Vec<&&crate::analysis::flow::FlowRow> =
            shown.iter().filter(|r| r.log == *label).collect();
        if pooled {
            chart
                .draw_series(std::iter::once(Polygon::new(
                    flow_band(&pts),
                    col.mix(0.2).filled(),
                )))
                .s()?;
        }
        let line: Vec<(f64, f64)> = pts.iter().map(|r| (r.u_over_u_star, r.y_over_d)).collect();
        let name = if pooled {
            "coupled, pooled (±1 sd between logs)".to_string()
        } else {
            format!("coupled: {label}")
        };
        chart
            .draw_series(LineSeries::new(line, col.stroke_width(2)))
            .s()?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2)));
    }
    legend(&mut chart)
}

/// The ±1 sd band between logs around a pooled flow profile, in `U/u*`
/// against `y/d`, as a closed polygon.
fn flow_band(pts: &[&&crate::analysis::flow::FlowRow]) -> Vec<(f64, f64)> {
    let at = |r: &crate::analysis::flow::FlowRow, sign: f64| {
        (
            (r.u_mean_m_s + sign * r.u_sd_m_s) / r.u_mean_m_s * r.u_over_u_star,
            r.y_over_d,
        )
    };
    pts.iter()
        .map(|r| at(r, -1.0))
        .chain(pts.iter().rev().map(|r| at(r, 1.0)))
        .filter(|p| p.0.is_finite())
        .collect()
}

/// rms of the logged fluctuations by height against MODEL.md §13's targets.
fn turbulence_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    rows: &[(String, crate::analysis::flow::TurbRow)],
    u_star: f64,
    caption: &str,
) -> R {
    let area = with_caption(
        root,
        &format!("{caption}\nMPT, bins with ≥ {MIN_COUNT} samples; lines: logged rms, dashed: sqrt(mean σ²) of MODEL §13 (above ≈ 5 d the grains carry biased gusts)"),
    )?;
    let ymax = rows.iter().map(|(_, r)| r.bin_hi_d).fold(1.0f64, f64::max);
    let ymin = rows.iter().map(|(_, r)| r.bin_lo_d).fold(ymax, f64::min);
    let mut chart = ChartBuilder::on(&area)
        .caption(
            "Turbulent fluctuations seen by the grains",
            ("sans-serif", 22),
        )
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..3.0, ymin..ymax)
        .s()?;
    chart
        .configure_mesh()
        .x_desc("rms / u* (dimensionless)")
        .y_desc("height (d)")
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .draw()
        .s()?;
    let first = rows[0].0.clone();
    let mine: Vec<&crate::analysis::flow::TurbRow> = rows
        .iter()
        .filter(|(l, _)| *l == first)
        .map(|(_, r)| r)
        .collect();
    let mid = |r: &crate::analysis::flow::TurbRow| 0.5 * (r.bin_lo_d + r.bin_hi_d);
    for (name, col, val, target) in [
        (
            "rms u'",
            SPT_C,
            (|r: &crate::analysis::flow::TurbRow| r.rms_uf)
                as fn(&crate::analysis::flow::TurbRow) -> f64,
            (|r: &crate::analysis::flow::TurbRow| r.target_sigma_u)
                as fn(&crate::analysis::flow::TurbRow) -> f64,
        ),
        ("rms v'", MPT_C, |r| r.rms_vf, |r| r.target_sigma_v),
    ] {
        let pts: Vec<(f64, f64)> = mine.iter().map(|r| (val(r) / u_star, mid(r))).collect();
        line_with_points(&mut chart, &pts, col, format!("{name} ({first})"))?;
        let tgt: Vec<(f64, f64)> = mine.iter().map(|r| (target(r) / u_star, mid(r))).collect();
        chart
            .draw_series(DashedLineSeries::new(tgt, 6, 4, col.stroke_width(1)))
            .s()?
            .label(format!("target σ{}", &name[4..5]))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(1)));
    }
    legend(&mut chart)
}

/// The exchange logs' MPT results with their §16 summaries.
fn exchange_logs(
    logs: &[LogResult],
) -> Vec<(
    &str,
    &StageResult,
    &crate::analysis::exchange::ExchangeResult,
    crate::analysis::exchange::ExchangeSummary,
)> {
    logs.iter()
        .filter_map(|l| {
            let r = l.stage(Stage::Mpt)?;
            let x = r.exchange.as_ref()?;
            let s = crate::analysis::exchange::summary(x, r.run.dt, r.length.as_ref().map(|l| l.0));
            Some((l.label.as_str(), r, x, s))
        })
        .collect()
}

/// MODEL.md §16: `N(t)` and `q(t)` by window, the lives' histograms and
/// `q*` against the three formulas (exchange logs only).
fn exchange_figures(
    sink: &mut Sink<'_>,
    logs: &[LogResult],
    caption: &str,
) -> Result<(), AnalysisError> {
    let ex = exchange_logs(logs);
    if ex.is_empty() {
        return Ok(());
    }
    render!(sink.fmt, &sink.path("exchange_series"), SIZE, |root: &_| {
        exchange_series_figure(root, &ex, caption)
    })?;
    type Of = dyn Fn(&crate::analysis::exchange::Life, f64) -> f64;
    let hists: [(&str, &str, &str, &str, &Of); 2] = [
        (
            "lives_step_lengths",
            "Step lengths Λ of complete lives (entrainment to deposition)",
            "step length Λ (d)",
            "probability density (1/d)",
            &|l, d| l.step_length / d,
        ),
        (
            "lives_residence_times",
            "Residence times T_r of complete lives",
            "residence time T_r (s)",
            "probability density (1/s)",
            &|l, _| l.residence(),
        ),
    ];
    for (name, title, xd, yd, f) in hists {
        let vals: Vec<Vec<f64>> = ex
            .iter()
            .map(|(_, r, x, _)| x.lives.iter().map(|l| f(l, r.run.d)).collect())
            .collect();
        let hi = vals
            .iter()
            .flatten()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        let lo = vals.iter().flatten().copied().fold(0.0f64, f64::min);
        if !hi.is_finite() {
            continue;
        }
        let n = 30usize;
        let width = ((hi - lo) / n as f64).max(1e-9);
        let Ok(bins) = Bins::new(lo, lo + n as f64 * width, width) else {
            continue;
        };
        let series: Vec<(String, RGBColor, Bins, Vec<f64>)> = ex
            .iter()
            .zip(&vals)
            .enumerate()
            .filter(|(_, (_, v))| !v.is_empty())
            .map(|(k, ((label, _, x, s), v))| {
                let mut count = vec![0u64; n];
                for &y in v {
                    count[bins.locate(y).unwrap_or(n - 1).min(n - 1)] += 1;
                }
                let dens = count
                    .iter()
                    .map(|&c| c as f64 / v.len() as f64 / width)
                    .collect();
                (
                    format!(
                        "{label} ({} lives, {} shorter than one saltation)",
                        x.lives.len(),
                        s.lives_short
                    ),
                    GRAIN_C[k % GRAIN_C.len()],
                    bins,
                    dens,
                )
            })
            .collect();
        render!(sink.fmt, &sink.path(name), SIZE, |root: &_| {
            histogram_figure(root, title, xd, yd, caption, &series)
        })?;
    }
    render!(sink.fmt, &sink.path("q_star_formulas"), SIZE, |root: &_| {
        q_star_figure(root, &ex, caption)
    })?;
    Ok(())
}

type ExLog<'a> = (
    &'a str,
    &'a StageResult,
    &'a crate::analysis::exchange::ExchangeResult,
    crate::analysis::exchange::ExchangeSummary,
);

/// Mean `N` (top) and `q` (bottom) per window against the window's end.
fn exchange_series_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    ex: &[ExLog<'_>],
    caption: &str,
) -> R {
    let area = with_caption(root, caption)?;
    let (_, h) = area.dim_in_pixel();
    let (top, bottom) = area.split_vertically(h / 2);
    type Val = dyn Fn(&crate::analysis::exchange::ExWindow, &StageResult) -> f64;
    let panels: [(&DrawingArea<DB, Shift>, &str, &str, &Val); 2] = [
        (
            &top,
            "Moving grains N per window (MODEL.md §16)",
            "mean N",
            &|w, _| w.sum_n as f64 / w.steps as f64,
        ),
        (
            &bottom,
            "Transport rate q per window",
            "mean q (m²/s)",
            &|w, r| {
                let l = r.length.as_ref().map_or(f64::NAN, |l| l.0);
                crate::formulas::transport_rate(r.run.d, w.sum_u / w.steps as f64, l)
            },
        ),
    ];
    for (panel, title, yd, val) in panels {
        let series: Vec<Vec<(f64, f64)>> = ex
            .iter()
            .map(|(_, r, x, _)| {
                let spw = r.windows.steps_per_window;
                x.windows
                    .iter()
                    .filter(|w| w.steps > 0)
                    .map(|w| {
                        let t = ((r.k0 - 1) + w.index * spw + w.steps) as f64 * r.run.dt;
                        (t, val(w, r))
                    })
                    .filter(|p| p.1.is_finite())
                    .collect()
            })
            .collect();
        let tmax = series.iter().flatten().map(|p| p.0).fold(1e-9, f64::max);
        let tmin = series.iter().flatten().map(|p| p.0).fold(tmax, f64::min);
        let ymax = series.iter().flatten().map(|p| p.1).fold(1e-12, f64::max);
        let mut chart = ChartBuilder::on(panel)
            .caption(title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d(tmin.min(0.0)..tmax * 1.02, 0.0..ymax * 1.15)
            .s()?;
        chart
            .configure_mesh()
            .x_desc("end of window t (s)")
            .y_desc(yd)
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 14))
            .draw()
            .s()?;
        for (k, ((label, ..), pts)) in ex.iter().zip(&series).enumerate() {
            line_with_points(
                &mut chart,
                pts,
                GRAIN_C[k % GRAIN_C.len()],
                label.to_string(),
            )?;
        }
        legend(&mut chart)?;
    }
    Ok(())
}

/// `q*(θ)` of MPM, Wong & Parker and FLvB, and each exchange log's
/// measured `q*` at the flow's `θ` (coupled: also at its mean `θ_f`).
fn q_star_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    ex: &[ExLog<'_>],
    caption: &str,
) -> R {
    use crate::formulas::TransportFormula;
    let area = with_caption(root, caption)?;
    let th_max = ex.iter().filter_map(|x| x.3.theta).fold(0.25f64, f64::max) * 1.3;
    let q_max = ex
        .iter()
        .filter_map(|x| x.3.q_star)
        .chain([TransportFormula::MeyerPeterMuller.dimensionless_rate(th_max)])
        .fold(1e-6f64, f64::max)
        * 1.1;
    let mut chart = ChartBuilder::on(&area)
        .caption(
            "Dimensionless transport q* = q/sqrt((s−1)gd³) against bed-load formulas",
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..th_max, 0.0..q_max)
        .s()?;
    chart
        .configure_mesh()
        .x_desc("Shields number θ = u*²/((s−1)gd)")
        .y_desc("q*")
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .draw()
        .s()?;
    let formula_c = [
        RGBColor(0, 0, 0),
        RGBColor(120, 120, 120),
        RGBColor(44, 160, 44),
    ];
    for (f, col) in TransportFormula::ALL.iter().zip(formula_c) {
        let pts: Vec<(f64, f64)> = (0..=200)
            .map(|i| {
                let th = th_max * i as f64 / 200.0;
                (th, f.dimensionless_rate(th))
            })
            .collect();
        chart
            .draw_series(LineSeries::new(pts, col.stroke_width(2)))
            .s()?
            .label(f.name())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2)));
    }
    for (k, (label, _, _, s)) in ex.iter().enumerate() {
        let col = GRAIN_C[(k + 1) % GRAIN_C.len()];
        if let (Some(th), Some(q)) = (s.theta, s.q_star) {
            let ratio = s.formulas.first().and_then(|f| f.ratio);
            let name = format!(
                "{label}: q* {q:.3} at θ {th:.3} ({} × MPM)",
                ratio.map_or("n/a".into(), |r| format!("{r:.2}"))
            );
            chart
                .draw_series([Circle::new((th, q), 6, col.filled())])
                .s()?
                .label(name)
                .legend(move |(x, y)| Circle::new((x + 10, y), 5, col.filled()));
        }
        if let (true, Some(th), Some(q)) = (s.steps_theta_f_coupled > 0, s.theta_f_mean, s.q_star) {
            chart
                .draw_series([TriangleMarker::new((th, q), 7, col.filled())])
                .s()?
                .label(format!("{label}: at the mean θ_f {th:.3} of the column"))
                .legend(move |(x, y)| TriangleMarker::new((x + 10, y), 6, col.filled()));
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(("sans-serif", 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .s()
}

/// The class colours of the viewer (MODEL.md §18's graded runs): the
/// finest blue, then orange, green, red, purple, brown, pink, olive.
const CLASS_C: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
];

/// One graded MPT stage drawn: its label, result and per-class summary.
type GradedOf<'a> = (
    String,
    &'a StageResult,
    crate::analysis::classes::GradedSummary,
);

/// The graded MPT stages to draw: the main one (the pooled stage with
/// several logs, else the single log's) and, with several logs, each log's.
fn graded_stages<'a>(
    logs: &'a [LogResult],
    pooled: &'a [Pooled<'a>],
) -> Option<(GradedOf<'a>, Vec<GradedOf<'a>>)> {
    use crate::analysis::classes::summary;
    let per_log: Vec<GradedOf<'a>> = logs
        .iter()
        .filter_map(|l| {
            let r = l.stage(Stage::Mpt)?;
            Some((l.label.clone(), r, summary(r)?))
        })
        .collect();
    let merged = pooled
        .iter()
        .find(|p| p.stage == Stage::Mpt)
        .filter(|_| per_log.len() > 1)
        .and_then(|p| Some((p, summary(&p.merged)?)));
    match merged {
        Some((p, s)) => {
            let main = (format!("pooled ({} logs)", p.logs.len()), &p.merged, s);
            Some((main, per_log))
        }
        // one log, or logs of different bed rows (not pooled): the first
        // log in front, the others behind it
        None => {
            let mut it = per_log.into_iter();
            let main = it.next()?;
            Some((main, it.collect()))
        }
    }
}

/// MODEL.md §18d's figures of a graded log: `W_i*` against `φ` with
/// Wilcock & Crowe's curve, `p_i/F_i'` against `d_i/d_m'`, and `p(y)` of
/// every class (graded logs only).
fn graded_figures(
    sink: &mut Sink<'_>,
    logs: &[LogResult],
    pooled: &[Pooled<'_>],
    o: &Options,
    caption: &str,
) -> Result<(), AnalysisError> {
    let Some((main, others)) = graded_stages(logs, pooled) else {
        return Ok(());
    };
    render!(sink.fmt, &sink.path("graded_w_star"), SIZE, |root: &_| {
        graded_w_star_figure(root, &main, &others, caption)
    })?;
    render!(sink.fmt, &sink.path("graded_shares"), SIZE, |root: &_| {
        graded_shares_figure(root, &main, &others, caption)
    })?;
    render!(
        sink.fmt,
        &sink.path("graded_existence_probability"),
        SIZE,
        |root: &_| graded_profile_figure(root, &main, o, caption)
    )?;
    Ok(())
}

/// `W_i*` of each class at its `φ` on Wilcock & Crowe's `W*(φ)`, log–log.
fn graded_w_star_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    main: &GradedOf<'_>,
    others: &[GradedOf<'_>],
    caption: &str,
) -> R {
    use crate::analysis::graded::wilcock_crowe_w_star;
    let g = &main.2;
    let area = with_caption(
        root,
        &format!(
            "{caption}\nWilcock & Crowe (2003) at ρu*² on the row's surface: d_sm = d_g' = {:.3} mm, F_s' = {:.3}, τ/τ_rm = {:.3}",
            g.d_g_realised * 1e3,
            g.sand_fraction,
            g.tau_over_tau_rm
        ),
    )?;
    let all = std::iter::once(main).chain(others);
    let phis: Vec<f64> = all
        .clone()
        .flat_map(|m| {
            m.2.classes
                .iter()
                .flat_map(|c| [Some(c.wc_phi), c.wc_phi_coupled])
        })
        .flatten()
        .filter(|p| *p > 0.0 && p.is_finite())
        .collect();
    let (mut lo, mut hi) = (0.5f64, 2.0f64);
    for &p in &phis {
        lo = lo.min(p / 1.5);
        hi = hi.max(p * 1.5);
    }
    let ws: Vec<f64> = all
        .flat_map(|m| {
            m.2.classes
                .iter()
                .flat_map(|c| [Some(c.w_star), Some(c.wc_w_star), c.w_star_coupled])
        })
        .flatten()
        .filter(|w| *w > 0.0 && w.is_finite())
        .collect();
    let w_hi = ws.iter().copied().fold(wilcock_crowe_w_star(hi), f64::max) * 3.0;
    let w_lo = ws
        .iter()
        .copied()
        .fold(wilcock_crowe_w_star(lo).max(1e-6), f64::min)
        / 3.0;
    let mut chart = ChartBuilder::on(&area)
        .caption(
            "Fractional transport W_i* against Wilcock & Crowe (MODEL.md §18d)",
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d((lo..hi).log_scale(), (w_lo..w_hi).log_scale())
        .s()?;
    chart
        .configure_mesh()
        .x_desc("φ = τ/τ_ri (Wilcock & Crowe's reference stress of the class)")
        .y_desc("W_i* = (s−1)g·q_i/(F_i'·u*³)")
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .draw()
        .s()?;
    let curve: Vec<(f64, f64)> = (0..=300)
        .map(|k| {
            let phi = lo * (hi / lo).powf(k as f64 / 300.0);
            (phi, wilcock_crowe_w_star(phi))
        })
        .filter(|p| p.1 >= w_lo)
        .collect();
    chart
        .draw_series(LineSeries::new(curve, BLACK.stroke_width(2)))
        .s()?
        .label("Wilcock & Crowe W*(φ)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    for (_, _, s) in others {
        for c in &s.classes {
            let col = CLASS_C[c.class % CLASS_C.len()];
            if c.w_star > 0.0 {
                chart
                    .draw_series([Circle::new(
                        (c.wc_phi, c.w_star),
                        3,
                        col.mix(0.5).stroke_width(1),
                    )])
                    .s()?;
            }
        }
    }
    for c in &main.2.classes {
        let col = CLASS_C[c.class % CLASS_C.len()];
        let name = format!(
            "{} mm ({}): W* {:.3} at φ {:.2}, {:.2}× Wilcock & Crowe's {:.3}",
            c.diameter_m * 1e3,
            main.0,
            c.w_star,
            c.wc_phi,
            c.w_star_over_wc,
            c.wc_w_star
        );
        if c.w_star > 0.0 {
            chart
                .draw_series([Circle::new((c.wc_phi, c.w_star), 7, col.filled())])
                .s()?
                .label(name)
                .legend(move |(x, y)| Circle::new((x + 10, y), 6, col.filled()));
        }
        if c.wc_w_star > 0.0 {
            chart
                .draw_series([Cross::new((c.wc_phi, c.wc_w_star), 6, col.stroke_width(2))])
                .s()?;
        }
        if let (Some(phi), Some(w)) = (c.wc_phi_coupled, c.w_star_coupled) {
            if w > 0.0 && phi > 0.0 {
                chart
                    .draw_series([TriangleMarker::new((phi, w), 7, col.filled())])
                    .s()?
                    .label(format!(
                        "{} mm at the column's sqrt(τ_w/ρ): W* {w:.3} at φ {phi:.2}",
                        c.diameter_m * 1e3
                    ))
                    .legend(move |(x, y)| TriangleMarker::new((x + 10, y), 6, col.filled()));
            }
        }
    }
    let note = match (others.is_empty(), main.0.starts_with("pooled")) {
        (true, _) => "Wilcock & Crowe's W* at the class's φ",
        (false, true) => "Wilcock & Crowe's W* at the class's φ; small circles: each log",
        (false, false) => "Wilcock & Crowe's W* at the class's φ; small circles: the other logs",
    };
    chart
        .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
        .s()?
        .label(note)
        .legend(|(x, y)| Cross::new((x + 10, y), 5, BLACK.stroke_width(2)));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(("sans-serif", 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .s()
}

/// `p_i/F_i'` against `d_i/d_m'`: the model's, Wilcock & Crowe's, and
/// equal mobility at 1.
fn graded_shares_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    main: &GradedOf<'_>,
    others: &[GradedOf<'_>],
    caption: &str,
) -> R {
    let g = &main.2;
    let emr = |x: Option<f64>| x.map_or("n/a".into(), |v| format!("{v:.3}"));
    let area = with_caption(
        root,
        &format!(
            "{caption}\nequal-mobility ratio (transported mean size / d_m'): model {}, Wilcock & Crowe {}; d_m' = {:.3} mm",
            emr(g.equal_mobility_ratio),
            emr(g.wc_equal_mobility_ratio),
            g.d_m_realised * 1e3
        ),
    )?;
    let pts = |s: &crate::analysis::classes::GradedSummary, wc: bool| -> Vec<(f64, f64)> {
        s.classes
            .iter()
            .map(|c| {
                let y = if wc {
                    c.wc_share_over_fraction
                } else {
                    c.share_over_fraction
                };
                (c.size_ratio, y)
            })
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect()
    };
    let (model, wc) = (pts(g, false), pts(g, true));
    let x_hi = model.iter().chain(&wc).map(|p| p.0).fold(1.0f64, f64::max) * 1.15;
    let y_hi = model
        .iter()
        .chain(&wc)
        .map(|p| p.1)
        .chain(others.iter().flat_map(|o| pts(&o.2, false)).map(|p| p.1))
        .fold(1.2f64, f64::max)
        * 1.15;
    let mut chart = ChartBuilder::on(&area)
        .caption(
            "Transported over bed fractions p_i/F_i' (MODEL.md §18d)",
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..x_hi, 0.0..y_hi)
        .s()?;
    chart
        .configure_mesh()
        .x_desc("d_i/d_m' (class diameter over the row's mean size)")
        .y_desc("p_i/F_i' (share of the transport over the bed fraction)")
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .draw()
        .s()?;
    let grey = RGBColor(120, 120, 120);
    chart
        .draw_series(DashedLineSeries::new(
            vec![(0.0, 1.0), (x_hi, 1.0)],
            8,
            6,
            grey.stroke_width(1),
        ))
        .s()?
        .label("equal mobility (p_i/F_i' = 1)")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], grey.stroke_width(1)));
    for o in others {
        chart
            .draw_series(LineSeries::new(
                pts(&o.2, false),
                MPT_C.mix(0.4).stroke_width(1),
            ))
            .s()?;
    }
    line_with_points(&mut chart, &model, MPT_C, format!("model ({})", main.0))?;
    line_with_points(
        &mut chart,
        &wc,
        RGBColor(0, 0, 0),
        format!(
            "Wilcock & Crowe at the same stress (τ/τ_rm = {:.2})",
            g.tau_over_tau_rm
        ),
    )?;
    for (c, &(x, y)) in g.classes.iter().zip(&model) {
        chart
            .draw_series([Text::new(
                format!("{} mm", c.diameter_m * 1e3),
                (x + 0.015 * x_hi, y + 0.01 * y_hi),
                ("sans-serif", 13)
                    .into_font()
                    .color(&CLASS_C[c.class % CLASS_C.len()]),
            )])
            .s()?;
    }
    legend(&mut chart)
}

/// `p(y)` of every class on one plot, heights in the log's `d` (`d_m`).
fn graded_profile_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    main: &GradedOf<'_>,
    o: &Options,
    caption: &str,
) -> R {
    let (label, r, s) = main;
    let Some(g) = &r.graded else {
        return Ok(());
    };
    let area = with_caption(root, caption)?;
    let Some(bins) = g.profiles.first().map(|p| p.bins) else {
        return Ok(());
    };
    let curves: Vec<Vec<(f64, f64)>> = g
        .profiles
        .iter()
        .map(|p| {
            (0..bins.n)
                .map(|i| (p.p(i), bins.centre(i)))
                .filter(|q| q.0.is_finite())
                .collect()
        })
        .collect();
    let x_hi = curves.iter().flatten().map(|p| p.0).fold(1e-9f64, f64::max) * 1.1;
    let y_hi = curves
        .iter()
        .flatten()
        .filter(|p| p.0 > 0.0)
        .map(|p| p.1 + bins.width)
        .fold(bins.lo + 1.0, f64::max)
        .min(bins.hi());
    let origin = match o.height_origin {
        crate::analysis::HeightOrigin::Centres => "above bed-sphere centres",
        crate::analysis::HeightOrigin::Crest => "above the crests of d_m",
        crate::analysis::HeightOrigin::ZeroLevel => "above the log-law zero level",
    };
    let mut chart = ChartBuilder::on(&area)
        .caption(
            format!("Existence probability p(y) per size class ({label})"),
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..x_hi, bins.lo..y_hi)
        .s()?;
    chart
        .configure_mesh()
        .x_desc("p_i (1/d_m), each class over its own samples")
        .y_desc(format!(
            "y/d_m ({origin}; d_m = {} mm, the log's d)",
            r.run.d * 1e3
        ))
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .draw()
        .s()?;
    for ((c, pts), p) in s.classes.iter().zip(&curves).zip(&g.profiles) {
        let col = CLASS_C[c.class % CLASS_C.len()];
        line_with_points(
            &mut chart,
            pts,
            col,
            format!(
                "{} mm: mean N_i {:.2}, {} samples",
                c.diameter_m * 1e3,
                c.n_mean,
                p.total
            ),
        )?;
    }
    legend(&mut chart)
}
