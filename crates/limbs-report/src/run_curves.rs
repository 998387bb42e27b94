//! `curves.png` (and `.svg`): training score against env steps, from the metrics logs.

use std::path::Path;

use limbs_train::metrics::{read_eval_log, read_update_log, EvalRow, UpdateRow};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::figures::{chart, legend, write_figure, Panel};
use crate::{plot_err, ReportError};

/// The one panel of a run's curves.
struct RunPanel<'a> {
    title: &'a str,
    updates: &'a [UpdateRow],
    evals: &'a [EvalRow],
}

impl Panel for RunPanel<'_> {
    fn draw_on<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), ReportError>
    where
        DB::ErrorType: 'static,
    {
        draw(area, self.title, self.updates, self.evals)
    }
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    updates: &[UpdateRow],
    evals: &[EvalRow],
) -> Result<(), ReportError>
where
    DB::ErrorType: 'static,
{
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
        .iter()
        .map(|r| r.global_step)
        .chain(evals.iter().map(|r| r.global_step))
        .max()
        .unwrap_or(1)
        .max(1) as f64;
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
    let mut chart = chart(root, title, 22, 0.0..x_max, y_min..y_max)?;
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
    legend(&mut chart, SeriesLabelPosition::UpperLeft, 0.8)?;
    Ok(())
}

/// Writes `<dir>/curves.png` and `<dir>/curves.svg` from the rows given.
pub fn curves(
    dir: &Path,
    title: &str,
    updates: &[UpdateRow],
    evals: &[EvalRow],
) -> Result<(), ReportError> {
    let panel = RunPanel {
        title,
        updates,
        evals,
    };
    write_figure(&dir.join("curves"), &[panel], (900, 540))
}

/// Draws a run folder's `curves.{png,svg}` from its `metrics.jsonl` and `eval.jsonl`,
/// titled `title`.
pub fn run_folder_curves(dir: &Path, title: &str) -> Result<(), ReportError> {
    let updates: Vec<UpdateRow> = read_update_log(&dir.join("metrics.jsonl"))?;
    let evals: Vec<EvalRow> = read_eval_log(&dir.join("eval.jsonl"))?;
    curves(dir, title, &updates, &evals)
}
