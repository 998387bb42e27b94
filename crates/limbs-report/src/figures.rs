//! Figure drawing shared by `limbs plot` and `limbs suite`: panels of lines with error bars
//! (scores against a limb count, distributions against assembly size) and stacked areas
//! (the morphology distribution over training), each written as PNG and SVG.

use std::path::Path;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::{io_err, plot_err, ReportError};

/// One line of a [`LinePanel`]: `(x, y, error half-width)` points, joined in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Line colour.
    pub color: RGBColor,
    /// Whether the line is dashed (reference lines).
    pub dashed: bool,
    /// Points; the error bar is drawn where the half-width is positive.
    pub points: Vec<(f64, f64, f64)>,
}

/// One panel of lines.
#[derive(Debug, Clone, PartialEq)]
pub struct LinePanel {
    /// Panel caption.
    pub title: String,
    /// X-axis label.
    pub x_desc: String,
    /// Y-axis label.
    pub y_desc: String,
    /// The lines.
    pub series: Vec<Series>,
}

/// One panel of stacked areas: at each x, the fractions of a whole by category (they sum to
/// at most 1), drawn bottom-up in category order.
#[derive(Debug, Clone, PartialEq)]
pub struct StackedPanel {
    /// Panel caption.
    pub title: String,
    /// X-axis label.
    pub x_desc: String,
    /// Category names, bottom first.
    pub categories: Vec<String>,
    /// `(x, fraction per category)`, by ascending x.
    pub rows: Vec<(f64, Vec<f64>)>,
}

static FONT: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");

/// Registers the bundled DejaVu Sans as the `sans-serif` font (idempotent).
pub fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// The largest axis bound a figure draws: beyond it a value is no score, step count or
/// fraction of this project but a damaged log, and plotters' tick search would not end
/// on an infinite axis.
pub const MAX_AXIS_BOUND: f64 = 1e15;

/// An error unless `x` and `y` are finite ranges within ±[`MAX_AXIS_BOUND`] with `end >
/// start`.
pub(crate) fn check_axes(
    caption: &str,
    x: &std::ops::Range<f64>,
    y: &std::ops::Range<f64>,
) -> Result<(), ReportError> {
    for (name, r) in [("x", x), ("y", y)] {
        let within = |v: f64| v.is_finite() && v.abs() <= MAX_AXIS_BOUND;
        if !(within(r.start) && within(r.end) && r.end > r.start) {
            return Err(ReportError::Plot(format!(
                "`{caption}`: the {name} axis would run from {:e} to {:e}; a figure's values must be finite and within ±{MAX_AXIS_BOUND:e} (is a log damaged?)",
                r.start, r.end
            )));
        }
    }
    Ok(())
}

/// A chart with the project's layout (caption, margins, label areas) on `area`; axes that
/// are not finite ranges within ±[`MAX_AXIS_BOUND`] are an error ([`check_axes`]).
pub(crate) fn chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    caption_size: u32,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
) -> Result<Chart<'a, DB>, ReportError>
where
    DB::ErrorType: 'static,
{
    check_axes(caption, &x, &y)?;
    ChartBuilder::on(area)
        .caption(caption, ("sans-serif", caption_size))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(x, y)
        .map_err(plot_err)
}

/// An env-step axis label in millions, with as many decimals as an axis ending at `x_max`
/// env steps needs to tell its ticks apart (`0.25M` below 2M, `0.5M` up to 10M, `12M` above).
pub(crate) fn env_steps_label(x: f64, x_max: f64) -> String {
    let decimals = if x_max < 2e6 {
        2
    } else if x_max <= 1e7 {
        1
    } else {
        0
    };
    format!("{:.*}M", decimals, x / 1e6)
}

/// A chart of [`chart`]: f64 axes.
pub(crate) type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draws the series labels of `chart` in a boxed legend at `position` (`opacity` of its
/// white background).
pub(crate) fn legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    position: SeriesLabelPosition,
    opacity: f64,
) -> Result<(), ReportError>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(opacity))
        .border_style(BLACK)
        .position(position)
        .draw()
        .map_err(plot_err)
}

/// Colour of a method, stable across figures.
pub fn method_color(method: &str) -> RGBColor {
    // By name, so that a folder that is no method still gets a colour (grey).
    match method.parse::<limbs_policy::Method>() {
        Ok(m) => {
            let [r, g, b] = m.spec().colour;
            RGBColor(r, g, b)
        }
        Err(_) => RGBColor(90, 90, 90),
    }
}

/// Colour of category `k` of `n`: evenly spaced along the viridis colour map (dark blue
/// for small assemblies to yellow for large ones), which stays distinct in print and for
/// colour-blind readers.
pub fn ramp_color(k: usize, n: usize) -> RGBColor {
    const VIRIDIS: [(f64, f64, f64); 9] = [
        (68.0, 1.0, 84.0),
        (71.0, 44.0, 122.0),
        (59.0, 81.0, 139.0),
        (44.0, 113.0, 142.0),
        (33.0, 144.0, 141.0),
        (39.0, 173.0, 129.0),
        (92.0, 200.0, 99.0),
        (170.0, 220.0, 50.0),
        (253.0, 231.0, 37.0),
    ];
    let t = if n <= 1 {
        0.0
    } else {
        k as f64 / (n - 1) as f64
    } * (VIRIDIS.len() - 1) as f64;
    let i = (t.floor() as usize).min(VIRIDIS.len() - 2);
    let f = t - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let lerp = |x: f64, y: f64| (x + (y - x) * f).round() as u8;
    RGBColor(lerp(a.0, b.0), lerp(a.1, b.1), lerp(a.2, b.2))
}

/// Writes `<stem>.png` and `<stem>.svg` with `panels` side by side (`panel_size` pixels each).
pub fn write_line_panels(
    stem: &Path,
    panels: &[LinePanel],
    panel_size: (u32, u32),
) -> Result<(), ReportError> {
    write_figure(stem, panels, panel_size)
}

/// Writes `<stem>.png` and `<stem>.svg` with `panels` side by side (`panel_size` pixels each).
pub fn write_stacked_panels(
    stem: &Path,
    panels: &[StackedPanel],
    panel_size: (u32, u32),
) -> Result<(), ReportError> {
    write_figure(stem, panels, panel_size)
}

/// One panel that can be drawn on any plotters backend.
pub(crate) trait Panel {
    fn draw_on<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), ReportError>
    where
        DB::ErrorType: 'static;
}

/// Writes `<stem>.png` and `<stem>.svg` with `panels` side by side (`(w, h)` pixels each),
/// on a white background, creating `stem`'s folder.
pub(crate) fn write_figure<P: Panel>(
    stem: &Path,
    panels: &[P],
    (w, h): (u32, u32),
) -> Result<(), ReportError> {
    if let Some(dir) = stem.parent() {
        std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    }
    crate::figures::register_font();
    let size = (w * panels.len().max(1) as u32, h);
    let png = stem.with_extension("png");
    draw_row(BitMapBackend::new(&png, size).into_drawing_area(), panels)?;
    let svg = stem.with_extension("svg");
    draw_row(SVGBackend::new(&svg, size).into_drawing_area(), panels)
}

/// Fills `root` white and draws `panels` side by side.
fn draw_row<DB: DrawingBackend, P: Panel>(
    root: DrawingArea<DB, Shift>,
    panels: &[P],
) -> Result<(), ReportError>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(plot_err)?;
    let areas = root.split_evenly((1, panels.len().max(1)));
    for (area, p) in areas.iter().zip(panels) {
        p.draw_on(area)?;
    }
    root.present().map_err(plot_err)?;
    Ok(())
}

impl Panel for LinePanel {
    fn draw_on<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), ReportError>
    where
        DB::ErrorType: 'static,
    {
        let p = self;
        let pts = || p.series.iter().flat_map(|s| s.points.iter());
        let x_min = pts().map(|q| q.0).fold(f64::INFINITY, f64::min);
        let x_max = pts().map(|q| q.0).fold(f64::NEG_INFINITY, f64::max);
        let (x_min, x_max) = if x_min.is_finite() {
            (x_min - 0.5, x_max + 0.5)
        } else {
            (0.0, 1.0)
        };
        let y_max = pts().map(|q| q.1 + q.2).fold(0.1f64, f64::max) * 1.1;
        let y_min = pts().map(|q| q.1 - q.2).fold(0.0f64, f64::min);
        let mut chart = chart(area, &p.title, 20, x_min..x_max, y_min..y_max)?;
        let whole = |x: &f64| (x - x.round()).abs() < 1e-9;
        chart
            .configure_mesh()
            .x_desc(p.x_desc.as_str())
            .y_desc(p.y_desc.as_str())
            .x_labels(((x_max - x_min).round() as usize + 1).clamp(2, 16))
            .x_label_formatter(&|x| {
                if whole(x) {
                    format!("{x:.0}")
                } else {
                    String::new()
                }
            })
            .draw()
            .map_err(plot_err)?;
        for s in &p.series {
            let color = s.color;
            let line: Vec<(f64, f64)> = s.points.iter().map(|q| (q.0, q.1)).collect();
            let anno = if s.dashed {
                chart
                    .draw_series(DashedLineSeries::new(line, 6, 4, color.stroke_width(2)))
                    .map_err(plot_err)?
            } else {
                chart
                    .draw_series(LineSeries::new(line, color.stroke_width(2)))
                    .map_err(plot_err)?
            };
            anno.label(s.label.as_str()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
            if !s.dashed {
                chart
                    .draw_series(
                        s.points
                            .iter()
                            .map(|q| Circle::new((q.0, q.1), 3, color.filled())),
                    )
                    .map_err(plot_err)?;
                chart
                    .draw_series(
                        s.points.iter().filter(|q| q.2 > 0.0).map(|q| {
                            ErrorBar::new_vertical(q.0, q.1 - q.2, q.1, q.1 + q.2, color, 6)
                        }),
                    )
                    .map_err(plot_err)?;
            }
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight, 0.85)?;
        Ok(())
    }
}

impl Panel for StackedPanel {
    fn draw_on<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), ReportError>
    where
        DB::ErrorType: 'static,
    {
        let p = self;
        let x_max = p.rows.iter().map(|r| r.0).fold(1.0f64, f64::max);
        let x_min = p.rows.iter().map(|r| r.0).fold(x_max - 1.0, f64::min);
        let mut chart = chart(area, &p.title, 20, x_min..x_max, 0.0..1.0)?;
        chart
            .configure_mesh()
            .x_desc(p.x_desc.as_str())
            .y_desc("fraction of limbs")
            .x_label_formatter(&|x| env_steps_label(*x, x_max))
            .draw()
            .map_err(plot_err)?;
        let n = p.categories.len();
        let mut below = vec![0.0; p.rows.len()];
        for (k, name) in p.categories.iter().enumerate() {
            let above: Vec<f64> = p
                .rows
                .iter()
                .zip(&below)
                .map(|(r, b)| b + r.1.get(k).copied().unwrap_or(0.0))
                .collect();
            let outline: Vec<(f64, f64)> = p
                .rows
                .iter()
                .zip(&above)
                .map(|(r, &a)| (r.0, a))
                .chain(p.rows.iter().zip(&below).rev().map(|(r, &b)| (r.0, b)))
                .collect();
            let color = ramp_color(k, n);
            chart
                .draw_series(std::iter::once(Polygon::new(outline, color.filled())))
                .map_err(plot_err)?
                .label(name.as_str())
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 14, y + 5)], color.filled())
                });
            below = above;
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight, 0.85)?;
        Ok(())
    }
}
