//! End-to-end tests of training: PPO learns a tiny task, checkpoints reload exactly,
//! and a run is reproducible from its seed.

use limbs_policy::{ActionMode, Agent, FlatPolicy, RunningMeanStd};
use limbs_sim::{evaluate, EvalSpec, OBS_DIM};
use limbs_train::load_model;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use limbs_train::metrics::{read_eval_log, read_update_log, EvalRow, UpdateRow};
use limbs_train::trainer::{eval_seed, resume, train, RunOptions, UpdateObserver};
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
        overwrite: false,
        progress: false,
        stop_after_updates: None,
        ..RunOptions::default()
    }
}

/// Three limbs in 150-step episodes, 4 arenas, 256 env steps per update in 4 minibatches and 2
/// epochs, no periodic checkpoint: the small run of the resume and entropy-decay tests, with
/// `extra` overrides on top.
fn three_limbs(extra: &[&str]) -> TrainConfig {
    let mut sets: Vec<String> = [
        "env.overrides=[\"episode.num_limbs=3\", \"episode.max_steps=150\"]",
        "env.num_envs=4",
        "ppo.steps_per_update=256",
        "ppo.minibatches=4",
        "ppo.epochs=2",
        "checkpoint_every=100",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    sets.extend(extra.iter().map(|s| s.to_string()));
    TrainConfig::default().with_overrides(&sets).unwrap()
}

/// The rows of a run folder's `<stem>.jsonl` (`metrics` or `eval`), without the wall-clock
/// `sps`, for comparing runs.
fn jsonl_rows(run: &std::path::Path, stem: &str) -> Vec<serde_json::Value> {
    std::fs::read_to_string(run.join(format!("{stem}.jsonl")))
        .unwrap()
        .lines()
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
            v.as_object_mut().unwrap().remove("sps");
            v
        })
        .collect()
}

#[test]
fn ppo_learns_to_stand_a_limb_up_and_the_checkpoint_reloads_exactly() {
    let tmp = std::env::temp_dir().join(format!("limbs-train-test-{}", std::process::id()));
    std::fs::remove_dir_all(&tmp).ok();
    let cfg = tiny("tiny");
    // The untrained policy, evaluated exactly as the trainer evaluates.
    let env_cfg = cfg.env_config().unwrap();
    let fresh = FlatPolicy::new(cfg.method.kind(), &cfg.policy, OBS_DIM, 1, cfg.seed).unwrap();
    let mut agent = Agent::new(fresh, RunningMeanStd::new(OBS_DIM), ActionMode::Sampled);
    let spec = |seed| EvalSpec {
        episodes: 8,
        steps: 100,
        seed,
    };
    let before = evaluate(&mut agent, &env_cfg, spec(1)).unwrap();
    let before_mean = before.summary().normalized_mean;
    assert_eq!(
        before.limbs_by_assembly_size,
        vec![1.0],
        "one limb: always alone"
    );

    let summary = train(cfg.clone(), &opts(&tmp)).unwrap();
    let after = summary.final_eval.clone().unwrap().normalized_mean;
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
    let mut agent = loaded.into_agent(ActionMode::Sampled);
    let again = evaluate(&mut agent, &env_cfg, spec(eval_seed(&cfg))).unwrap();
    let m = again.summary().normalized_mean;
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
/// figures), the same evaluations and the same final weights as the run left alone; and so
/// does the same run on two threads.
#[test]
fn resume_continues_exactly_where_a_stopped_run_left_off() {
    let tmp = std::env::temp_dir().join(format!("limbs-resume-test-{}", std::process::id()));
    std::fs::remove_dir_all(&tmp).ok();
    let cfg = three_limbs(&[
        "total_steps=1536",
        "eval.every_updates=2",
        "eval.episodes=2",
        "eval.steps=50",
    ]);
    let whole = TrainConfig {
        name: "whole".into(),
        ..cfg.clone()
    };
    train(whole, &opts(&tmp)).unwrap();
    // The same run on two threads (the loop on the arenas' pool, the update's shards forked
    // on it) gives the same bits.
    let mut two = TrainConfig {
        name: "two-threads".into(),
        ..cfg.clone()
    };
    two.env.threads = 2;
    train(two, &opts(&tmp)).unwrap();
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
    resume(&tmp.join(&split.name), &opts(&tmp)).unwrap();

    let rows = |run: &str, stem: &str| jsonl_rows(&tmp.join(run), stem);
    let (a, b) = (rows("whole", "metrics"), rows("split", "metrics"));
    assert_eq!(a.len(), 6);
    assert_eq!(a, b, "metrics differ after resuming");
    assert_eq!(
        a,
        rows("two-threads", "metrics"),
        "metrics differ on two threads"
    );
    assert_eq!(rows("whole", "eval"), rows("split", "eval"));
    assert_eq!(rows("whole", "eval"), rows("two-threads", "eval"));
    let wa = load_model(&tmp.join("whole")).unwrap();
    let wb = load_model(&tmp.join("split")).unwrap();
    let w2 = load_model(&tmp.join("two-threads")).unwrap();
    let weights = |m: &limbs_train::Loaded| m.policy.named();
    let (ta, tb, t2) = (weights(&wa), weights(&wb), weights(&w2));
    assert!(
        ta.iter().zip(&tb).all(|(x, y)| x.data == y.data),
        "final weights differ"
    );
    assert!(
        ta.iter().zip(&t2).all(|(x, y)| x.data == y.data),
        "final weights differ on two threads"
    );
    assert_eq!(wa.obs_rms.mean, wb.obs_rms.mean);
    // best.safetensors holds the evaluation with the highest mean score (the first of
    // equals), the same after a resume and on two threads.
    let evals = rows("whole", "eval");
    let top = evals
        .iter()
        .map(|r| r["score_mean"].as_f64().unwrap())
        .fold(f64::NEG_INFINITY, f64::max);
    let best_step = evals
        .iter()
        .find(|r| r["score_mean"].as_f64().unwrap() == top)
        .map(|r| r["global_step"].as_u64().unwrap() as usize)
        .unwrap();
    let best = |run: &str| load_model(&tmp.join(run).join("best.safetensors")).unwrap();
    let (ba, bb, b2) = (best("whole"), best("split"), best("two-threads"));
    assert_eq!(ba.meta.global_step, best_step);
    for other in [&bb, &b2] {
        assert_eq!(other.meta.global_step, best_step);
        assert!(
            weights(&ba)
                .iter()
                .zip(&weights(other))
                .all(|(x, y)| x.data == y.data),
            "best weights differ"
        );
    }
    let cmd = std::fs::read_to_string(tmp.join("split/command.txt")).unwrap();
    assert!(cmd.contains("resumed at update 3"), "{cmd}");

    // A stop asked for from outside the loop (here by the observer, at update 2) ends the
    // run there with a checkpoint; the observer was told of every update with the logged
    // row and its evaluation; resumed, the run ends as the one left alone.
    let stop = Arc::new(AtomicBool::new(false));
    type Told = Vec<(UpdateRow, Option<EvalRow>)>;
    let seen: Arc<Mutex<Told>> = Arc::default();
    let (flag, told) = (stop.clone(), seen.clone());
    let observed = RunOptions {
        stop: Some(stop),
        observer: Some(UpdateObserver(Arc::new(move |row, eval| {
            told.lock().unwrap().push((row.clone(), eval.cloned()));
            if row.update == 2 {
                flag.store(true, Ordering::Relaxed);
            }
        }))),
        ..opts(&tmp)
    };
    let asked = TrainConfig {
        name: "asked".into(),
        ..split
    };
    let s = train(asked.clone(), &observed).unwrap();
    assert!(s.stopped_early && s.global_step == 2 * 256, "{s:?}");
    assert!(!tmp.join("asked/final.safetensors").exists());
    let logged = read_update_log(&tmp.join("asked/metrics.jsonl")).unwrap();
    let told: Vec<_> = seen.lock().unwrap().clone();
    assert_eq!(
        told.iter().map(|(r, _)| r.clone()).collect::<Vec<_>>(),
        logged
    );
    let evals = read_eval_log(&tmp.join("asked/eval.jsonl")).unwrap();
    assert_eq!(
        told[1].1.as_ref(),
        evals.first(),
        "update 2 ended with an evaluation"
    );
    assert!(told[0].1.is_none());
    let done = resume(&tmp.join(&asked.name), &opts(&tmp)).unwrap();
    assert!(!done.stopped_early);
    assert_eq!(rows("whole", "metrics"), rows("asked", "metrics"));
    let wc = load_model(&tmp.join("asked")).unwrap();
    assert!(
        ta.iter().zip(&weights(&wc)).all(|(x, y)| x.data == y.data),
        "final weights differ after a stop asked for"
    );
    std::fs::remove_dir_all(&tmp).ok();
}

/// The joint-advantage mode (the paper's Algorithm 2) trains: two updates of three limbs
/// give finite losses, and a different result from the per-limb mode.
#[test]
fn joint_advantages_train_and_differ_from_per_limb_ones() {
    let tmp = std::env::temp_dir().join(format!("limbs-joint-test-{}", std::process::id()));
    std::fs::remove_dir_all(&tmp).ok();
    let run = |mode: &str| {
        let cfg = TrainConfig::default()
            .with_overrides(&[
                format!("name={mode}"),
                "env.overrides=[\"episode.num_limbs=3\", \"episode.max_steps=100\"]".into(),
                "env.num_envs=4".into(),
                "ppo.steps_per_update=256".into(),
                "ppo.minibatches=4".into(),
                format!("ppo.advantages=\"{mode}\""),
                "total_steps=512".into(),
                "eval.episodes=2".into(),
                "eval.steps=20".into(),
            ])
            .unwrap();
        train(cfg, &opts(&tmp)).unwrap();
        std::fs::read_to_string(tmp.join(mode).join("metrics.jsonl"))
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
            .collect::<Vec<_>>()
    };
    let (joint, per_limb) = (run("joint"), run("per_limb"));
    assert_eq!(joint.len(), 2);
    for row in &joint {
        for key in ["policy_loss", "value_loss", "entropy", "approx_kl"] {
            assert!(
                row[key].as_f64().is_some_and(f64::is_finite),
                "{key}: {row}"
            );
        }
    }
    assert_ne!(
        joint[1]["policy_loss"], per_limb[1]["policy_loss"],
        "the advantage mode must matter"
    );
    std::fs::remove_dir_all(&tmp).ok();
}

/// Every shipped run folder's config reads (configs written before `method` existed infer
/// it from `[policy] kind` and the chain override), and names the method of its folder.
#[test]
fn shipped_model_configs_still_parse_with_the_method_of_their_folder() {
    let models = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models");
    let mut seen = 0;
    for task in ["standup", "standup-wind", "locomotion"] {
        for method_dir in std::fs::read_dir(models.join(task)).unwrap() {
            let method_dir = method_dir.unwrap().path();
            let folder = method_dir
                .file_name()
                .unwrap()
                .to_string_lossy()
                .into_owned();
            for seed in std::fs::read_dir(&method_dir).unwrap() {
                let path = seed.unwrap().path().join("config.toml");
                let text = std::fs::read_to_string(&path).unwrap();
                let cfg = TrainConfig::from_toml_str(&text, &path.display().to_string())
                    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                assert_eq!(cfg.method.name(), folder, "{}", path.display());
                assert!(
                    cfg.env.overrides.iter().all(|o| !o.contains("morphology")),
                    "{:?}",
                    cfg.env.overrides
                );
                seen += 1;
            }
        }
    }
    assert!(seen >= 30, "{seen} shipped runs");
    // A shipped fixed-chain checkpoint loads with its method (from the checkpoint's own
    // copy of the config) and is tested on the chain.
    let m = load_model(&models.join("standup/monolithic-fixed/seed0")).unwrap();
    assert_eq!(m.meta.config.method, limbs_policy::Method::MonolithicFixed);
    let env = m.test_scenario("standup-winds", &[]).unwrap();
    assert_eq!(env.episode.morphology, limbs_sim::Morphology::Chain);
}

#[test]
fn a_config_may_not_name_the_network_twice_or_set_the_body_by_override() {
    let both = "method = \"dgn\"\n[policy]\nkind = \"monolithic\"\n";
    let e = TrainConfig::from_toml_str(both, "both.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("policy.kind"), "{e}");
    let body = "method = \"dgn\"\n[env]\noverrides = [\"episode.morphology=chain\"]\n";
    let e = TrainConfig::from_toml_str(body, "body.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("env.overrides") && e.contains("dgn-static"),
        "{e}"
    );
    let legacy = "[policy]\nkind = \"dgn\"\n[env]\noverrides = [\"episode.morphology=chain\"]\n";
    let cfg = TrainConfig::from_toml_str(legacy, "legacy.toml").unwrap();
    assert_eq!(cfg.method, limbs_policy::Method::DgnStatic);
    assert!(cfg.env.overrides.is_empty());
    // What is written back has the method and no legacy fields.
    let text = cfg.to_toml_string();
    assert!(
        text.contains("method = \"dgn-static\"") && !text.contains("kind"),
        "{text}"
    );
}

/// `ppo.ent_coef_decay` scales the entropy bonus by the same linear factor as `lr_decay`:
/// the first update (factor 1) is the constant coefficient's bit for bit, later ones are not,
/// and a zero coefficient decays to the same run.
#[test]
fn entropy_coefficient_decay_starts_at_the_coefficient_and_then_departs() {
    let tmp = std::env::temp_dir().join(format!("limbs-ent-decay-test-{}", std::process::id()));
    std::fs::remove_dir_all(&tmp).ok();
    let run = |name: &str, extra: &[&str]| -> Vec<serde_json::Value> {
        let cfg = TrainConfig {
            name: name.into(),
            ..three_limbs(&[&["total_steps=768", "eval.every_updates=0"], extra].concat())
        };
        train(cfg, &opts(&tmp)).unwrap();
        jsonl_rows(&tmp.join(name), "metrics")
    };
    let constant = run("constant", &["ppo.ent_coef=0.5"]);
    let decayed = run("decayed", &["ppo.ent_coef=0.5", "ppo.ent_coef_decay=true"]);
    assert_eq!(constant.len(), 3);
    assert_eq!(
        constant[0], decayed[0],
        "update 1 uses the whole coefficient"
    );
    assert_ne!(constant[1], decayed[1], "update 2 uses two thirds of it");
    let zero = run("zero", &["ppo.ent_coef=0"]);
    let zero_decayed = run(
        "zero-decayed",
        &["ppo.ent_coef=0", "ppo.ent_coef_decay=true"],
    );
    assert_eq!(zero, zero_decayed);
    std::fs::remove_dir_all(&tmp).ok();
}

#[test]
fn eval_overrides_change_the_periodic_evaluations_and_nothing_else() {
    let tmp =
        std::env::temp_dir().join(format!("limbs-eval-overrides-test-{}", std::process::id()));
    std::fs::remove_dir_all(&tmp).ok();
    // Three limbs that train starting as one chain; evaluated as trained or from apart.
    let chains = "env.overrides=[\"episode.num_limbs=3\", \"episode.max_steps=150\", \"episode.start_as_chain=1\"]";
    let common = [
        chains,
        "total_steps=768",
        "eval.every_updates=1",
        "eval.episodes=2",
        "eval.steps=60",
    ];
    let run = |name: &str, extra: &[&str]| {
        let cfg = TrainConfig {
            name: name.into(),
            ..three_limbs(&[&common[..], extra].concat())
        };
        (train(cfg.clone(), &opts(&tmp)).unwrap(), cfg)
    };
    let (as_trained, _) = run("as-trained", &[]);
    let (apart, cfg) = run("apart", &["eval.overrides=[\"episode.start_as_chain=0\"]"]);
    assert_eq!(
        jsonl_rows(&as_trained.dir, "metrics"),
        jsonl_rows(&apart.dir, "metrics"),
        "the evaluations' arena does not touch training"
    );
    let (evals_as_trained, evals_apart) = (
        jsonl_rows(&as_trained.dir, "eval"),
        jsonl_rows(&apart.dir, "eval"),
    );
    assert_eq!(evals_as_trained.len(), 3);
    assert_eq!(evals_apart.len(), 3);
    for (a, b) in evals_as_trained.iter().zip(&evals_apart) {
        assert_ne!(a, b, "chains and limbs apart score differently");
    }
    // The last evaluation is the final weights evaluated from apart, as `limbs eval` would.
    let env_cfg = cfg.env_config().unwrap();
    let from_apart = env_cfg
        .with_overrides(&["episode.start_as_chain=0".into()])
        .unwrap();
    let mut agent = load_model(&apart.dir)
        .unwrap()
        .into_agent(ActionMode::Sampled);
    let spec = EvalSpec {
        episodes: 2,
        steps: 60,
        seed: eval_seed(&cfg),
    };
    let again = evaluate(&mut agent, &from_apart, spec).unwrap().summary();
    let last = apart.final_eval.unwrap();
    assert_eq!(again.normalized_mean, last.normalized_mean);
    assert_eq!(again.mean_assembly_size, last.mean_assembly_size);
    // Tested (`limbs eval`, `limbs record`, the suite) in the evaluations' arena too, on the
    // training scenario and on any other; `--set` still comes last.
    let loaded = load_model(&apart.dir).unwrap();
    assert_eq!(loaded.test_scenario("standup", &[]).unwrap(), from_apart);
    let other = loaded.test_scenario("standup-more", &[]).unwrap();
    assert_eq!(other.episode.start_as_chain, 0.0);
    assert_eq!(other.episode.num_limbs, 3, "env.overrides still apply");
    let set = ["episode.start_as_chain=1".to_string()];
    assert_eq!(
        loaded
            .test_scenario("standup", &set)
            .unwrap()
            .episode
            .start_as_chain,
        1.0
    );
    // A run without eval.overrides is tested from the test scenario's own start too, not
    // from its training start curriculum (which only its periodic evaluations used).
    let trained = load_model(&as_trained.dir).unwrap();
    assert_ne!(env_cfg, from_apart);
    assert_eq!(trained.test_scenario("standup", &[]).unwrap(), from_apart);

    // Overrides that change the body or the limb count, or that do not apply, are refused
    // before training, naming the field, and before a run folder is made for them.
    for bad in [
        "eval.overrides=[\"episode.morphology=chain\"]",
        "eval.overrides=[\"episode.num_limbs=4\"]",
        "eval.overrides=[\"episode.no_such_field=1\"]",
        "eval.overrides=[\"world.friction=-1\"]",
    ] {
        let cfg = TrainConfig {
            name: "refused".into(),
            ..three_limbs(&[chains, bad])
        };
        let err = train(cfg, &opts(&tmp)).unwrap_err().to_string();
        assert!(err.contains("eval.overrides"), "{bad}: {err}");
        assert!(!tmp.join("refused").exists(), "{bad}: a folder was made");
    }
    let cfg = TrainConfig {
        name: "refused".into(),
        ..three_limbs(&["env.overrides=[\"episode.no_such_field=1\"]"])
    };
    let err = train(cfg, &opts(&tmp)).unwrap_err().to_string();
    assert!(err.contains("no_such_field"), "{err}");
    assert!(
        !tmp.join("refused").exists(),
        "a folder was made for a bad env.overrides"
    );
    std::fs::remove_dir_all(&tmp).ok();
}
