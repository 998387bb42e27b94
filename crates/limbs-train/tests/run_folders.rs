//! Run folders a user's days of training live in: a used folder is refused, a resumed run
//! keeps the config its checkpoint stores, a finished run's lost `final.safetensors` is
//! written again, a corrupted checkpoint is an error, a model outlives its scenario file,
//! and a diverged run keeps its last good checkpoint.

use std::path::{Path, PathBuf};

use limbs_train::trainer::{resume, train, RunOptions};
use limbs_train::{load_model, TrainConfig, TrainError};

/// Two updates of one limb on 100-step episodes: a run in about a second.
fn tiny(name: &str) -> TrainConfig {
    TrainConfig::default()
        .with_overrides(&[
            format!("name={name}"),
            "env.overrides=[\"episode.num_limbs=1\", \"episode.max_steps=100\"]".into(),
            "env.num_envs=4".into(),
            "ppo.steps_per_update=256".into(),
            "ppo.minibatches=4".into(),
            "total_steps=512".into(),
            "eval.every_updates=1".into(),
            "eval.episodes=2".into(),
            "eval.steps=20".into(),
            "checkpoint_every=1".into(),
        ])
        .unwrap()
}

fn scratch(test: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("limbs-folders-{test}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    d
}

fn opts(runs: &Path) -> RunOptions {
    RunOptions {
        runs_dir: runs.to_path_buf(),
        command_line: "test".into(),
        overwrite: false,
        progress: false,
        stop_after_updates: None,
        ..RunOptions::default()
    }
}

fn lines(path: &Path) -> usize {
    std::fs::read_to_string(path).unwrap().lines().count()
}

#[test]
fn a_second_run_into_a_used_folder_is_refused_unless_it_overwrites() {
    let runs = scratch("twice");
    train(tiny("a"), &opts(&runs)).unwrap();
    let metrics = runs.join("a/metrics.csv");
    assert_eq!(lines(&metrics), 3, "header and two updates");
    let e = train(tiny("a"), &opts(&runs)).unwrap_err();
    assert!(matches!(e, TrainError::RunFolder { .. }), "{e}");
    let e = e.to_string();
    assert!(
        e.contains("already holds a run") && e.contains("--resume"),
        "{e}"
    );
    assert_eq!(lines(&metrics), 3, "the refused run wrote nothing");
    let o = RunOptions {
        overwrite: true,
        ..opts(&runs)
    };
    train(tiny("a"), &o).unwrap();
    assert_eq!(lines(&metrics), 3, "overwritten, not appended");
    std::fs::remove_dir_all(&runs).ok();
}

#[test]
fn a_folder_in_use_by_a_live_run_is_locked() {
    let runs = scratch("locked");
    let held = limbs_train::run_folder::lock(&runs.join("a")).unwrap();
    let e = train(tiny("a"), &opts(&runs)).unwrap_err().to_string();
    assert!(e.contains("in use by another run"), "{e}");
    let e = resume(&runs.join("a"), &opts(&runs))
        .unwrap_err()
        .to_string();
    assert!(e.contains("in use by another run"), "{e}");
    drop(held);
    train(tiny("a"), &opts(&runs)).unwrap();
    std::fs::remove_dir_all(&runs).ok();
}

#[test]
fn resume_keeps_the_checkpoint_config_and_refuses_an_edited_one() {
    let runs = scratch("edited");
    let stop = RunOptions {
        stop_after_updates: Some(1),
        ..opts(&runs)
    };
    train(tiny("a"), &stop).unwrap();
    let dir = runs.join("a");
    let path = dir.join("config.toml");
    let original = std::fs::read_to_string(&path).unwrap();
    let edited = original
        .replace("lr = 0.0003", "lr = 0.9")
        .replace("scenario = \"standup\"", "scenario = \"locomotion\"");
    assert_ne!(edited, original);
    std::fs::write(&path, &edited).unwrap();
    let e = resume(&dir, &opts(&runs)).unwrap_err().to_string();
    assert!(
        e.contains("env.scenario (\"standup\" → \"locomotion\")")
            && e.contains("ppo.lr (0.0003 → 0.9)"),
        "{e}"
    );
    // Nothing was trained by the refused resume.
    assert_eq!(lines(&dir.join("metrics.csv")), 2);
    // Removed: rewritten from the checkpoint, and the run continues as configured.
    std::fs::remove_file(&path).unwrap();
    let s = resume(&dir, &opts(&runs)).unwrap();
    assert_eq!(std::fs::read_to_string(&path).unwrap(), original);
    assert_eq!(s.global_step, 512);
    assert!(!s.already_finished);
    std::fs::remove_dir_all(&runs).ok();
}

#[test]
fn resuming_a_finished_run_rewrites_a_lost_final_model_and_reports_the_logged_evaluation() {
    let runs = scratch("finished");
    let done = train(tiny("a"), &opts(&runs)).unwrap();
    let dir = runs.join("a");
    let final_path = dir.join("final.safetensors");
    let original = std::fs::read(&final_path).unwrap();
    std::fs::remove_file(&final_path).unwrap();
    let s = resume(&dir, &opts(&runs)).unwrap();
    assert!(s.already_finished);
    assert_eq!(
        s.final_eval, done.final_eval,
        "the logged evaluation, not a new one"
    );
    let again = std::fs::read(&final_path).unwrap();
    assert_eq!(again, original, "the same final model, byte for byte");
    // A truncated final model is repaired the same way.
    std::fs::write(&final_path, &original[..original.len() / 2]).unwrap();
    resume(&dir, &opts(&runs)).unwrap();
    assert_eq!(std::fs::read(&final_path).unwrap(), original);
    assert_eq!(lines(&dir.join("metrics.csv")), 3, "nothing trained again");
    std::fs::remove_dir_all(&runs).ok();
}

#[test]
fn a_checkpoint_with_zeroed_bytes_is_an_error_not_a_model() {
    let runs = scratch("corrupt");
    train(tiny("a"), &opts(&runs)).unwrap();
    let path = runs.join("a/final.safetensors");
    let mut bytes = std::fs::read(&path).unwrap();
    let n = bytes.len();
    // Zero 4 KB in the tensor data (the header is at the start).
    bytes[n - 5000..n - 1000].iter_mut().for_each(|b| *b = 0);
    std::fs::write(&path, &bytes).unwrap();
    let e = load_model(&path).err().expect("refused").to_string();
    assert!(e.contains("checksum mismatch"), "{e}");
    std::fs::remove_dir_all(&runs).ok();
}

#[test]
fn a_model_stays_loadable_when_its_scenario_file_moves() {
    let runs = scratch("moved");
    std::fs::create_dir_all(&runs).unwrap();
    let scenario = runs.join("mine.toml");
    let mut text = limbs_sim::scenario::load("standup")
        .unwrap()
        .to_toml_string();
    text = text.replace("friction = 0.6", "friction = 0.7");
    assert!(text.contains("friction = 0.7"));
    std::fs::write(&scenario, &text).unwrap();
    let name = scenario.display().to_string();
    let cfg = tiny("a")
        .with_overrides(&[format!("env.scenario=\"{name}\"")])
        .unwrap();
    train(cfg, &opts(&runs)).unwrap();
    std::fs::remove_file(&scenario).unwrap();
    let m = load_model(&runs.join("a")).unwrap();
    let env = m.test_scenario(&name, &[]).unwrap();
    assert_eq!(env.world.friction, 0.7);
    assert_eq!(env.episode.num_limbs, 1, "with the run's overrides");
    std::fs::remove_dir_all(&runs).ok();
}

#[test]
fn run_names_stay_inside_the_runs_folder() {
    for name in ["../../x", "a/b", "", ".hidden", "/abs"] {
        let e = TrainConfig::default()
            .with_overrides(&[format!("name=\"{name}\"")])
            .unwrap_err()
            .to_string();
        assert!(e.contains("`name`"), "{name}: {e}");
    }
}

#[test]
fn a_diverged_update_stops_the_run_before_it_is_logged_or_saved() {
    let runs = scratch("diverged");
    // A near-zero action spread and a learning rate of 0.9 without gradient clipping: the
    // first update's approximate KL is infinite.
    let cfg = tiny("d")
        .with_overrides(&[
            "ppo.lr=0.9".into(),
            "ppo.max_grad_norm=1e30".into(),
            "policy.init_log_std=-20".into(),
        ])
        .unwrap();
    let e = train(cfg, &opts(&runs)).unwrap_err();
    match &e {
        TrainError::Diverged {
            update,
            last_checkpoint,
            ..
        } => {
            assert_eq!((*update, *last_checkpoint), (1, None), "{e}");
        }
        other => panic!("expected divergence, got {other}"),
    }
    let dir = runs.join("d");
    assert!(!dir.join("checkpoint.safetensors").exists());
    assert!(!dir.join("metrics.jsonl").exists() || lines(&dir.join("metrics.jsonl")) == 0);
    std::fs::remove_dir_all(&runs).ok();
}
