//! Fuzzes the readers of `limbs plot` and of a run's curves: `eval.jsonl` and
//! `metrics.jsonl` of a models tree, edited in their rows (JSON edits) or their text, then
//! read and drawn as `limbs plot` and `limbs train` draw them (the training curves, the
//! morphology over training, a run's curves). No input may panic or hang: a value a log
//! cannot hold is an error naming the file.

use std::path::{Path, PathBuf};

use limbs_fuzz::{
    apply_json, apply_text, fuzz, json_edits, text_edits, JsonEdit, Outcome, TextEdit,
};
use limbs_train::metrics::{EvalRow, UpdateRow};
use proptest::prelude::*;
use serde_json::Value;

/// A run's logs as written by the trainer: four evaluations and four updates.
fn seed_logs() -> (String, String) {
    let evals: Vec<String> = (1..=4)
        .map(|k| {
            serde_json::to_string(&EvalRow {
                global_step: k * 2048,
                score_mean: 1.5 * k as f64,
                score_std: 0.25,
                normalized_mean: 0.75 * k as f64,
                normalized_std: 0.125,
                mean_assembly_size: 1.0 + k as f64 / 4.0,
                unstable_episodes: 0,
            })
            .unwrap()
        })
        .collect();
    let updates: Vec<String> = (1..=4)
        .map(|k| {
            serde_json::to_string(&UpdateRow {
                global_step: k * 2048,
                update: k,
                sps: 20000.0,
                episodic_score: Some(k as f64),
                episodic_normalized_score: Some(0.5 * k as f64),
                episodic_length: Some(128.0),
                mean_assembly_size: 1.5,
                max_assembly_size: 3.0,
                limbs_by_assembly_size: vec![0.5, 0.25, 0.25, 0.0, 0.0, 0.0],
                mean_step_reward: 0.01,
                learning_rate: 3e-4,
                policy_loss: -0.01,
                value_loss: 0.5,
                entropy: 4.0,
                approx_kl: 0.01,
                clipfrac: 0.1,
                explained_variance: Some(0.2),
            })
            .unwrap()
        })
        .collect();
    (evals.join("\n") + "\n", updates.join("\n") + "\n")
}

/// How a log is edited.
#[derive(Debug, Clone)]
enum Edit {
    /// JSON edits of one row (`row` picks it).
    Row { row: u8, edits: Vec<JsonEdit> },
    /// Edits of the file's text.
    Text(Vec<TextEdit>),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        3 => (any::<u8>(), json_edits()).prop_map(|(row, edits)| Edit::Row { row, edits }),
        1 => text_edits().prop_map(Edit::Text),
    ]
}

fn apply(text: &str, e: &Edit) -> Vec<u8> {
    match e {
        Edit::Text(edits) => apply_text(text.as_bytes(), edits),
        Edit::Row { row, edits } => {
            let mut rows: Vec<String> = text.lines().map(String::from).collect();
            let k = *row as usize % rows.len();
            let mut v: Value = serde_json::from_str(&rows[k]).unwrap();
            apply_json(&mut v, edits);
            rows[k] = v.to_string();
            (rows.join("\n") + "\n").into_bytes()
        }
    }
}

/// Writes the edited logs as `<root>/standup/dgn/seed0/` and runs what `limbs plot` and
/// `limbs train` run on them.
fn plot(root: &Path, out: &Path, eval: &[u8], metrics: &[u8]) -> Outcome {
    let run = root.join("standup").join("dgn").join("seed0");
    std::fs::create_dir_all(&run).unwrap();
    std::fs::write(run.join("eval.jsonl"), eval).unwrap();
    std::fs::write(run.join("metrics.jsonl"), metrics).unwrap();
    let curves = limbs_report::training_curves::training_curves(root, out);
    let sizes = limbs_report::appendix::assembly_sizes_over_training(root, out);
    let run_curves = limbs_report::run_curves::run_folder_curves(&run, "fuzz");
    if curves.is_ok() && sizes.is_ok() && run_curves.is_ok() {
        Outcome::Accepted
    } else {
        Outcome::Rejected
    }
}

fn scratch(name: &str) -> (PathBuf, PathBuf) {
    let base = std::env::temp_dir().join(format!("limbs-fuzz-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&base).ok();
    (base.join("models"), base.join("out"))
}

#[test]
fn plotted_logs_never_panic_or_hang() {
    let (eval, metrics) = seed_logs();
    let (root, out) = scratch("logs");
    fuzz("plotted logs", (any::<bool>(), edit()), |(in_eval, e)| {
        let (ev, me) = if in_eval {
            (apply(&eval, &e), metrics.clone().into_bytes())
        } else {
            (eval.clone().into_bytes(), apply(&metrics, &e))
        };
        plot(&root, &out, &ev, &me)
    });
    std::fs::remove_dir_all(root.parent().unwrap()).ok();
}

/// The reproducer: a row with `normalized_std = 1e308` (the band's edge overflows to
/// infinity) is an error naming the file and the field, not an endless tick search.
#[test]
fn an_evaluation_row_beyond_any_score_is_an_error_naming_it() {
    let (eval, metrics) = seed_logs();
    let (root, out) = scratch("huge");
    let huge = eval.replacen("\"normalized_std\":0.125", "\"normalized_std\":1e308", 1);
    assert_ne!(huge, eval);
    assert_eq!(
        plot(&root, &out, huge.as_bytes(), metrics.as_bytes()),
        Outcome::Rejected
    );
    let Err(e) = limbs_report::training_curves::training_curves(&root, &out) else {
        panic!("a row beyond any score was drawn");
    };
    let e = e.to_string();
    assert!(
        e.contains("eval.jsonl") && e.contains("normalized_std"),
        "{e}"
    );
    // The seeds themselves draw.
    assert_eq!(
        plot(&root, &out, eval.as_bytes(), metrics.as_bytes()),
        Outcome::Accepted
    );
    std::fs::remove_dir_all(root.parent().unwrap()).ok();
}
