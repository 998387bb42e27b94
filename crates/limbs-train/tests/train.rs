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
