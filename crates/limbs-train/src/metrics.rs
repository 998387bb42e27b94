//! Metrics logs: one JSON object per line (`metrics.jsonl`) and the same as CSV
//! (`metrics.csv`), with CleanRL's names; evaluations go to `eval.csv` / `eval.jsonl`.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

use limbs_sim::config::Task;
use limbs_sim::{Env, EpisodeStats};

use crate::ppo::UpdateStats;
use crate::{io_err, TrainError};

/// A number logged as `null` (serde_json writes NaN so) reads back as NaN, so that a log
/// of a run that diverged before divergence was detected still reads.
fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// One row per update.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct UpdateRow {
    /// Env steps so far.
    pub global_step: usize,
    /// Update index (1-based).
    pub update: usize,
    /// Env steps per second over the run so far.
    #[serde(deserialize_with = "nan_if_null")]
    pub sps: f64,
    /// Mean score of the episodes that finished in this update (null if none did).
    pub episodic_score: Option<f64>,
    /// The same, normalised by limb length.
    pub episodic_normalized_score: Option<f64>,
    /// Mean length of those episodes.
    pub episodic_length: Option<f64>,
    /// Mean assembly size (limbs per assembly) at the end of this update's rollout.
    #[serde(deserialize_with = "nan_if_null")]
    pub mean_assembly_size: f64,
    /// Largest assembly at the end of this update's rollout.
    #[serde(deserialize_with = "nan_if_null")]
    pub max_assembly_size: f64,
    /// Entry `k - 1`: the fraction of all arenas' limbs that are in an assembly of `k` limbs
    /// at the end of this update's rollout (the morphology distribution; CSV columns
    /// `limbs_by_assembly_size_1` ... `_N`). Empty in logs written before it existed.
    #[serde(default)]
    pub limbs_by_assembly_size: Vec<f64>,
    /// Mean reward per limb per step in this rollout (raw, before scaling).
    #[serde(deserialize_with = "nan_if_null")]
    pub mean_step_reward: f64,
    /// Learning rate used.
    #[serde(deserialize_with = "nan_if_null")]
    pub learning_rate: f64,
    /// Clipped surrogate loss.
    #[serde(deserialize_with = "nan_if_null")]
    pub policy_loss: f64,
    /// Value loss.
    #[serde(deserialize_with = "nan_if_null")]
    pub value_loss: f64,
    /// Entropy per limb.
    #[serde(deserialize_with = "nan_if_null")]
    pub entropy: f64,
    /// Approximate KL.
    #[serde(deserialize_with = "nan_if_null")]
    pub approx_kl: f64,
    /// Clip fraction.
    #[serde(deserialize_with = "nan_if_null")]
    pub clipfrac: f64,
    /// Explained variance of the values (null when the returns have no variance).
    pub explained_variance: Option<f64>,
}

/// Means over the episodes that finished during one update's rollout (`None` when none did).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EpisodeMeans {
    /// Mean score (the task's units: metres of height or of distance).
    pub score: Option<f64>,
    /// Mean score in limb lengths.
    pub normalized_score: Option<f64>,
    /// Mean length (steps).
    pub length: Option<f64>,
}

impl EpisodeMeans {
    /// The means of `finished`, normalised for `(task, limb length in m)`.
    pub fn of(finished: &[EpisodeStats], (task, limb_length): (Task, f32)) -> Self {
        if finished.is_empty() {
            return Self::default();
        }
        let k = finished.len() as f64;
        let mean = |f: &dyn Fn(&EpisodeStats) -> f64| Some(finished.iter().map(f).sum::<f64>() / k);
        EpisodeMeans {
            score: mean(&|s| s.score),
            normalized_score: mean(&|s| s.normalized_score(task, limb_length)),
            length: mean(&|s| s.length as f64),
        }
    }
}

/// The arenas at the end of one update's rollout: assemblies and rewards.
#[derive(Debug, Clone, PartialEq)]
pub struct ArenaMeans {
    /// Mean over the arenas of their episode's mean assembly size (limbs per assembly).
    pub mean_assembly_size: f64,
    /// The largest assembly of any arena's episode so far.
    pub max_assembly_size: f64,
    /// Entry `k - 1`: the fraction of all arenas' limbs in an assembly of `k` limbs.
    pub limbs_by_assembly_size: Vec<f64>,
    /// Mean reward per limb of the last step (raw, before scaling).
    pub mean_step_reward: f64,
}

impl ArenaMeans {
    /// The means over `arenas` (at least one, all with the same limb count).
    pub fn of(arenas: &[Env]) -> Self {
        let e = arenas.len() as f64;
        let n = arenas.first().map_or(0, |a| a.rewards().len());
        let mean_assembly_size = arenas
            .iter()
            .map(|a| a.episode_stats().mean_assembly_size as f64)
            .sum::<f64>()
            / e;
        let max_assembly_size = arenas
            .iter()
            .map(|a| a.episode_stats().max_assembly_size)
            .max()
            .unwrap_or(0) as f64;
        let mut by_size = vec![0.0; n];
        for a in arenas {
            a.graph().count_limbs_by_assembly_size(&mut by_size);
        }
        let rows = (arenas.len() * n) as f64;
        by_size.iter_mut().for_each(|c| *c /= rows);
        let mean_step_reward = arenas
            .iter()
            .map(|a| a.rewards().iter().map(|&r| r as f64).sum::<f64>())
            .sum::<f64>()
            / rows;
        ArenaMeans {
            mean_assembly_size,
            max_assembly_size,
            limbs_by_assembly_size: by_size,
            mean_step_reward,
        }
    }
}

impl UpdateRow {
    /// The row of update `update` (`global_step` env steps so far, `sps` env steps per
    /// second, learning rate `lr`): its finished episodes, its arenas and its PPO stats.
    pub fn of_update(
        (global_step, update, sps, lr): (usize, usize, f64, f64),
        episodes: &EpisodeMeans,
        arenas: ArenaMeans,
        stats: &UpdateStats,
    ) -> Self {
        UpdateRow {
            global_step,
            update,
            sps,
            episodic_score: episodes.score,
            episodic_normalized_score: episodes.normalized_score,
            episodic_length: episodes.length,
            mean_assembly_size: arenas.mean_assembly_size,
            max_assembly_size: arenas.max_assembly_size,
            limbs_by_assembly_size: arenas.limbs_by_assembly_size,
            mean_step_reward: arenas.mean_step_reward,
            learning_rate: lr,
            policy_loss: stats.policy_loss,
            value_loss: stats.value_loss,
            entropy: stats.entropy,
            approx_kl: stats.approx_kl,
            clipfrac: stats.clipfrac,
            explained_variance: stats
                .explained_variance
                .is_finite()
                .then_some(stats.explained_variance),
        }
    }
}

/// One row per evaluation.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EvalRow {
    /// Env steps of training at the evaluation.
    pub global_step: usize,
    /// Mean score over the evaluation episodes.
    pub score_mean: f64,
    /// Standard deviation over episodes.
    pub score_std: f64,
    /// Mean normalised score.
    pub normalized_mean: f64,
    /// Standard deviation of the normalised score.
    pub normalized_std: f64,
    /// Mean assembly size at the end of the episodes.
    pub mean_assembly_size: f64,
    /// Evaluation episodes ended by the guard rails (counted in the means above). Absent
    /// (0) in logs written before it existed.
    #[serde(default)]
    pub unstable_episodes: usize,
}

/// Appends rows of one type to a `.jsonl` and a `.csv` file.
pub struct Log {
    jsonl: File,
    csv: File,
    wrote_header: bool,
}

impl Log {
    /// Opens (appending) `<dir>/<stem>.jsonl` and `<dir>/<stem>.csv`.
    pub fn open(dir: &Path, stem: &str) -> Result<Self, TrainError> {
        let open = |ext: &str| {
            let p = dir.join(format!("{stem}.{ext}"));
            OpenOptions::new()
                .create(true)
                .append(true)
                .open(&p)
                .map_err(|e| io_err(&p, e))
        };
        let csv_path = dir.join(format!("{stem}.csv"));
        let wrote_header = csv_path.exists()
            && std::fs::metadata(&csv_path)
                .map(|m| m.len() > 0)
                .unwrap_or(false);
        Ok(Self {
            jsonl: open("jsonl")?,
            csv: open("csv")?,
            wrote_header,
        })
    }

    /// Appends one row.
    pub fn write<T: Serialize>(&mut self, row: &T) -> Result<(), TrainError> {
        let value = serde_json::to_value(row).expect("serialisable");
        writeln!(self.jsonl, "{value}").map_err(|e| io_err("metrics.jsonl", e))?;
        let obj = value.as_object().expect("rows are structs");
        // Arrays become one column per entry, `name_1` ... `name_k`.
        let mut header = Vec::new();
        let mut cells = Vec::new();
        for (key, v) in obj {
            match v {
                serde_json::Value::Array(items) => {
                    for (k, item) in items.iter().enumerate() {
                        header.push(format!("{key}_{}", k + 1));
                        cells.push(csv_cell(item));
                    }
                }
                other => {
                    header.push(key.clone());
                    cells.push(csv_cell(other));
                }
            }
        }
        if !self.wrote_header {
            writeln!(self.csv, "{}", header.join(",")).map_err(|e| io_err("metrics.csv", e))?;
            self.wrote_header = true;
        }
        writeln!(self.csv, "{}", cells.join(",")).map_err(|e| io_err("metrics.csv", e))?;
        Ok(())
    }
}

fn csv_cell(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::Null => "nan".to_string(),
        other => other.to_string(),
    }
}

/// The largest magnitude a logged evaluation value may have: scores are limb lengths or
/// metres, sizes are limb counts, so anything beyond is a damaged log.
pub const MAX_LOGGED_VALUE: f64 = 1e9;

/// The largest env-step count a log row may record (10^15: a million years of steps at
/// today's speed; a figure's axis is drawn in f64).
pub const MAX_LOGGED_STEP: usize = 1_000_000_000_000_000;

/// A logged number as an error message shows it: plain when short, else in `e` notation.
fn shown(v: f64) -> String {
    if v == 0.0 || (1e-3..1e6).contains(&v.abs()) || !v.is_finite() {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// An error unless `step` is in `1..=`[`MAX_LOGGED_STEP`].
fn check_step(step: usize) -> Result<(), String> {
    if (1..=MAX_LOGGED_STEP).contains(&step) {
        Ok(())
    } else {
        Err(format!(
            "`global_step` = {step}; expected an integer in 1..={MAX_LOGGED_STEP}"
        ))
    }
}

impl UpdateRow {
    /// Checks the values that figures draw: the step count ([`MAX_LOGGED_STEP`]), the
    /// episodes' scores (finite, within ±[`MAX_LOGGED_VALUE`], when present) and the
    /// morphology distribution (fractions in [0, 1] summing to at most 1). The losses are
    /// not checked: a log of a run that diverged still reads. The error names the field.
    pub fn check(&self) -> Result<(), String> {
        check_step(self.global_step)?;
        for (field, v) in [
            ("episodic_score", self.episodic_score),
            ("episodic_normalized_score", self.episodic_normalized_score),
            ("episodic_length", self.episodic_length),
        ] {
            if let Some(v) = v.filter(|v| !(v.is_finite() && v.abs() <= MAX_LOGGED_VALUE)) {
                return Err(format!(
                    "`{field}` = {}; expected a finite number within ±{MAX_LOGGED_VALUE:e}",
                    shown(v)
                ));
            }
        }
        let fractions = &self.limbs_by_assembly_size;
        if let Some(f) = fractions.iter().find(|f| !(0.0..=1.0).contains(*f)) {
            return Err(format!(
                "`limbs_by_assembly_size` holds {}; expected fractions in [0, 1]",
                shown(*f)
            ));
        }
        let total: f64 = fractions.iter().sum();
        if total > 1.0 + 1e-6 {
            return Err(format!(
                "`limbs_by_assembly_size` sums to {total}; fractions of the limbs sum to at most 1"
            ));
        }
        Ok(())
    }
}

impl EvalRow {
    /// Checks that every value is one an evaluation can produce: finite and within
    /// ±[`MAX_LOGGED_VALUE`], standard deviations and the assembly size not negative. The
    /// error names the field.
    pub fn check(&self) -> Result<(), String> {
        check_step(self.global_step)?;
        for (field, v, min) in [
            ("score_mean", self.score_mean, -MAX_LOGGED_VALUE),
            ("score_std", self.score_std, 0.0),
            ("normalized_mean", self.normalized_mean, -MAX_LOGGED_VALUE),
            ("normalized_std", self.normalized_std, 0.0),
            ("mean_assembly_size", self.mean_assembly_size, 0.0),
        ] {
            if !(v.is_finite() && (min..=MAX_LOGGED_VALUE).contains(&v)) {
                return Err(format!(
                    "`{field}` = {}; expected a finite number in [{}, {MAX_LOGGED_VALUE:e}]",
                    shown(v),
                    shown(min)
                ));
            }
        }
        Ok(())
    }
}

/// Reads a `.jsonl` log of rows of type `T`; a line that does not parse is an error naming
/// the file and the line.
pub fn read_jsonl<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<Vec<T>, TrainError> {
    let text = crate::read_log_text(path).map_err(|e| io_err(path, e))?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(k, l)| {
            serde_json::from_str(l).map_err(|e| TrainError::Parse {
                source_name: format!("{}, line {}", path.display(), k + 1),
                message: e.to_string(),
            })
        })
        .collect()
}

/// Reads an evaluation log (`eval.jsonl`) and checks every row ([`EvalRow::check`]); an
/// error names the file, the row and the field.
pub fn read_eval_log(path: &Path) -> Result<Vec<EvalRow>, TrainError> {
    read_checked(path, EvalRow::check)
}

/// Reads an update log (`metrics.jsonl`) and checks every row ([`UpdateRow::check`]); an
/// error names the file, the row and the field.
pub fn read_update_log(path: &Path) -> Result<Vec<UpdateRow>, TrainError> {
    read_checked(path, UpdateRow::check)
}

/// [`read_jsonl`], then `check` on every row.
fn read_checked<T: for<'de> Deserialize<'de>>(
    path: &Path,
    check: fn(&T) -> Result<(), String>,
) -> Result<Vec<T>, TrainError> {
    let rows: Vec<T> = read_jsonl(path)?;
    for (k, r) in rows.iter().enumerate() {
        check(r).map_err(|message| TrainError::Parse {
            source_name: format!("{}, row {}", path.display(), k + 1),
            message,
        })?;
    }
    Ok(rows)
}

/// Drops the rows of `<stem>.jsonl` and `<stem>.csv` in `dir` whose `global_step` exceeds
/// `global_step` (a resumed run redoes them). Missing files are left alone.
pub fn truncate_after(dir: &Path, stem: &str, global_step: usize) -> Result<(), TrainError> {
    let jsonl = dir.join(format!("{stem}.jsonl"));
    if jsonl.exists() {
        let text = crate::read_log_text(&jsonl).map_err(|e| io_err(&jsonl, e))?;
        let kept: String = text
            .lines()
            .filter(|l| {
                serde_json::from_str::<serde_json::Value>(l)
                    .ok()
                    .and_then(|v| v.get("global_step").and_then(|g| g.as_u64()))
                    .is_some_and(|g| g as usize <= global_step)
            })
            .map(|l| format!("{l}\n"))
            .collect();
        limbs_sim::files::write_bytes_atomic(&jsonl, kept.as_bytes())
            .map_err(|e| io_err(&jsonl, e))?;
    }
    let csv = dir.join(format!("{stem}.csv"));
    if csv.exists() {
        let text = crate::read_log_text(&csv).map_err(|e| io_err(&csv, e))?;
        let mut lines = text.lines();
        let mut kept = lines.next().map(|h| format!("{h}\n")).unwrap_or_default();
        for l in lines {
            let step = l.split(',').next().and_then(|f| f.parse::<usize>().ok());
            if step.is_some_and(|s| s <= global_step) {
                kept.push_str(l);
                kept.push('\n');
            }
        }
        limbs_sim::files::write_bytes_atomic(&csv, kept.as_bytes()).map_err(|e| io_err(&csv, e))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arrays_become_numbered_csv_columns_and_old_rows_still_parse() {
        let dir = std::env::temp_dir().join(format!("limbs-metrics-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let row = UpdateRow {
            global_step: 2048,
            update: 1,
            limbs_by_assembly_size: vec![0.5, 0.25, 0.25],
            ..UpdateRow::default()
        };
        Log::open(&dir, "m").unwrap().write(&row).unwrap();
        let csv = std::fs::read_to_string(dir.join("m.csv")).unwrap();
        let mut lines = csv.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let cells: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(header.len(), cells.len());
        let col = |name: &str| cells[header.iter().position(|&h| h == name).unwrap()];
        assert_eq!(col("limbs_by_assembly_size_1"), "0.5");
        assert_eq!(col("limbs_by_assembly_size_3"), "0.25");
        assert_eq!(col("episodic_score"), "nan");
        let back: Vec<UpdateRow> = read_jsonl(&dir.join("m.jsonl")).unwrap();
        assert_eq!(back, vec![row]);
        // A row logged before the distribution existed.
        std::fs::write(
            dir.join("old.jsonl"),
            r#"{"global_step":1,"update":1,"sps":1.0,"episodic_score":null,"episodic_normalized_score":null,"episodic_length":null,"mean_assembly_size":1.0,"max_assembly_size":1.0,"mean_step_reward":0.0,"learning_rate":0.0,"policy_loss":0.0,"value_loss":0.0,"entropy":0.0,"approx_kl":0.0,"clipfrac":0.0,"explained_variance":null}"#,
        )
        .unwrap();
        let old: Vec<UpdateRow> = read_jsonl(&dir.join("old.jsonl")).unwrap();
        assert!(old[0].limbs_by_assembly_size.is_empty());
        std::fs::remove_dir_all(&dir).ok();
    }
}
