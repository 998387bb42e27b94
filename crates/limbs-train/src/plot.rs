//! `curves.png` (and `.svg`): training score against env steps, from the metrics logs.

use std::path::Path;

use plotters::prelude::*;

use crate::metrics::{EvalRow, UpdateRow};
use crate::TrainError;

static FONT: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");

/// Registers the bundled DejaVu Sans as the `sans-serif` font (idempotent).
pub fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

fn plot_err(e: impl std::fmt::Display) -> TrainError {
    TrainError::Io {
        path: "curves".into(),
        message: e.to_string(),
    }
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    updates: &[UpdateRow],
    evals: &[EvalRow],
) -> Result<(), TrainError>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(plot_err)?;
    let train: Vec<(f64, f64)> = updates
        .iter()
        .filter_map(|r| {
            r.episodic_normalized_score
                .map(|s| (r.global_step as f64, s))
        })
        .collect();
    let eval: Vec<(f64, f64, f64)> = evals
        .iter()
        .map(|r| (r.global_step as f64, r.normalized_mean, r.normalized_std))
        .collect();
    let x_max = updates
        .last()
        .map(|r| r.global_step as f64)
        .unwrap_or(1.0)
        .max(1.0);
    let y_max = train
        .iter()
        .map(|p| p.1)
        .chain(eval.iter().map(|p| p.1 + p.2))
        .fold(0.1f64, f64::max)
        * 1.1;
    let y_min = train
        .iter()
        .map(|p| p.1)
        .chain(eval.iter().map(|p| p.1 - p.2))
        .fold(0.0f64, f64::min);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..x_max, y_min..y_max)
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .x_desc("env steps")
        .y_desc("score (limb lengths)")
        .draw()
        .map_err(plot_err)?;
    chart
        .draw_series(LineSeries::new(train.iter().copied(), BLUE.stroke_width(2)))
        .map_err(plot_err)?
        .label("training episodes")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
    if !eval.is_empty() {
        let band: Vec<(f64, f64)> = eval
            .iter()
            .map(|p| (p.0, p.1 + p.2))
            .chain(eval.iter().rev().map(|p| (p.0, p.1 - p.2)))
            .collect();
        chart
            .draw_series(std::iter::once(Polygon::new(band, RED.mix(0.15))))
            .map_err(plot_err)?;
        chart
            .draw_series(LineSeries::new(
                eval.iter().map(|p| (p.0, p.1)),
                RED.stroke_width(2),
            ))
            .map_err(plot_err)?
            .label("evaluation (mean ± std)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(plot_err)?;
    root.present().map_err(plot_err)?;
    Ok(())
}

/// Writes `<dir>/curves.png` and `<dir>/curves.svg`.
pub fn curves(
    dir: &Path,
    title: &str,
    updates: &[UpdateRow],
    evals: &[EvalRow],
) -> Result<(), TrainError> {
    register_font();
    let png = dir.join("curves.png");
    draw(
        BitMapBackend::new(&png, (900, 540)).into_drawing_area(),
        title,
        updates,
        evals,
    )?;
    let svg = dir.join("curves.svg");
    draw(
        SVGBackend::new(&svg, (900, 540)).into_drawing_area(),
        title,
        updates,
        evals,
    )?;
    Ok(())
}
