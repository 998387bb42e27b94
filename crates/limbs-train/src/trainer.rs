//! The training loop, top to bottom: set up the run folder, then repeat
//! collect → advantages → PPO epochs → log → evaluate → checkpoint.
//!
//! Run folder `runs/<name>/`: `config.toml` (resolved), `command.txt` (command line and git
//! revision), `metrics.{csv,jsonl}`, `eval.{csv,jsonl}`, `checkpoint.safetensors` (latest),
//! `final.safetensors`, `best.safetensors` (the weights of the periodic evaluation with the
//! highest mean score so far, the first of equals; the paper reports "the best performing
//! model"), `.lock` (the OS lock a live run holds). Curves are drawn by
//! `limbs-report` (the `limbs train` command does so when the run ends).
//!
//! A fresh run ([`train`]) refuses a folder that holds a run unless told to overwrite it; a
//! resumed one ([`resume`]) takes its config from the checkpoint and refuses an edited
//! `config.toml`; a NaN loss or weight stops the run before anything of the diverged update is
//! written.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use limbs_policy::{cpu, ActionMode, Agent, FlatPolicy, Policy, RunningMeanStd};
use limbs_sim::{evaluate, EvalSpec, VecEnv, OBS_DIM};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::checkpoint::{self, CheckpointMeta};
use crate::config::{PpoConfig, TrainConfig};
use crate::metrics::{EvalRow, Log, UpdateRow};
use crate::optim::RmsProp;
use crate::reward_scale::RewardScaler;
use crate::rollout::Collector;
use crate::run_folder::{self, RunLock};
use crate::{io_err, ppo, TrainError};

/// Called after every update with its logged row, and the evaluation's row when the update
/// ended with one (on the training loop's thread, before the update's checkpoint is written).
/// What a notebook plots and a tuner reports; it cannot change the run.
#[derive(Clone)]
pub struct UpdateObserver(pub Arc<ObserveUpdate>);

/// What an [`UpdateObserver`] calls: the update's logged row, its evaluation's row if any.
pub type ObserveUpdate = dyn Fn(&UpdateRow, Option<&EvalRow>) + Send + Sync;

impl std::fmt::Debug for UpdateObserver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("UpdateObserver")
    }
}

/// Options that are not part of the config.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Parent of run folders. Default `runs`.
    pub runs_dir: PathBuf,
    /// The command line, recorded in `command.txt`.
    pub command_line: String,
    /// A fresh run into a folder that already holds one empties it first (else: an error).
    pub overwrite: bool,
    /// Show a progress bar.
    pub progress: bool,
    /// Stop (after checkpointing) once this many updates are done in total, as if killed
    /// there; the learning-rate schedule still follows `total_steps`. For tests and for
    /// splitting a run into parts.
    pub stop_after_updates: Option<usize>,
    /// Once set (by another thread: a Ctrl-C handler, a notebook's stop button), the run
    /// stops at the end of the update under way, with a checkpoint there, as
    /// `stop_after_updates` stops it: `resume` continues it exactly.
    pub stop: Option<Arc<AtomicBool>>,
    /// Told of every update.
    pub observer: Option<UpdateObserver>,
}

/// What a finished run reports.
#[derive(Debug, Clone)]
pub struct RunSummary {
    /// The run folder.
    pub dir: PathBuf,
    /// The run's config.
    pub config: TrainConfig,
    /// Env steps done.
    pub global_step: usize,
    /// Wall-clock seconds.
    pub elapsed_s: f64,
    /// The last evaluation (`None` when a finished run was resumed and its folder holds
    /// no evaluation log).
    pub final_eval: Option<EvalRow>,
    /// The run was already finished: nothing was trained (a missing or unreadable
    /// `final.safetensors` was written again from the last checkpoint).
    pub already_finished: bool,
    /// The run stopped before `total_steps` (`stop_after_updates` or `stop`), with a
    /// checkpoint that `resume` continues.
    pub stopped_early: bool,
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

/// How long the arenas' other threads spin after each rollout step, waiting for the next
/// ([`VecEnv::with_linger`]; the collector sends them back at the end of the rollout).
/// Between two steps the loop acts on one thread for tens of microseconds, long enough for
/// an idle rayon thread to fall asleep, and waking it again cost about 50 µs a step on this
/// project's 2-vCPU VM (BENCHMARKS.md, "Keeping the second thread awake"). No effect on
/// results, none with one thread.
pub const ROLLOUT_LINGER: std::time::Duration = std::time::Duration::from_millis(1);

/// The seed of a run's periodic evaluations: fixed per run, apart from its training streams.
pub fn eval_seed(cfg: &TrainConfig) -> u64 {
    cfg.seed ^ 0xE7A1_0000
}

/// Where a run starts from.
enum Start {
    /// A new run of this config, in its training arena (`TrainConfig::env_config`).
    Fresh(Box<TrainConfig>, Box<limbs_sim::EnvConfig>),
    /// The checkpoint of the run folder being resumed.
    Resumed(Box<checkpoint::Loaded>),
}

/// Why an update's result cannot be kept, if it cannot: a loss or a weight that is NaN or
/// infinite (a diverged update, which the trainer stops at before logging or saving it).
pub fn divergence(stats: &ppo::UpdateStats, policy: &FlatPolicy) -> Option<String> {
    let losses = [
        ("policy loss", stats.policy_loss),
        ("value loss", stats.value_loss),
        ("entropy", stats.entropy),
        ("approximate KL", stats.approx_kl),
    ];
    if let Some((name, v)) = losses.iter().find(|(_, v)| !v.is_finite()) {
        return Some(format!("the {name} is {v}"));
    }
    policy
        .first_non_finite()
        .map(|w| format!("policy weight `{w}` is not finite"))
}

/// Trains a policy as configured into `<runs_dir>/<name>`, which must be empty or absent
/// (or `opts.overwrite`); returns where the run was written.
pub fn train(cfg: TrainConfig, opts: &RunOptions) -> Result<RunSummary, TrainError> {
    cfg.validate()?;
    // Every scenario override must apply before a run folder is claimed for it.
    let env_cfg = cfg.env_config()?;
    cfg.eval_env_config(&env_cfg)?;
    let dir = opts.runs_dir.join(&cfg.name);
    let lock = run_folder::claim_fresh(&dir, opts.overwrite)?;
    run(Start::Fresh(Box::new(cfg), Box::new(env_cfg)), lock, opts)
}

/// Continues the run in folder `dir` from its `checkpoint.safetensors`, with the config
/// stored there (the folder's `config.toml` must still say the same). A finished run is
/// not trained again; its `final.safetensors` is rewritten if it is missing or unreadable.
pub fn resume(dir: &Path, opts: &RunOptions) -> Result<RunSummary, TrainError> {
    if !dir.is_dir() {
        return Err(TrainError::RunFolder {
            path: dir.display().to_string(),
            message: "no such folder: nothing to resume".into(),
        });
    }
    let lock = run_folder::lock(dir)?;
    let ckpt_path = dir.join("checkpoint.safetensors");
    if !ckpt_path.exists() {
        let message = if dir.join("final.safetensors").exists() {
            "holds a finished model (final.safetensors) but no checkpoint.safetensors: nothing to resume"
        } else {
            "holds no checkpoint.safetensors: nothing to resume (the run stopped before its first checkpoint; start it again with --overwrite)"
        };
        return Err(TrainError::RunFolder {
            path: dir.display().to_string(),
            message: message.into(),
        });
    }
    let loaded = checkpoint::load(&ckpt_path, &cpu())?;
    run_folder::check_resumed_config(dir, &loaded.meta.config)?;
    run(Start::Resumed(Box::new(loaded)), lock, opts)
}

/// The rows of the folder's evaluation log (none without one).
fn logged_evals(dir: &Path) -> Result<Vec<EvalRow>, TrainError> {
    let path = dir.join("eval.jsonl");
    if !path.exists() {
        return Ok(Vec::new());
    }
    crate::metrics::read_eval_log(&path)
}

/// The last row of the folder's evaluation log, if any.
fn last_logged_eval(dir: &Path) -> Result<Option<EvalRow>, TrainError> {
    Ok(logged_evals(dir)?.pop())
}

/// Writes a weights-only file (`final.safetensors`, `best.safetensors`): the policy and the
/// observation normaliser, no optimiser or resume state.
fn save_weights(
    path: &Path,
    policy: &FlatPolicy,
    collector: &Collector,
    meta: &CheckpointMeta,
) -> Result<(), TrainError> {
    checkpoint::save(path, policy, None, collector.agent.obs_rms(), meta, None)
}

impl CheckpointMeta {
    /// What a checkpoint written after `update` updates (`global_step` env steps,
    /// `elapsed_s` seconds of training in all) records of the run.
    fn of_run(
        cfg: &TrainConfig,
        env_cfg: &limbs_sim::EnvConfig,
        update: usize,
        global_step: usize,
        elapsed_s: f64,
        collector: &Collector,
    ) -> Self {
        CheckpointMeta {
            format: "limbs-checkpoint".into(),
            config: cfg.clone(),
            update,
            global_step,
            elapsed_s,
            obs_count: collector.agent.obs_rms().count,
            reward_scaler: collector.rewards.clone(),
            scenario: Some(env_cfg.clone()),
            checksum: None,
            resume: None,
        }
    }
}

/// The highest mean score in the folder's evaluation log (`-inf` without one): what a
/// resumed run's next evaluation must beat to replace `best.safetensors`.
fn best_logged_score(dir: &Path) -> Result<f64, TrainError> {
    Ok(logged_evals(dir)?
        .iter()
        .map(|r| r.score_mean)
        .fold(f64::NEG_INFINITY, f64::max))
}

/// A finished run resumed: writes `final.safetensors` again from the last checkpoint when
/// it is missing or unreadable, and reports the logged evaluation.
fn finish_again(dir: &Path, loaded: &checkpoint::Loaded) -> Result<RunSummary, TrainError> {
    let final_path = dir.join("final.safetensors");
    if checkpoint::load(&final_path, &cpu()).is_err() {
        eprintln!(
            "note: {} is missing or unreadable; writing it again from the last checkpoint",
            final_path.display()
        );
        let mut meta = loaded.meta.clone();
        meta.resume = None;
        checkpoint::save(
            &final_path,
            &FlatPolicy::from_policy(&loaded.policy),
            None,
            &loaded.obs_rms,
            &meta,
            None,
        )?;
    }
    Ok(RunSummary {
        dir: dir.to_path_buf(),
        config: loaded.meta.config.clone(),
        global_step: loaded.meta.global_step,
        elapsed_s: loaded.meta.elapsed_s,
        final_eval: last_logged_eval(dir)?,
        already_finished: true,
        stopped_early: false,
    })
}

/// The run itself: from `start`, in the folder `lock` holds.
fn run(start: Start, lock: RunLock, opts: &RunOptions) -> Result<RunSummary, TrainError> {
    let dir = lock.dir().to_path_buf();
    let resumed = matches!(start, Start::Resumed(_));
    let (cfg, env_cfg) = match &start {
        Start::Fresh(c, e) => ((**c).clone(), (**e).clone()),
        Start::Resumed(l) => (l.meta.config.clone(), l.training_scenario()?),
    };
    let eval_cfg = cfg.eval_env_config(&env_cfg)?;
    let n = env_cfg.episode.num_limbs;
    let ckpt_path = dir.join("checkpoint.safetensors");

    // ---- state: fresh or resumed ----
    let steps_per_env = cfg.ppo.steps_per_update / cfg.env.num_envs;
    let steps_per_update = steps_per_env * cfg.env.num_envs;
    let num_updates = cfg.total_steps / steps_per_update;
    let mut resume_state = None;
    let mut saved_optimizer = None;
    let (mut policy, obs_rms, reward_scaler, mut update, mut global_step, elapsed0) = match start {
        Start::Resumed(loaded) => {
            if loaded.meta.update >= num_updates {
                return finish_again(&dir, &loaded);
            }
            let loaded = *loaded;
            saved_optimizer = loaded.optimizer.map(|o| (o, loaded.policy.clone()));
            resume_state = loaded.resume;
            let m = loaded.meta;
            // Rows logged after the checkpoint are redone by the resumed run.
            crate::metrics::truncate_after(&dir, "metrics", m.global_step)?;
            crate::metrics::truncate_after(&dir, "eval", m.global_step)?;
            (
                FlatPolicy::from_policy(&loaded.policy),
                loaded.obs_rms,
                m.reward_scaler,
                m.update,
                m.global_step,
                m.elapsed_s,
            )
        }
        Start::Fresh(..) => {
            let path = dir.join("config.toml");
            limbs_sim::files::write_bytes_atomic(&path, cfg.to_toml_string().as_bytes())
                .map_err(|e| io_err(&path, e))?;
            let policy = Policy::new(cfg.method.kind(), &cfg.policy, OBS_DIM, n, cfg.seed, &cpu())?;
            let rows = cfg.env.num_envs * n;
            (
                FlatPolicy::from_policy(&policy),
                RunningMeanStd::new(OBS_DIM),
                RewardScaler::new(rows, cfg.ppo.gamma),
                0,
                0,
                0.0,
            )
        }
    };
    let mut last_checkpoint = (update > 0).then_some(update);
    let cmd = format!(
        "{}\ngit revision: {} (binary built from {})\n",
        opts.command_line,
        git_revision(),
        env!("LIMBS_BUILD_REVISION")
    );
    // A resumed run appends its command to the original one.
    let cmd_path = dir.join("command.txt");
    let cmd = match (resumed, crate::read_config_text(&cmd_path)) {
        (true, Ok(before)) => format!("{before}resumed at update {update}: {cmd}"),
        _ => cmd,
    };
    limbs_sim::files::write_bytes_atomic(&cmd_path, cmd.as_bytes())
        .map_err(|e| io_err(&cmd_path, e))?;
    // Streams derived from (seed, update) so that a resumed run is reproducible too.
    let stream_seed = cfg.seed.wrapping_mul(1_000_003).wrapping_add(update as u64);
    let envs = VecEnv::new(
        env_cfg.clone(),
        cfg.env.num_envs,
        stream_seed,
        cfg.env.threads,
    )?
    .with_linger(ROLLOUT_LINGER);
    let mut optim = RmsProp::new(&cfg.ppo, &policy.layout);
    if let Some((saved, burn_policy)) = &saved_optimizer {
        checkpoint::restore_optimizer(&mut optim, saved, burn_policy, &ckpt_path)?;
    }
    let mut agent = Agent::new(policy.clone(), obs_rms, ActionMode::Sampled);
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
        None if resumed => eprintln!(
            "note: {} holds no arena state (older format); the resumed run starts fresh episodes",
            ckpt_path.display()
        ),
        None => {}
    }
    let mut log = Log::open(&dir, "metrics")?;
    // Read after the resume truncated the log to the checkpoint: an evaluation redone by the
    // resumed run scores what it scored before (the run is deterministic), so it writes the
    // same `best.safetensors` again.
    let mut best_score = best_logged_score(&dir)?;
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
    let mut last_eval = None;
    let eval_mode = if cfg.eval.deterministic {
        ActionMode::Deterministic
    } else {
        ActionMode::Sampled
    };
    let run_eval = |policy: FlatPolicy,
                    obs_rms: &RunningMeanStd,
                    global_step: usize|
     -> Result<EvalRow, TrainError> {
        let mut agent = Agent::new(policy, obs_rms.clone(), eval_mode);
        let spec = EvalSpec {
            episodes: cfg.eval.episodes,
            steps: cfg.eval.steps,
            seed: eval_seed(&cfg),
        };
        let r = evaluate(&mut agent, &eval_cfg, spec)?;
        if r.unstable > 0 {
            eprintln!(
                "warning: {} of {} evaluation episodes at step {global_step} ended unstable (the guard rails fired)",
                r.unstable, spec.episodes
            );
        }
        let s = r.summary();
        Ok(EvalRow {
            unstable_episodes: r.unstable,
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
    let stop_requested = || {
        opts.stop
            .as_ref()
            .is_some_and(|s| s.load(Ordering::Relaxed))
    };
    // The arenas' pool (none with one thread) runs the whole loop: the rollout steps on it
    // and the update's shards fork on it, so the process has exactly `env.threads` busy
    // threads. The same results either way.
    let pool = collector.envs.thread_pool();
    let mut train_loop = || -> Result<(), TrainError> {
        while update < stop_at {
            update += 1;
            // ---- collect ----
            collector.agent.set_parameters(&policy.values);
            let ro = collector.collect(steps_per_env)?;
            global_step += steps_per_update;
            // ---- optimise ----
            let frac = 1.0 - (update - 1) as f64 / num_updates as f64;
            let lr = if cfg.ppo.lr_decay {
                cfg.ppo.lr * frac
            } else {
                cfg.ppo.lr
            };
            let decayed;
            let ppo_cfg = if cfg.ppo.ent_coef_decay {
                decayed = PpoConfig {
                    ent_coef: cfg.ppo.ent_coef * frac,
                    ..cfg.ppo.clone()
                };
                &decayed
            } else {
                &cfg.ppo
            };
            let stats = ppo::update(
                &mut policy,
                &mut optim,
                &ro,
                ppo_cfg,
                lr,
                &mut shuffle_rng,
                pool.as_deref(),
            );
            // ---- stop a diverged run before anything of it is written ----
            if let Some(what) = divergence(&stats, &policy) {
                bar.finish_and_clear();
                return Err(TrainError::Diverged {
                    update,
                    what,
                    last_checkpoint,
                });
            }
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
            collector.recycle(ro);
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
            let logged = UpdateRow {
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
            };
            log.write(&logged)?;
            bar.set_position(global_step as u64);
            bar.set_message(format!(
                "{sps:.0} SPS  step reward {raw_reward:.3}  eval {:.3}",
                last_eval
                    .as_ref()
                    .map_or(f64::NAN, |e: &EvalRow| e.normalized_mean)
            ));
            // ---- evaluate and checkpoint ----
            // What a file written now records of the run (its clock read when it is written).
            let meta_now = |collector: &Collector| {
                let elapsed_s = elapsed0 + start.elapsed().as_secs_f64();
                CheckpointMeta::of_run(&cfg, &env_cfg, update, global_step, elapsed_s, collector)
            };
            let last = update == num_updates;
            let mut evaluated = None;
            if last || (cfg.eval.every_updates > 0 && update % cfg.eval.every_updates == 0) {
                let row = run_eval(policy.clone(), collector.agent.obs_rms(), global_step)?;
                eval_log.write(&row)?;
                if row.score_mean > best_score {
                    best_score = row.score_mean;
                    let meta = meta_now(&collector);
                    save_weights(&dir.join("best.safetensors"), &policy, &collector, &meta)?;
                }
                evaluated = Some(row.clone());
                last_eval = Some(row);
            }
            if let Some(observer) = &opts.observer {
                (observer.0)(&logged, evaluated.as_ref());
            }
            // After the observer: a stop it asks for takes effect at this update.
            let stopping = update == stop_at || stop_requested();
            if last || stopping || (cfg.checkpoint_every > 0 && update % cfg.checkpoint_every == 0)
            {
                let meta = meta_now(&collector);
                let resume = checkpoint::ResumeState {
                    collector: collector.state(),
                    shuffle_rng: limbs_sim::RngState::of(&shuffle_rng),
                };
                checkpoint::save(
                    &ckpt_path,
                    &policy,
                    Some(&optim),
                    collector.agent.obs_rms(),
                    &meta,
                    Some(&resume),
                )?;
                last_checkpoint = Some(update);
                if last {
                    save_weights(&dir.join("final.safetensors"), &policy, &collector, &meta)?;
                }
            }
            if stopping {
                break;
            }
        }
        Ok(())
    };
    match &pool {
        Some(pool) => pool.install(train_loop)?,
        None => train_loop()?,
    }
    bar.finish_and_clear();
    drop(lock);
    Ok(RunSummary {
        dir,
        config: cfg.clone(),
        global_step,
        elapsed_s: elapsed0 + start.elapsed().as_secs_f64(),
        final_eval: last_eval,
        already_finished: false,
        stopped_early: update < num_updates,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_nan_loss_or_weight_is_divergence() {
        let cfg = TrainConfig::default();
        let mut policy = FlatPolicy::from_policy(
            &Policy::new(cfg.method.kind(), &cfg.policy, OBS_DIM, 6, 0, &cpu()).unwrap(),
        );
        let fine = ppo::UpdateStats::default();
        assert_eq!(divergence(&fine, &policy), None);
        let nan_loss = ppo::UpdateStats {
            value_loss: f64::NAN,
            ..fine
        };
        assert_eq!(
            divergence(&nan_loss, &policy).unwrap(),
            "the value loss is NaN"
        );
        let s = policy.layout.log_std;
        policy.values[s + 1] = f32::INFINITY;
        let e = divergence(&fine, &policy).unwrap();
        assert!(e.contains("log_std"), "{e}");
    }
}
