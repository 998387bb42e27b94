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
use limbs_policy::{ActionMode, Agent, FlatPolicy, RunningMeanStd};
use limbs_sim::evaluation::evaluate_from;
use limbs_sim::{EvalSpec, VecEnv, OBS_DIM};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::checkpoint::{self, CheckpointMeta};
use crate::config::TrainConfig;
use crate::curriculum;
use crate::metrics::{ArenaMeans, EpisodeMeans, EvalRow, Log, UpdateRow};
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
/// project's 2-vCPU machine (BENCHMARKS.md as of commit 9ee14cf, "Keeping the second thread
/// awake"). No effect on results, none with one thread.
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
    let loaded = checkpoint::load(&ckpt_path)?;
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
    if checkpoint::load(&final_path).is_err() {
        eprintln!(
            "note: {} is missing or unreadable; writing it again from the last checkpoint",
            final_path.display()
        );
        let mut meta = loaded.meta.clone();
        meta.resume = None;
        checkpoint::save(
            &final_path,
            &loaded.policy,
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

/// The run itself, read top to bottom: from `start`, in the folder `lock` holds, repeat
/// collect → optimise → log → evaluate → checkpoint until the run's end or its stop.
fn run(start: Start, lock: RunLock, opts: &RunOptions) -> Result<RunSummary, TrainError> {
    let mut run = match Run::open(start, lock.dir(), opts)? {
        Opened::Finished(summary) => return Ok(*summary),
        Opened::Ready(run) => run,
    };
    let stop_at = opts
        .stop_after_updates
        .unwrap_or(run.num_updates)
        .min(run.num_updates);
    // The arenas' pool (none with one thread) runs the whole loop: the rollout steps on it
    // and the update's shards fork on it, so the process has exactly `env.threads` busy
    // threads. The same results either way.
    let pool = run.collector.envs.thread_pool();
    let mut train_loop = || -> Result<(), TrainError> {
        while run.update < stop_at {
            let rollout = run.collect()?;
            let (stats, lr) = run.optimise(&rollout, pool.as_deref())?;
            let logged = run.log(rollout, &stats, lr)?;
            let evaluated = run.evaluate_if_due()?;
            if let Some(observer) = &opts.observer {
                (observer.0)(&logged, evaluated.as_ref());
            }
            // After the observer: a stop it asks for takes effect at this update.
            let stopping = run.update == stop_at || opts.stop_requested();
            run.checkpoint_if_due(stopping)?;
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
    run.bar.finish_and_clear();
    drop(lock);
    Ok(run.summary())
}

impl RunOptions {
    /// Whether [`RunOptions::stop`] is set.
    fn stop_requested(&self) -> bool {
        self.stop
            .as_ref()
            .is_some_and(|s| s.load(Ordering::Relaxed))
    }
}

/// What opening a run folder gives: a run to train, or a finished one's summary.
enum Opened {
    /// The run was already finished (its `final.safetensors` rewritten if need be).
    Finished(Box<RunSummary>),
    /// A run ready for its next update.
    Ready(Box<Run>),
}

/// Everything a run carries from one update to the next.
struct Run {
    dir: PathBuf,
    cfg: TrainConfig,
    /// The training arena.
    env_cfg: limbs_sim::EnvConfig,
    /// The periodic evaluations' arena.
    eval_cfg: limbs_sim::EnvConfig,
    policy: FlatPolicy,
    optim: RmsProp,
    collector: Collector,
    shuffle_rng: ChaCha8Rng,
    log: Log,
    eval_log: Log,
    bar: ProgressBar,
    /// Updates done so far (the one under way counted once `collect` starts it).
    update: usize,
    num_updates: usize,
    /// Steps each arena takes per update, and all arenas' together.
    steps_per_env: usize,
    steps_per_update: usize,
    global_step: usize,
    /// Training seconds before this process's part, the clock of this part, and the env
    /// step it started at.
    elapsed0: f64,
    start: Instant,
    start_step: usize,
    /// The highest mean evaluation score so far (`best.safetensors`).
    best_score: f64,
    last_eval: Option<EvalRow>,
    last_checkpoint: Option<usize>,
}

impl Run {
    /// Sets up the run in `dir` from `start`: its state (fresh, or the checkpoint's), its
    /// `config.toml` and `command.txt`, the arenas, the optimiser, the logs.
    fn open(start: Start, dir: &Path, opts: &RunOptions) -> Result<Opened, TrainError> {
        let dir = dir.to_path_buf();
        let resumed = matches!(start, Start::Resumed(_));
        let (cfg, env_cfg) = match &start {
            Start::Fresh(c, e) => ((**c).clone(), (**e).clone()),
            Start::Resumed(l) => (l.meta.config.clone(), l.training_scenario()?),
        };
        let eval_cfg = cfg.eval_env_config(&env_cfg)?;
        let n = env_cfg.episode.num_limbs;
        let ckpt_path = dir.join("checkpoint.safetensors");
        let steps_per_env = cfg.ppo.steps_per_update / cfg.env.num_envs;
        let steps_per_update = steps_per_env * cfg.env.num_envs;
        let num_updates = cfg.total_steps / steps_per_update;

        // ---- state: fresh or resumed ----
        let mut resume_state = None;
        let mut saved_optimizer = None;
        let (policy, obs_rms, reward_scaler, update, global_step, elapsed0) = match start {
            Start::Resumed(loaded) => {
                if loaded.meta.update >= num_updates {
                    return Ok(Opened::Finished(Box::new(finish_again(&dir, &loaded)?)));
                }
                let loaded = *loaded;
                saved_optimizer = loaded.optimizer;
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
            }
            Start::Fresh(..) => {
                let path = dir.join("config.toml");
                limbs_sim::files::write_bytes_atomic(&path, cfg.to_toml_string().as_bytes())
                    .map_err(|e| io_err(&path, e))?;
                let policy = FlatPolicy::new(cfg.method.kind(), &cfg.policy, OBS_DIM, n, cfg.seed)?;
                let rows = cfg.env.num_envs * n;
                (
                    policy,
                    RunningMeanStd::new(OBS_DIM),
                    RewardScaler::new(rows, cfg.ppo.gamma),
                    0,
                    0,
                    0.0,
                )
            }
        };
        write_command(&dir, opts, resumed, update)?;
        // Streams derived from (seed, update) so that a resumed run is reproducible too.
        let stream_seed = cfg.seed.wrapping_mul(1_000_003).wrapping_add(update as u64);
        let envs = VecEnv::with_start(
            env_cfg.clone(),
            cfg.env.num_envs,
            stream_seed,
            cfg.env.threads,
            curriculum::start_for(&env_cfg),
        )?
        .with_linger(ROLLOUT_LINGER);
        let mut optim = RmsProp::new(&cfg.ppo, &policy.layout);
        if let Some(saved) = &saved_optimizer {
            checkpoint::restore_optimizer(&mut optim, saved, &policy.layout, &ckpt_path)?;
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
        let log = Log::open(&dir, "metrics")?;
        // Read after the resume truncated the log to the checkpoint: an evaluation redone by
        // the resumed run scores what it scored before (the run is deterministic), so it
        // writes the same `best.safetensors` again.
        let best_score = best_logged_score(&dir)?;
        let eval_log = Log::open(&dir, "eval")?;
        let bar = progress_bar(opts.progress, cfg.total_steps, global_step);
        Ok(Opened::Ready(Box::new(Run {
            dir,
            env_cfg,
            eval_cfg,
            policy,
            optim,
            collector,
            shuffle_rng,
            log,
            eval_log,
            bar,
            update,
            num_updates,
            steps_per_env,
            steps_per_update,
            global_step,
            elapsed0,
            start: Instant::now(),
            start_step: global_step,
            best_score,
            last_eval: None,
            last_checkpoint: (update > 0).then_some(update),
            cfg,
        })))
    }

    /// Starts the next update and collects its rollout with the current weights.
    fn collect(&mut self) -> Result<crate::rollout::Rollout, TrainError> {
        self.update += 1;
        self.collector.agent.set_parameters(&self.policy.values);
        let rollout = self.collector.collect(self.steps_per_env)?;
        self.global_step += self.steps_per_update;
        Ok(rollout)
    }

    /// The PPO epochs on `rollout` at this update's point of the schedules; returns their
    /// stats and the learning rate. A diverged update stops the run before anything of it
    /// is written.
    fn optimise(
        &mut self,
        rollout: &crate::rollout::Rollout,
        pool: Option<&rayon::ThreadPool>,
    ) -> Result<(ppo::UpdateStats, f64), TrainError> {
        let (lr, ppo_cfg) = self.cfg.ppo.scheduled(self.update, self.num_updates);
        let stats = ppo::update(
            &mut self.policy,
            &mut self.optim,
            rollout,
            &ppo_cfg,
            lr,
            &mut self.shuffle_rng,
            pool,
        );
        if let Some(what) = divergence(&stats, &self.policy) {
            self.bar.finish_and_clear();
            return Err(TrainError::Diverged {
                update: self.update,
                what,
                last_checkpoint: self.last_checkpoint,
            });
        }
        Ok((stats, lr))
    }

    /// Writes the update's row to `metrics.{csv,jsonl}` (and the progress bar) and returns
    /// it; the rollout's buffers go back to the collector.
    fn log(
        &mut self,
        rollout: crate::rollout::Rollout,
        stats: &ppo::UpdateStats,
        lr: f64,
    ) -> Result<UpdateRow, TrainError> {
        let elapsed = self.start.elapsed().as_secs_f64();
        let sps = (self.global_step - self.start_step) as f64 / elapsed.max(1e-9);
        let task = (self.env_cfg.task, self.env_cfg.limb.length);
        let episodes = EpisodeMeans::of(&rollout.finished, task);
        self.collector.recycle(rollout);
        let arenas = ArenaMeans::of(self.collector.envs.envs());
        let logged = UpdateRow::of_update(
            (self.global_step, self.update, sps, lr),
            &episodes,
            arenas,
            stats,
        );
        self.log.write(&logged)?;
        self.bar.set_position(self.global_step as u64);
        self.bar.set_message(format!(
            "{sps:.0} SPS  step reward {:.3}  eval {:.3}",
            logged.mean_step_reward,
            self.last_eval
                .as_ref()
                .map_or(f64::NAN, |e: &EvalRow| e.normalized_mean)
        ));
        Ok(logged)
    }

    /// What a file written now records of the run (its clock read when it is written).
    fn meta_now(&self) -> CheckpointMeta {
        let elapsed_s = self.elapsed0 + self.start.elapsed().as_secs_f64();
        CheckpointMeta::of_run(
            &self.cfg,
            &self.env_cfg,
            self.update,
            self.global_step,
            elapsed_s,
            &self.collector,
        )
    }

    /// The periodic evaluation, when this update is due one (every `eval.every_updates`,
    /// and the last): logged to `eval.{csv,jsonl}`, its weights to `best.safetensors` when
    /// it beats every earlier one.
    fn evaluate_if_due(&mut self) -> Result<Option<EvalRow>, TrainError> {
        let every = self.cfg.eval.every_updates;
        let last = self.update == self.num_updates;
        if !(last || (every > 0 && self.update.is_multiple_of(every))) {
            return Ok(None);
        }
        let row = self.evaluate()?;
        self.eval_log.write(&row)?;
        if row.score_mean > self.best_score {
            self.best_score = row.score_mean;
            let meta = self.meta_now();
            let path = self.dir.join("best.safetensors");
            save_weights(&path, &self.policy, &self.collector, &meta)?;
        }
        self.last_eval = Some(row.clone());
        Ok(Some(row))
    }

    /// The current weights on the evaluation arena (`eval.episodes` episodes from the
    /// run's evaluation seed).
    fn evaluate(&self) -> Result<EvalRow, TrainError> {
        let mode = if self.cfg.eval.deterministic {
            ActionMode::Deterministic
        } else {
            ActionMode::Sampled
        };
        let obs_rms = self.collector.agent.obs_rms().clone();
        let mut agent = Agent::new(self.policy.clone(), obs_rms, mode);
        let spec = EvalSpec {
            episodes: self.cfg.eval.episodes,
            steps: self.cfg.eval.steps,
            seed: eval_seed(&self.cfg),
        };
        let start = curriculum::start_for(&self.eval_cfg);
        let r = evaluate_from(&mut agent, &self.eval_cfg, &start, spec)?;
        if r.unstable > 0 {
            eprintln!(
                "warning: {} of {} evaluation episodes at step {} ended unstable (the guard rails fired)",
                r.unstable, spec.episodes, self.global_step
            );
        }
        let s = r.summary();
        Ok(EvalRow {
            unstable_episodes: r.unstable,
            global_step: self.global_step,
            score_mean: s.score_mean,
            score_std: s.score_std,
            normalized_mean: s.normalized_mean,
            normalized_std: s.normalized_std,
            mean_assembly_size: s.mean_assembly_size,
        })
    }

    /// `checkpoint.safetensors` when due (every `checkpoint_every` updates, at a stop and
    /// at the end), and `final.safetensors` at the end.
    fn checkpoint_if_due(&mut self, stopping: bool) -> Result<(), TrainError> {
        let every = self.cfg.checkpoint_every;
        let last = self.update == self.num_updates;
        if !(last || stopping || (every > 0 && self.update.is_multiple_of(every))) {
            return Ok(());
        }
        let meta = self.meta_now();
        let resume = checkpoint::ResumeState {
            collector: self.collector.state(),
            shuffle_rng: limbs_sim::RngState::of(&self.shuffle_rng),
        };
        let path = self.dir.join("checkpoint.safetensors");
        let obs_rms = self.collector.agent.obs_rms();
        let optim = Some(&self.optim);
        checkpoint::save(&path, &self.policy, optim, obs_rms, &meta, Some(&resume))?;
        self.last_checkpoint = Some(self.update);
        if last {
            let path = self.dir.join("final.safetensors");
            save_weights(&path, &self.policy, &self.collector, &meta)?;
        }
        Ok(())
    }

    /// What the run reports at its end (or its stop).
    fn summary(self) -> RunSummary {
        RunSummary {
            dir: self.dir,
            elapsed_s: self.elapsed0 + self.start.elapsed().as_secs_f64(),
            global_step: self.global_step,
            final_eval: self.last_eval,
            already_finished: false,
            stopped_early: self.update < self.num_updates,
            config: self.cfg,
        }
    }
}

/// Writes the run's `command.txt`: the command line and the revisions (a resumed run
/// appends its own to the original's).
fn write_command(
    dir: &Path,
    opts: &RunOptions,
    resumed: bool,
    update: usize,
) -> Result<(), TrainError> {
    let cmd = format!(
        "{}\ngit revision: {} (binary built from {})\n",
        opts.command_line,
        git_revision(),
        env!("LIMBS_BUILD_REVISION")
    );
    let path = dir.join("command.txt");
    let cmd = match (resumed, crate::read_config_text(&path)) {
        (true, Ok(before)) => format!("{before}resumed at update {update}: {cmd}"),
        _ => cmd,
    };
    limbs_sim::files::write_bytes_atomic(&path, cmd.as_bytes()).map_err(|e| io_err(&path, e))
}

/// The training progress bar (hidden unless `shown`), at `position` of `total` env steps.
fn progress_bar(shown: bool, total: usize, position: usize) -> ProgressBar {
    if !shown {
        return ProgressBar::hidden();
    }
    let b = ProgressBar::new(total as u64);
    b.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} steps  {msg}  ETA {eta}")
            .expect("template"),
    );
    b.set_position(position as u64);
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_nan_loss_or_weight_is_divergence() {
        let cfg = TrainConfig::default();
        let mut policy = FlatPolicy::new(cfg.method.kind(), &cfg.policy, OBS_DIM, 6, 0).unwrap();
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
