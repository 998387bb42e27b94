//! Metrics logs: one JSON object per line (`metrics.jsonl`) and the same as CSV
//! (`metrics.csv`), with CleanRL's names; evaluations go to `eval.csv` / `eval.jsonl`.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::{io_err, TrainError};

/// One row per update.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct UpdateRow {
    /// Env steps so far.
    pub global_step: usize,
    /// Update index (1-based).
    pub update: usize,
    /// Env steps per second over the run so far.
    pub sps: f64,
    /// Mean score of the episodes that finished in this update (null if none did).
    pub episodic_score: Option<f64>,
    /// The same, normalised by limb length.
    pub episodic_normalized_score: Option<f64>,
    /// Mean length of those episodes.
    pub episodic_length: Option<f64>,
    /// Mean assembly size (limbs per assembly) at the end of this update's rollout.
    pub mean_assembly_size: f64,
    /// Largest assembly at the end of this update's rollout.
    pub max_assembly_size: f64,
    /// Mean reward per limb per step in this rollout (raw, before scaling).
    pub mean_step_reward: f64,
    /// Learning rate used.
    pub learning_rate: f64,
    /// Clipped surrogate loss.
    pub policy_loss: f64,
    /// Value loss.
    pub value_loss: f64,
    /// Entropy per limb.
    pub entropy: f64,
    /// Approximate KL.
    pub approx_kl: f64,
    /// Clip fraction.
    pub clipfrac: f64,
    /// Explained variance of the values (null when the returns have no variance).
    pub explained_variance: Option<f64>,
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
        if !self.wrote_header {
            let header: Vec<&str> = obj.keys().map(|k| k.as_str()).collect();
            writeln!(self.csv, "{}", header.join(",")).map_err(|e| io_err("metrics.csv", e))?;
            self.wrote_header = true;
        }
        let cells: Vec<String> = obj
            .values()
            .map(|v| match v {
                serde_json::Value::Null => "nan".to_string(),
                other => other.to_string(),
            })
            .collect();
        writeln!(self.csv, "{}", cells.join(",")).map_err(|e| io_err("metrics.csv", e))?;
        Ok(())
    }
}

/// Reads a `.jsonl` log of rows of type `T`.
pub fn read_jsonl<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<Vec<T>, TrainError> {
    let text = std::fs::read_to_string(path).map_err(|e| io_err(path, e))?;
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            serde_json::from_str(l).map_err(|e| TrainError::Parse {
                source_name: path.display().to_string(),
                message: e.to_string(),
            })
        })
        .collect()
}

/// Drops the rows of `<stem>.jsonl` and `<stem>.csv` in `dir` whose `global_step` exceeds
/// `global_step` (a resumed run redoes them). Missing files are left alone.
pub fn truncate_after(dir: &Path, stem: &str, global_step: usize) -> Result<(), TrainError> {
    let jsonl = dir.join(format!("{stem}.jsonl"));
    if jsonl.exists() {
        let text = std::fs::read_to_string(&jsonl).map_err(|e| io_err(&jsonl, e))?;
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
        std::fs::write(&jsonl, kept).map_err(|e| io_err(&jsonl, e))?;
    }
    let csv = dir.join(format!("{stem}.csv"));
    if csv.exists() {
        let text = std::fs::read_to_string(&csv).map_err(|e| io_err(&csv, e))?;
        let mut lines = text.lines();
        let mut kept = lines.next().map(|h| format!("{h}\n")).unwrap_or_default();
        for l in lines {
            let step = l.split(',').next().and_then(|f| f.parse::<usize>().ok());
            if step.is_some_and(|s| s <= global_step) {
                kept.push_str(l);
                kept.push('\n');
            }
        }
        std::fs::write(&csv, kept).map_err(|e| io_err(&csv, e))?;
    }
    Ok(())
}
