//! The training loop, top to bottom: set up the run folder, then repeat
//! collect → advantages → PPO epochs → log → evaluate → checkpoint.
//!
//! Run folder `runs/<name>/`: `config.toml` (resolved), `command.txt` (command line and git
//! revision), `metrics.{csv,jsonl}`, `eval.{csv,jsonl}`, `checkpoint.safetensors` (latest),
//! `final.safetensors`. Curves are drawn by `limbs-report` (the `limbs train` command does
//! so when the run ends).

use std::path::PathBuf;
use std::time::Instant;

use burn::prelude::*;
use indicatif::{ProgressBar, ProgressStyle};
use limbs_policy::{cpu, ActionMode, Agent, Policy, RunningMeanStd};
use limbs_sim::{evaluate, EvalSpec, VecEnv, OBS_DIM};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::checkpoint::{self, CheckpointMeta};
use crate::config::TrainConfig;
use crate::metrics::{EvalRow, Log, UpdateRow};
use crate::reward_scale::RewardScaler;
use crate::rollout::Collector;
use crate::{io_err, ppo, TrainError};

/// Options that are not part of the config.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Parent of run folders. Default `runs`.
    pub runs_dir: PathBuf,
    /// The command line, recorded in `command.txt`.
    pub command_line: String,
    /// Resume from this run folder's `checkpoint.safetensors`.
    pub resume: Option<PathBuf>,
    /// Show a progress bar.
    pub progress: bool,
    /// Stop (after checkpointing) once this many updates are done in total, as if killed
    /// there; the learning-rate schedule still follows `total_steps`. For tests and for
    /// splitting a run into sessions.
    pub stop_after_updates: Option<usize>,
}

/// What a finished run reports.
#[derive(Debug, Clone)]
pub struct RunSummary {
    /// The run folder.
    pub dir: PathBuf,
    /// Env steps done.
    pub global_step: usize,
    /// Wall-clock seconds.
    pub elapsed_s: f64,
    /// The last evaluation.
    pub final_eval: EvalRow,
}

fn git_revision() -> String {
    std::process::Command::new("git")
        .args(["rev-parse", "--short", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into())
}

/// The seed of a run's periodic evaluations: fixed per run, apart from its training streams.
pub fn eval_seed(cfg: &TrainConfig) -> u64 {
    cfg.seed ^ 0xE7A1_0000
}

/// Trains a policy as configured; returns where the run was written.
pub fn train(cfg: TrainConfig, opts: &RunOptions) -> Result<RunSummary, TrainError> {
    cfg.validate()?;
    let env_cfg = cfg.env_config()?;
    let n = env_cfg.episode.num_limbs;
    let device = cpu().autodiff();

    // ---- run folder ----
    let dir = match &opts.resume {
        Some(d) => d.clone(),
        None => opts.runs_dir.join(&cfg.name),
    };
    std::fs::create_dir_all(&dir).map_err(|e| io_err(&dir, e))?;
    let ckpt_path = dir.join("checkpoint.safetensors");

    // ---- state: fresh or resumed ----
    let steps_per_env = cfg.ppo.steps_per_update / cfg.env.num_envs;
    let steps_per_update = steps_per_env * cfg.env.num_envs;
    let num_updates = cfg.total_steps / steps_per_update;
    let mut optim = ppo::optimizer(&cfg.ppo);
    let mut resume_state = None;
    let (mut policy, obs_rms, reward_scaler, mut update, mut global_step, elapsed0) =
        if opts.resume.is_some() {
            let loaded = checkpoint::load(&ckpt_path, &device)?;
            if let Some(bytes) = loaded.optimizer {
                optim = checkpoint::restore_optimizer(optim, bytes, &ckpt_path)?;
            }
            resume_state = loaded.resume;
            let m = loaded.meta;
            // Rows logged after the checkpoint are redone by the resumed run.
            crate::metrics::truncate_after(&dir, "metrics", m.global_step)?;
            crate::metrics::truncate_after(&dir, "eval", m.global_step)?;
            (
                loaded.policy,
                loaded.obs_rms,
                m.reward_scaler,
                m.update,
                m.global_step,
                m.elapsed_s,
            )
        } else {
            std::fs::write(dir.join("config.toml"), cfg.to_toml_string())
                .map_err(|e| io_err(dir.join("config.toml"), e))?;
            let policy = Policy::new(
                cfg.method.kind(),
                &cfg.policy,
                OBS_DIM,
                n,
                cfg.seed,
                &device,
            )?;
            let rows = cfg.env.num_envs * n;
            (
                policy,
                RunningMeanStd::new(OBS_DIM),
                RewardScaler::new(rows, cfg.ppo.gamma),
                0,
                0,
                0.0,
            )
        };
    let cmd = format!(
        "{}\ngit revision: {} (binary built from {})\n",
        opts.command_line,
        git_revision(),
        env!("LIMBS_BUILD_REVISION")
    );
    // A resumed run appends its command to the original one.
    let cmd_path = dir.join("command.txt");
    let cmd = match (&opts.resume, std::fs::read_to_string(&cmd_path)) {
        (Some(_), Ok(before)) => format!("{before}resumed at update {update}: {cmd}"),
        _ => cmd,
    };
    std::fs::write(&cmd_path, &cmd).map_err(|e| io_err(&cmd_path, e))?;
    // Streams derived from (seed, update) so that a resumed run is reproducible too.
    let stream_seed = cfg.seed.wrapping_mul(1_000_003).wrapping_add(update as u64);
    let envs = VecEnv::new(
        env_cfg.clone(),
        cfg.env.num_envs,
        stream_seed,
        cfg.env.threads,
    )?;
    let mut agent = Agent::new(policy.valid(), obs_rms, ActionMode::Sampled);
    agent.set_rng(ChaCha8Rng::seed_from_u64(stream_seed ^ 0x5EED));
    let mut collector = Collector::new(
        envs,
        agent,
        reward_scaler,
        cfg.ppo.scale_rewards,
        cfg.ppo.gamma as f32,
    );
    let mut shuffle_rng = ChaCha8Rng::seed_from_u64(stream_seed ^ 0xBA7C);
    match &resume_state {
        // Exact: rebuild every arena's current episode and restore the random streams.
        Some(r) => {
            collector.restore(&r.collector)?;
            shuffle_rng = r.shuffle_rng.to_rng();
        }
        None if opts.resume.is_some() => eprintln!(
            "note: {} holds no arena state (older format); the resumed run starts fresh episodes",
            ckpt_path.display()
        ),
        None => {}
    }
    let mut log = Log::open(&dir, "metrics")?;
    let mut eval_log = Log::open(&dir, "eval")?;

    let bar = if opts.progress {
        let b = ProgressBar::new(cfg.total_steps as u64);
        b.set_style(
            ProgressStyle::with_template("{bar:30} {pos}/{len} steps  {msg}  ETA {eta}")
                .expect("template"),
        );
        b.set_position(global_step as u64);
        b
    } else {
        ProgressBar::hidden()
    };
    let start = Instant::now();
    let start_step = global_step;
    let mut last_eval = EvalRow::default();
    let eval_mode = if cfg.eval.deterministic {
        ActionMode::Deterministic
    } else {
        ActionMode::Sampled
    };
    let run_eval = |policy: Policy,
                    obs_rms: &RunningMeanStd,
                    global_step: usize|
     -> Result<EvalRow, TrainError> {
        let mut agent = Agent::new(policy, obs_rms.clone(), eval_mode);
        let spec = EvalSpec {
            episodes: cfg.eval.episodes,
            steps: cfg.eval.steps,
            seed: eval_seed(&cfg),
        };
        let s = evaluate(&mut agent, &env_cfg, spec)?.summary();
        Ok(EvalRow {
            global_step,
            score_mean: s.score_mean,
            score_std: s.score_std,
            normalized_mean: s.normalized_mean,
            normalized_std: s.normalized_std,
            mean_assembly_size: s.mean_assembly_size,
        })
    };

    let stop_at = opts
        .stop_after_updates
        .unwrap_or(num_updates)
        .min(num_updates);
    while update < stop_at {
        update += 1;
        // ---- collect ----
        collector.agent.set_policy(policy.valid());
        let ro = collector.collect(steps_per_env)?;
        global_step += steps_per_update;
        // ---- optimise ----
        let frac = 1.0 - (update - 1) as f64 / num_updates as f64;
        let lr = if cfg.ppo.lr_decay {
            cfg.ppo.lr * frac
        } else {
            cfg.ppo.lr
        };
        let (p, stats) = ppo::update(
            policy,
            &mut optim,
            &ro,
            &cfg.ppo,
            lr,
            &mut shuffle_rng,
            &device,
        );
        policy = p;
        // ---- log ----
        let elapsed = start.elapsed().as_secs_f64();
        let sps = (global_step - start_step) as f64 / elapsed.max(1e-9);
        let (score, norm, len) = if ro.finished.is_empty() {
            (None, None, None)
        } else {
            let k = ro.finished.len() as f64;
            (
                Some(ro.finished.iter().map(|s| s.score).sum::<f64>() / k),
                Some(
                    ro.finished
                        .iter()
                        .map(|s| s.normalized_score(env_cfg.task, env_cfg.limb.length))
                        .sum::<f64>()
                        / k,
                ),
                Some(ro.finished.iter().map(|s| s.length as f64).sum::<f64>() / k),
            )
        };
        let envs = collector.envs.envs();
        let mean_size = envs
            .iter()
            .map(|e| e.episode_stats().mean_assembly_size as f64)
            .sum::<f64>()
            / envs.len() as f64;
        let max_size = envs
            .iter()
            .map(|e| e.episode_stats().max_assembly_size)
            .max()
            .unwrap_or(0) as f64;
        let mut by_size = vec![0.0; n];
        for e in envs {
            e.graph().count_limbs_by_assembly_size(&mut by_size);
        }
        by_size
            .iter_mut()
            .for_each(|c| *c /= (envs.len() * n) as f64);
        let raw_reward = envs
            .iter()
            .map(|e| e.rewards().iter().map(|&r| r as f64).sum::<f64>())
            .sum::<f64>()
            / (envs.len() * n) as f64;
        log.write(&UpdateRow {
            global_step,
            update,
            sps,
            episodic_score: score,
            episodic_normalized_score: norm,
            episodic_length: len,
            mean_assembly_size: mean_size,
            max_assembly_size: max_size,
            limbs_by_assembly_size: by_size,
            mean_step_reward: raw_reward,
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
        })?;
        bar.set_position(global_step as u64);
        bar.set_message(format!(
            "{sps:.0} SPS  step reward {raw_reward:.3}  eval {:.3}",
            last_eval.normalized_mean
        ));
        // ---- evaluate and checkpoint ----
        let last = update == num_updates;
        let stopping = update == stop_at;
        if last || (cfg.eval.every_updates > 0 && update % cfg.eval.every_updates == 0) {
            last_eval = run_eval(policy.valid(), collector.agent.obs_rms(), global_step)?;
            eval_log.write(&last_eval)?;
        }
        if last || stopping || (cfg.checkpoint_every > 0 && update % cfg.checkpoint_every == 0) {
            let meta = CheckpointMeta {
                format: "limbs-checkpoint".into(),
                config: cfg.clone(),
                update,
                global_step,
                elapsed_s: elapsed0 + start.elapsed().as_secs_f64(),
                obs_count: collector.agent.obs_rms().count,
                reward_scaler: collector.rewards.clone(),
                resume: None,
            };
            let resume = checkpoint::ResumeState {
                collector: collector.state(),
                shuffle_rng: limbs_sim::RngState::of(&shuffle_rng),
            };
            checkpoint::save(
                &ckpt_path,
                &policy.valid(),
                Some(&optim),
                collector.agent.obs_rms(),
                &meta,
                Some(&resume),
            )?;
            if last {
                checkpoint::save(
                    &dir.join("final.safetensors"),
                    &policy.valid(),
                    None,
                    collector.agent.obs_rms(),
                    &meta,
                    None,
                )?;
            }
        }
    }
    bar.finish_and_clear();
    Ok(RunSummary {
        dir,
        global_step,
        elapsed_s: elapsed0 + start.elapsed().as_secs_f64(),
        final_eval: last_eval,
    })
}
