//! End-to-end tests of training: PPO learns a tiny task, checkpoints reload exactly,
//! and a run is reproducible from its seed.

use limbs_policy::{cpu, Policy};
use limbs_sim::OBS_DIM;
use limbs_train::evaluate::{evaluate, mean_std, EvalSpec};
use limbs_train::normalize::RunningMeanStd;
use limbs_train::trainer::{env_config, load_model, train, RunOptions};
use limbs_train::TrainConfig;

/// One limb that should learn to stand on its end: 100-step episodes, 40,960 env steps.
fn tiny(name: &str) -> TrainConfig {
    TrainConfig::default()
        .with_overrides(&[
            format!("name={name}"),
            "env.overrides=[\"episode.num_limbs=1\", \"episode.max_steps=100\"]".into(),
            "env.num_envs=8".into(),
            "ppo.steps_per_update=512".into(),
            "ppo.minibatches=8".into(),
            "total_steps=40960".into(),
            "eval.every_updates=40".into(),
            "eval.episodes=8".into(),
            "eval.steps=100".into(),
            "checkpoint_every=40".into(),
        ])
        .unwrap()
}

fn opts(dir: &std::path::Path) -> RunOptions {
    RunOptions {
        runs_dir: dir.to_path_buf(),
        command_line: "test".into(),
        resume: None,
        progress: false,
        stop_after_updates: None,
    }
}

#[test]
fn ppo_learns_to_stand_a_limb_up_and_the_checkpoint_reloads_exactly() {
    let tmp = std::env::temp_dir().join(format!("limbs-train-test-{}", std::process::id()));
    let cfg = tiny("tiny");
    // The untrained policy, evaluated exactly as the trainer evaluates.
    let env_cfg = env_config(&cfg).unwrap();
    let fresh = Policy::new(&cfg.policy, OBS_DIM, 1, cfg.seed, &cpu()).unwrap();
    let before = evaluate(
        &fresh,
        &RunningMeanStd::new(OBS_DIM),
        &env_cfg,
        EvalSpec {
            episodes: 8,
            steps: 100,
            seed: 1,
            deterministic: false,
        },
        &cpu(),
    )
    .unwrap();
    let (before_mean, _) = mean_std(&before.normalized);
    assert_eq!(
        before.limbs_by_assembly_size,
        vec![1.0],
        "one limb: always alone"
    );

    let summary = train(cfg.clone(), &opts(&tmp)).unwrap();
    let after = summary.final_eval.normalized_mean;
    // Lying, a limb's top is at 0.2 limb lengths; standing on an end, at 1.0.
    assert!(
        after > 0.6,
        "trained score {after} (untrained {before_mean})"
    );
    assert!(
        after > before_mean + 0.2,
        "trained {after} vs untrained {before_mean}"
    );

    // The saved model reproduces the run's final evaluation bit for bit.
    let loaded = load_model(&summary.dir).unwrap();
    let again = evaluate(
        &loaded.policy,
        &loaded.obs_rms,
        &env_cfg,
        EvalSpec {
            episodes: 8,
            steps: 100,
            seed: cfg.seed ^ 0xE7A1_0000,
            deterministic: false,
        },
        &cpu(),
    )
    .unwrap();
    let (m, _) = mean_std(&again.normalized);
    assert_eq!(m, after, "reloaded model must act identically");

    // Same seed, same run: the metrics logs are identical (SPS aside).
    let strip = |dir: &std::path::Path| -> Vec<String> {
        std::fs::read_to_string(dir.join("eval.csv"))
            .unwrap()
            .lines()
            .map(String::from)
            .collect()
    };
    let mut cfg2 = cfg.clone();
    cfg2.name = "tiny-again".into();
    let s2 = train(cfg2, &opts(&tmp)).unwrap();
    assert_eq!(strip(&summary.dir), strip(&s2.dir));
    std::fs::remove_dir_all(&tmp).ok();
}

/// A run stopped after 3 updates and resumed gives the same metrics (but wall-clock
/// figures), the same evaluations and the same final weights as the run left alone.
#[test]
fn resume_continues_exactly_where_a_stopped_run_left_off() {
    let tmp = std::env::temp_dir().join(format!("limbs-resume-test-{}", std::process::id()));
    let cfg = TrainConfig::default()
        .with_overrides(&[
            "env.overrides=[\"episode.num_limbs=3\", \"episode.max_steps=150\"]".into(),
            "env.num_envs=4".into(),
            "ppo.steps_per_update=256".into(),
            "ppo.minibatches=4".into(),
            "ppo.epochs=2".into(),
            "total_steps=1536".into(),
            "eval.every_updates=2".into(),
            "eval.episodes=2".into(),
            "eval.steps=50".into(),
            "checkpoint_every=100".into(),
        ])
        .unwrap();
    let whole = TrainConfig {
        name: "whole".into(),
        ..cfg.clone()
    };
    train(whole, &opts(&tmp)).unwrap();
    let split = TrainConfig {
        name: "split".into(),
        ..cfg
    };
    let stopped = RunOptions {
        stop_after_updates: Some(3),
        ..opts(&tmp)
    };
    train(split.clone(), &stopped).unwrap();
    // Episodes of 150 steps over 64-step collections: arenas are mid-episode at the stop.
    let resumed = RunOptions {
        resume: Some(tmp.join("split")),
        ..opts(&tmp)
    };
    train(split, &resumed).unwrap();

    let rows = |run: &str, stem: &str| -> Vec<serde_json::Value> {
        std::fs::read_to_string(tmp.join(run).join(format!("{stem}.jsonl")))
            .unwrap()
            .lines()
            .map(|l| {
                let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
                v.as_object_mut().unwrap().remove("sps");
                v
            })
            .collect()
    };
    let (a, b) = (rows("whole", "metrics"), rows("split", "metrics"));
    assert_eq!(a.len(), 6);
    assert_eq!(a, b, "metrics differ after resuming");
    assert_eq!(rows("whole", "eval"), rows("split", "eval"));
    let wa = load_model(&tmp.join("whole")).unwrap();
    let wb = load_model(&tmp.join("split")).unwrap();
    let (ta, tb) = (
        limbs_policy::checkpoint::export_policy(&wa.policy),
        limbs_policy::checkpoint::export_policy(&wb.policy),
    );
    assert!(
        ta.iter().zip(&tb).all(|(x, y)| x.data == y.data),
        "final weights differ"
    );
    assert_eq!(wa.obs_rms.mean, wb.obs_rms.mean);
    let cmd = std::fs::read_to_string(tmp.join("split/command.txt")).unwrap();
    assert!(cmd.contains("resumed at update 3"), "{cmd}");
    std::fs::remove_dir_all(&tmp).ok();
}
