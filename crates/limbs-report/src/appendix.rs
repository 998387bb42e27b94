//! The figures `limbs plot` draws beside the training curves, from a models tree:
//!
//! * `assembly-sizes-training`: the morphology distribution over training (the paper's
//!   "morphological curriculum", which it only describes): for every dynamic-body method
//!   with logged distributions, the fraction of limbs in assemblies of each size against env
//!   steps (per-update snapshots pooled over seeds and averaged in [`TRAINING_BINS`] bins).
//! * `limb-count`: the appendix's "monolithic policy, static morphology vs number of limbs":
//!   the training score of `monolithic-fixed` runs on chains of 1 to 6 limbs, read from
//!   `<root>/limb-count/<task>/limbs<k>/` and, for 6 limbs, from the task's own
//!   `monolithic-fixed` seeds, all at the same env-step budget.

use std::collections::BTreeMap;
use std::path::Path;

use crate::figures::method_color;
use crate::figures::{write_line_panels, write_stacked_panels, LinePanel, Series, StackedPanel};
use crate::training_curves::{dir_name, sub_dirs, TRAINING_TASKS};
use limbs_policy::{Body, Method};
use limbs_train::metrics::{read_eval_log, read_update_log, EvalRow, UpdateRow};

use crate::{io_err, ReportError};

/// Bins along the env-step axis of the training distribution figure.
pub const TRAINING_BINS: usize = 60;

/// Names of the methods whose bodies form during the episode, in table order.
pub fn dynamic_methods() -> impl Iterator<Item = &'static str> {
    Method::ALL
        .into_iter()
        .filter(|m| m.body() == Body::Dynamic)
        .map(Method::name)
}

/// Writes `<out>/assembly-sizes-training.{png,svg,csv}` when any run logged the
/// distribution; returns the panels drawn.
pub fn assembly_sizes_over_training(
    root: &Path,
    out: &Path,
) -> Result<Vec<StackedPanel>, ReportError> {
    let mut panels = Vec::new();
    let mut csv = String::from("task,method,seeds,global_step,size,fraction\n");
    for task in TRAINING_TASKS {
        for method in dynamic_methods() {
            let dir = root.join(task).join(method);
            if !dir.is_dir() {
                continue;
            }
            let mut rows: Vec<UpdateRow> = Vec::new();
            let mut seeds = 0;
            for seed in sub_dirs(&dir)? {
                let log = seed.join("metrics.jsonl");
                if !log.exists() {
                    continue;
                }
                let logged: Vec<UpdateRow> = read_update_log(&log)?
                    .into_iter()
                    .filter(|r| !r.limbs_by_assembly_size.is_empty())
                    .collect();
                seeds += !logged.is_empty() as usize;
                rows.extend(logged);
            }
            if rows.is_empty() {
                continue;
            }
            let binned = bin_distribution(&rows, TRAINING_BINS);
            let sizes = binned.first().map(|b| b.1.len()).unwrap_or(0);
            for (step, fr) in &binned {
                for (k, f) in fr.iter().enumerate() {
                    csv.push_str(&format!("{task},{method},{seeds},{step},{},{f}\n", k + 1));
                }
            }
            panels.push(StackedPanel {
                title: format!("{task} / {method} ({seeds} seed{})", plural(seeds)),
                x_desc: "env steps".into(),
                categories: (1..=sizes)
                    .map(|k| format!("{k} limb{}", plural(k)))
                    .collect(),
                rows: binned,
            });
        }
    }
    if !panels.is_empty() {
        write_stacked_panels(&out.join("assembly-sizes-training"), &panels, (560, 420))?;
        let path = out.join("assembly-sizes-training.csv");
        limbs_sim::files::write_bytes_atomic(&path, csv.as_bytes())
            .map_err(|e| io_err(&path, e))?;
    }
    Ok(panels)
}

/// `"s"` unless `k` is 1 (for labels such as "2 seeds").
pub fn plural(k: usize) -> &'static str {
    if k == 1 {
        ""
    } else {
        "s"
    }
}

/// Averages the per-update distributions in `bins` equal ranges of env steps (empty bins
/// are left out); x is the mean step of the bin's rows.
pub fn bin_distribution(rows: &[UpdateRow], bins: usize) -> Vec<(f64, Vec<f64>)> {
    let max_step = rows.iter().map(|r| r.global_step).max().unwrap_or(0).max(1);
    let sizes = rows
        .iter()
        .map(|r| r.limbs_by_assembly_size.len())
        .max()
        .unwrap_or(0);
    let mut acc: BTreeMap<usize, (f64, Vec<f64>, usize)> = BTreeMap::new();
    for r in rows {
        let b = (r.global_step.saturating_sub(1).saturating_mul(bins) / max_step)
            .min(bins.saturating_sub(1));
        let e = acc.entry(b).or_insert_with(|| (0.0, vec![0.0; sizes], 0));
        e.0 += r.global_step as f64;
        for (k, f) in r.limbs_by_assembly_size.iter().enumerate() {
            e.1[k] += f;
        }
        e.2 += 1;
    }
    acc.into_values()
        .map(|(x, fr, n)| {
            let n = n as f64;
            (x / n, fr.into_iter().map(|f| f / n).collect())
        })
        .collect()
}

/// One point of the limb-count figure.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LimbCountPoint {
    /// Task folder name.
    pub task: String,
    /// Limbs in the chain.
    pub limbs: usize,
    /// Runs behind the point.
    pub runs: usize,
    /// Mean over runs of the mean periodic evaluation (normalised) in the last fifth of
    /// the budget.
    pub score: f64,
    /// Standard deviation of those evaluations (over runs and evaluations).
    pub spread: f64,
    /// The env-step budget read.
    pub budget: usize,
}

/// The normalised scores of the evaluations of `evals` at steps in `[0.8·budget, budget]`
/// (the last fifth of the budget).
fn late_evals(evals: &[EvalRow], budget: usize) -> Vec<f64> {
    evals
        .iter()
        .filter(|e| e.global_step <= budget && e.global_step * 5 >= budget * 4)
        .map(|e| e.normalized_mean)
        .collect()
}

/// Writes `<out>/limb-count.{png,svg,csv}` from `<root>/limb-count/<task>/limbs<k>/` (and
/// the task's 6-limb `monolithic-fixed` seeds) when such runs exist; returns the points.
pub fn limb_count(root: &Path, out: &Path) -> Result<Vec<LimbCountPoint>, ReportError> {
    let base = root.join("limb-count");
    let mut points = Vec::new();
    let mut panels = Vec::new();
    for task in TRAINING_TASKS {
        let dir = base.join(task);
        if !dir.is_dir() {
            continue;
        }
        // limbs -> evaluation logs of its runs
        let mut runs: BTreeMap<usize, Vec<Vec<EvalRow>>> = BTreeMap::new();
        for run in sub_dirs(&dir)? {
            let Some(k) = dir_name(&run)
                .strip_prefix("limbs")
                .and_then(|k| k.parse::<usize>().ok())
            else {
                continue;
            };
            let log = run.join("eval.jsonl");
            if log.exists() {
                runs.entry(k).or_default().push(read_eval_log(&log)?);
            }
        }
        if runs.is_empty() {
            continue;
        }
        let budget = runs
            .values()
            .flatten()
            .map(|e| e.iter().map(|r| r.global_step).max().unwrap_or(0))
            .min()
            .unwrap_or(0);
        let six = root.join(task).join(Method::MonolithicFixed.name());
        if !runs.contains_key(&6) && six.is_dir() {
            for seed in sub_dirs(&six)? {
                let log = seed.join("eval.jsonl");
                if log.exists() {
                    runs.entry(6).or_default().push(read_eval_log(&log)?);
                }
            }
        }
        let mut series = Vec::new();
        for (&k, logs) in &runs {
            let vals: Vec<f64> = logs.iter().flat_map(|e| late_evals(e, budget)).collect();
            if vals.is_empty() {
                continue;
            }
            let (m, s) = limbs_sim::evaluation::mean_std(&vals);
            points.push(LimbCountPoint {
                task: task.into(),
                limbs: k,
                runs: logs.len(),
                score: m,
                spread: s,
                budget,
            });
            series.push((k as f64, m, s));
        }
        let mut lines = vec![Series {
            label: Method::MonolithicFixed.name().into(),
            color: method_color(Method::MonolithicFixed.name()),
            dashed: false,
            points: series.clone(),
        }];
        if task.starts_with("standup") {
            // A standing tower of k limbs: its top at k lengths plus the radius (defaults).
            let limb = limbs_sim::LimbConfig::default();
            lines.push(Series {
                label: "tower of k limbs (optimum)".into(),
                color: plotters::style::RGBColor(120, 120, 120),
                dashed: true,
                points: series
                    .iter()
                    .map(|p| (p.0, p.0 + (limb.radius / limb.length) as f64, 0.0))
                    .collect(),
            });
        }
        panels.push(LinePanel {
            title: format!(
                "{task}: monolithic, fixed chain, {:.1}M steps",
                budget as f64 / 1e6
            ),
            x_desc: "limbs in the chain".into(),
            y_desc: "training evaluation score (limb lengths)".into(),
            series: lines,
        });
    }
    if !panels.is_empty() {
        write_line_panels(&out.join("limb-count"), &panels, (560, 420))?;
        let mut csv = String::from("task,limbs,runs,budget,score,spread\n");
        for p in &points {
            csv.push_str(&format!(
                "{},{},{},{},{},{}\n",
                p.task, p.limbs, p.runs, p.budget, p.score, p.spread
            ));
        }
        let path = out.join("limb-count.csv");
        limbs_sim::files::write_bytes_atomic(&path, csv.as_bytes())
            .map_err(|e| io_err(&path, e))?;
    }
    Ok(points)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(step: usize, fr: &[f64]) -> UpdateRow {
        UpdateRow {
            global_step: step,
            limbs_by_assembly_size: fr.to_vec(),
            ..UpdateRow::default()
        }
    }

    #[test]
    fn distributions_are_averaged_within_bins() {
        let rows = [
            row(100, &[1.0, 0.0]),
            row(200, &[0.0, 1.0]),
            row(300, &[0.5, 0.5]),
            row(400, &[0.5, 0.5]),
        ];
        let b = bin_distribution(&rows, 2);
        assert_eq!(b, vec![(150.0, vec![0.5, 0.5]), (350.0, vec![0.5, 0.5])]);
    }

    #[test]
    fn late_evaluations_are_the_last_fifth_of_the_budget() {
        let e = |s: usize, v: f64| EvalRow {
            global_step: s,
            normalized_mean: v,
            ..EvalRow::default()
        };
        let evals = [e(100, 1.0), e(800, 2.0), e(1000, 3.0), e(1100, 9.0)];
        assert_eq!(late_evals(&evals, 1000), vec![2.0, 3.0]);
    }
}
