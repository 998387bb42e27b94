//! Training curves of many runs side by side: the models tree
//! `<root>/<task>/<method>/seed<k>/eval.jsonl` → one panel per task, one line per method
//! (mean over seeds of the periodic evaluation's normalised score, shaded band: ± the
//! standard deviation over seeds, or over evaluation episodes when there is one seed).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use limbs_train::metrics::{read_eval_log, EvalRow};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::figures::{chart, env_steps_label, legend, method_color, write_figure, Panel};
use crate::{io_err, plot_err, ReportError};

/// The evaluation log of one run.
#[derive(Debug, Clone)]
pub struct RunCurve {
    /// Task folder name (`standup`, `standup-wind`, `locomotion`).
    pub task: String,
    /// Method folder name (`dgn`, `monolithic-dynamic`, ...).
    pub method: String,
    /// Seed folder name (`seed0`, ...).
    pub seed: String,
    /// The run's periodic evaluations.
    pub evals: Vec<EvalRow>,
}

/// One method's curve on one task: steps, mean and band half-width (limb lengths).
#[derive(Debug, Clone, PartialEq)]
pub struct MethodCurve {
    /// Method name.
    pub method: String,
    /// Number of seeds behind the curve.
    pub seeds: usize,
    /// `(env steps, mean normalised score, band half-width)`, at steps every seed evaluated.
    pub points: Vec<(usize, f64, f64)>,
}

/// The training tasks, as folder names of a models tree (other folders, such as the
/// appendix's `limb-count/`, are not training curves of a task).
pub const TRAINING_TASKS: [&str; 3] = ["standup", "standup-wind", "locomotion"];

/// Sorted sub-folders of `p`.
pub fn sub_dirs(p: &Path) -> Result<Vec<PathBuf>, ReportError> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(p)
        .map_err(|e| io_err(p, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    v.sort();
    Ok(v)
}

/// The last component of `p`, as text.
pub fn dir_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// Finds every `<root>/<task>/<method>/<seed>/eval.jsonl` of the [`TRAINING_TASKS`],
/// sorted by path.
pub fn discover(root: &Path) -> Result<Vec<RunCurve>, ReportError> {
    let mut runs = Vec::new();
    for task in sub_dirs(root)? {
        if !TRAINING_TASKS.contains(&dir_name(&task).as_str()) {
            continue;
        }
        for method in sub_dirs(&task)? {
            for seed in sub_dirs(&method)? {
                let log = seed.join("eval.jsonl");
                if log.exists() {
                    runs.push(RunCurve {
                        task: dir_name(&task),
                        method: dir_name(&method),
                        seed: dir_name(&seed),
                        evals: read_eval_log(&log)?,
                    });
                }
            }
        }
    }
    Ok(runs)
}

/// Groups runs by task, then method, averaging over seeds at the steps all seeds share.
pub fn method_curves(runs: &[RunCurve]) -> BTreeMap<String, Vec<MethodCurve>> {
    let mut by: BTreeMap<(String, String), Vec<&RunCurve>> = BTreeMap::new();
    for r in runs {
        by.entry((r.task.clone(), r.method.clone()))
            .or_default()
            .push(r);
    }
    let mut out: BTreeMap<String, Vec<MethodCurve>> = BTreeMap::new();
    for ((task, method), seeds) in by {
        let mut at: BTreeMap<usize, Vec<&EvalRow>> = BTreeMap::new();
        for s in &seeds {
            for e in &s.evals {
                at.entry(e.global_step).or_default().push(e);
            }
        }
        let points = at
            .into_iter()
            .filter(|(_, rows)| rows.len() == seeds.len())
            .map(|(step, rows)| {
                let k = rows.len() as f64;
                let mean = rows.iter().map(|r| r.normalized_mean).sum::<f64>() / k;
                let band = if rows.len() == 1 {
                    rows[0].normalized_std
                } else {
                    (rows
                        .iter()
                        .map(|r| (r.normalized_mean - mean).powi(2))
                        .sum::<f64>()
                        / k)
                        .sqrt()
                };
                (step, mean, band)
            })
            .collect();
        out.entry(task).or_default().push(MethodCurve {
            method,
            seeds: seeds.len(),
            points,
        });
    }
    out
}

/// One task's panel of the training-curve figure.
struct TaskPanel<'a> {
    task: &'a str,
    curves: &'a [MethodCurve],
}

impl Panel for TaskPanel<'_> {
    fn draw_on<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), ReportError>
    where
        DB::ErrorType: 'static,
    {
        let (task, curves) = (self.task, self.curves);
        let x_max = curves
            .iter()
            .flat_map(|c| c.points.iter().map(|p| p.0))
            .max()
            .unwrap_or(1)
            .max(1) as f64;
        let y_max = curves
            .iter()
            .flat_map(|c| c.points.iter().map(|p| p.1 + p.2))
            .fold(0.5f64, f64::max)
            * 1.1;
        // Below zero only when a curve goes there (a locomotion policy that walks backwards).
        let y_min = curves
            .iter()
            .flat_map(|c| c.points.iter().map(|p| p.1 - p.2))
            .fold(0.0f64, f64::min)
            * 1.1;
        let mut chart = chart(area, task, 22, 0.0..x_max, y_min..y_max)?;
        chart
            .configure_mesh()
            .x_desc("env steps")
            .y_desc("evaluation score (limb lengths)")
            .x_label_formatter(&|x| env_steps_label(*x, x_max))
            .draw()
            .map_err(plot_err)?;
        for c in curves {
            let color = method_color(&c.method);
            let band: Vec<(f64, f64)> = c
                .points
                .iter()
                .map(|p| (p.0 as f64, p.1 + p.2))
                .chain(
                    c.points
                        .iter()
                        .rev()
                        .map(|p| (p.0 as f64, (p.1 - p.2).max(y_min))),
                )
                .collect();
            chart
                .draw_series(std::iter::once(Polygon::new(band, color.mix(0.15))))
                .map_err(plot_err)?;
            chart
                .draw_series(LineSeries::new(
                    c.points.iter().map(|p| (p.0 as f64, p.1)),
                    color.stroke_width(2),
                ))
                .map_err(plot_err)?
                .label(format!(
                    "{} ({} seed{})",
                    c.method,
                    c.seeds,
                    if c.seeds == 1 { "" } else { "s" }
                ))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        legend(&mut chart, SeriesLabelPosition::LowerRight, 0.85)?;
        Ok(())
    }
}

/// The method of the appendix's variant of Figure 4 (DGN on the fixed chain), left out of
/// the main figure as in the paper.
pub const APPENDIX_ONLY_METHOD: &str = limbs_policy::Method::DgnStatic.name();

/// What [`training_curves`] drew.
#[derive(Debug, Clone)]
pub struct TrainingCurves {
    /// Every method's curve (all methods, [`APPENDIX_ONLY_METHOD`] included), by task.
    pub tasks: BTreeMap<String, Vec<MethodCurve>>,
    /// The stems of the figures written under `out`, each as `.png` and `.svg`:
    /// `training-curves`, then `training-curves-static` where a static-body run exists.
    pub figures: Vec<&'static str>,
}

/// Draws `tasks` as `<out>/<stem>.png` and `<out>/<stem>.svg`, one panel per task.
fn write_tasks_figure(
    out: &Path,
    stem: &str,
    tasks: &BTreeMap<String, Vec<MethodCurve>>,
) -> Result<(), ReportError> {
    let panels: Vec<TaskPanel> = tasks
        .iter()
        .map(|(task, curves)| TaskPanel { task, curves })
        .collect();
    write_figure(&out.join(stem), &panels, (620, 480))
}

/// Writes, for the runs under `root`: `<out>/training-curves.{png,svg}` (the paper's
/// Figure 4: every method but [`APPENDIX_ONLY_METHOD`]), `<out>/training-curves-static.{png,svg}`
/// (its appendix variant: every method, on the tasks that have an [`APPENDIX_ONLY_METHOD`]
/// run; not written when none has) and `<out>/training-curves.csv` (every curve). Returns
/// every curve, by task, and the stems of the figures it wrote.
pub fn training_curves(root: &Path, out: &Path) -> Result<TrainingCurves, ReportError> {
    let runs = discover(root)?;
    if runs.is_empty() {
        return Err(ReportError::Models {
            root: root.display().to_string(),
            message: "no <task>/<method>/<seed>/eval.jsonl under it".into(),
        });
    }
    let tasks = method_curves(&runs);
    std::fs::create_dir_all(out).map_err(|e| io_err(out, e))?;
    let main: BTreeMap<String, Vec<MethodCurve>> = tasks
        .iter()
        .map(|(task, curves)| {
            let kept = curves.iter().filter(|c| c.method != APPENDIX_ONLY_METHOD);
            (task.clone(), kept.cloned().collect())
        })
        .collect();
    write_tasks_figure(out, "training-curves", &main)?;
    let mut figures = vec!["training-curves"];
    let with_static: BTreeMap<String, Vec<MethodCurve>> = tasks
        .iter()
        .filter(|(_, curves)| curves.iter().any(|c| c.method == APPENDIX_ONLY_METHOD))
        .map(|(task, curves)| (task.clone(), curves.clone()))
        .collect();
    if !with_static.is_empty() {
        write_tasks_figure(out, "training-curves-static", &with_static)?;
        figures.push("training-curves-static");
    }
    let mut csv = String::from("task,method,seeds,global_step,normalized_mean,band\n");
    for (task, curves) in &tasks {
        for c in curves {
            for p in &c.points {
                csv.push_str(&format!(
                    "{task},{},{},{},{},{}\n",
                    c.method, c.seeds, p.0, p.1, p.2
                ));
            }
        }
    }
    let path = out.join("training-curves.csv");
    limbs_sim::files::write_bytes_atomic(&path, csv.as_bytes()).map_err(|e| io_err(&path, e))?;
    Ok(TrainingCurves { tasks, figures })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(step: usize, mean: f64, std: f64) -> EvalRow {
        EvalRow {
            global_step: step,
            normalized_mean: mean,
            normalized_std: std,
            ..Default::default()
        }
    }

    #[test]
    fn seeds_are_averaged_at_shared_steps() {
        let run = |seed: &str, evals| RunCurve {
            task: "standup".into(),
            method: "dgn".into(),
            seed: seed.into(),
            evals,
        };
        let runs = vec![
            run("seed0", vec![row(100, 1.0, 0.1), row(200, 2.0, 0.1)]),
            run("seed1", vec![row(100, 3.0, 0.1)]),
        ];
        let t = method_curves(&runs);
        let c = &t["standup"][0];
        assert_eq!(c.seeds, 2);
        assert_eq!(c.points, vec![(100, 2.0, 1.0)]); // step 200 lacks seed1
        let single = method_curves(&runs[..1]);
        assert_eq!(single["standup"][0].points[1], (200, 2.0, 0.1));
    }

    #[test]
    fn the_static_body_variant_is_drawn_only_beside_a_dgn_static_run() {
        let root = std::env::temp_dir().join(format!("limbs-compare-{}", std::process::id()));
        let write_run = |task: &str, method: &str, score: f64| {
            let dir = root.join("models").join(task).join(method).join("seed0");
            std::fs::create_dir_all(&dir).unwrap();
            let mut log = limbs_train::metrics::Log::open(&dir, "eval").unwrap();
            for step in [100, 200] {
                log.write(&row(step, score, 0.1)).unwrap();
            }
        };
        write_run("standup", "dgn", 2.0);
        write_run("locomotion", "monolithic-dynamic", -1.0);
        let out = root.join("out");
        let drawn = training_curves(&root.join("models"), &out).unwrap();
        assert_eq!(drawn.figures, ["training-curves"]);
        assert!(out.join("training-curves.png").exists());
        assert!(!out.join("training-curves-static.png").exists());
        write_run("standup", APPENDIX_ONLY_METHOD, 1.5);
        let drawn = training_curves(&root.join("models"), &out).unwrap();
        assert_eq!(drawn.figures, ["training-curves", "training-curves-static"]);
        let tasks = drawn.tasks;
        assert!(out.join("training-curves-static.png").exists());
        assert!(out.join("training-curves-static.svg").exists());
        assert_eq!(tasks["standup"].len(), 2);
        let csv = std::fs::read_to_string(out.join("training-curves.csv")).unwrap();
        assert!(csv.contains("standup,dgn-static,1,200,1.5,"), "{csv}");
        assert!(
            csv.contains("locomotion,monolithic-dynamic,1,100,-1,"),
            "{csv}"
        );
        // The main figure leaves the static-body DGN out: its SVG names no such curve.
        let main = std::fs::read_to_string(out.join("training-curves.svg")).unwrap();
        let variant = std::fs::read_to_string(out.join("training-curves-static.svg")).unwrap();
        assert!(!main.contains(APPENDIX_ONLY_METHOD) && variant.contains(APPENDIX_ONLY_METHOD));
        std::fs::remove_dir_all(&root).unwrap();
    }
}
