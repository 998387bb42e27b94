//! Evaluating a controller: N episodes of a scenario stepped together in a [`VecEnv`],
//! scored as the arena counts them (sum over steps of the mean reward over limbs). One
//! unroll for every kind of controller — a trained agent, the scripted PD law, random
//! actions — used by `limbs eval`, the trainer's periodic evaluation and the suite.

use std::sync::Arc;

use serde::Serialize;

use crate::controllers::{check_limb_count, Controller};
use crate::{EnvConfig, EpisodeStart, LimbAction, PaperStart, SimResult, VecEnv};

/// What an evaluation runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EvalSpec {
    /// Number of episodes (stepped together, one arena each).
    pub episodes: usize,
    /// Steps per episode (the paper's test length is 1200).
    pub steps: usize,
    /// Seed of the batch: arena k starts from [`crate::vec_env::env_seed`]`(seed, k)` and
    /// the controller's own stream from [`Controller::reset`]`(seed)`.
    pub seed: u64,
}

/// The most episodes one evaluation runs: they are stepped together, one arena each, so
/// this bounds its memory (the paper tests on 50).
pub const MAX_EVAL_EPISODES: usize = crate::vec_env::MAX_ENVS;

impl EvalSpec {
    /// Checks the episode count (1..=[`MAX_EVAL_EPISODES`]) and the episode length
    /// (1..=[`crate::config::MAX_EPISODE_STEPS`]); the error names the field.
    pub fn validate(&self) -> SimResult<()> {
        if !(1..=MAX_EVAL_EPISODES).contains(&self.episodes) {
            return Err(crate::SimError::invalid(
                "episodes",
                self.episodes,
                &format!("an integer in 1..={MAX_EVAL_EPISODES}"),
            ));
        }
        let max = crate::config::MAX_EPISODE_STEPS;
        if !(1..=max).contains(&self.steps) {
            return Err(crate::SimError::invalid(
                "steps",
                self.steps,
                &format!("an integer in 1..={max} (steps per episode)"),
            ));
        }
        Ok(())
    }
}

/// Result of an evaluation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalResult {
    /// Raw score of each episode (the task's units), in the order the episodes ended.
    pub scores: Vec<f64>,
    /// Normalised score of each episode (limb lengths).
    pub normalized: Vec<f64>,
    /// Mean assembly size over each episode.
    pub assembly_sizes: Vec<f64>,
    /// Entry `k - 1`: the fraction of limb-steps (every limb at every step of every
    /// episode, before its action) spent in an assembly of `k` limbs.
    pub limbs_by_assembly_size: Vec<f64>,
    /// Episodes ended by the guard rails.
    pub unstable: usize,
}

/// Mean and population standard deviation (0 and 0 for no values).
pub fn mean_std(xs: &[f64]) -> (f64, f64) {
    let n = xs.len().max(1) as f64;
    let m = xs.iter().sum::<f64>() / n;
    (
        m,
        (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt(),
    )
}

/// Summary of an [`EvalResult`]: means and spreads over its episodes.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct EvalSummary {
    /// Mean raw score.
    pub score_mean: f64,
    /// Standard deviation of the raw score over episodes.
    pub score_std: f64,
    /// Mean normalised score (limb lengths).
    pub normalized_mean: f64,
    /// Standard deviation of the normalised score over episodes.
    pub normalized_std: f64,
    /// Mean over episodes of the mean assembly size.
    pub mean_assembly_size: f64,
}

impl EvalResult {
    /// Means and spreads over the episodes.
    pub fn summary(&self) -> EvalSummary {
        let (score_mean, score_std) = mean_std(&self.scores);
        let (normalized_mean, normalized_std) = mean_std(&self.normalized);
        EvalSummary {
            score_mean,
            score_std,
            normalized_mean,
            normalized_std,
            mean_assembly_size: mean_std(&self.assembly_sizes).0,
        }
    }
}

/// The episodes of an evaluation as they start, before any action: `spec.episodes` arenas
/// of `env_cfg` with episodes of `spec.steps` steps, arena k seeded as
/// [`crate::vec_env::env_seed`]`(spec.seed, k)`, on one thread. What [`evaluate`] steps
/// (and what a check of the test protocol's first frames reads).
pub fn start_episodes(env_cfg: &EnvConfig, spec: EvalSpec) -> SimResult<VecEnv> {
    start_episodes_from(
        env_cfg,
        &(Arc::new(PaperStart) as Arc<dyn EpisodeStart>),
        spec,
    )
}

/// [`start_episodes`] whose episodes begin as `start` says.
pub fn start_episodes_from(
    env_cfg: &EnvConfig,
    start: &Arc<dyn EpisodeStart>,
    spec: EvalSpec,
) -> SimResult<VecEnv> {
    spec.validate()?;
    let mut cfg = env_cfg.clone();
    cfg.episode.max_steps = spec.steps;
    VecEnv::with_start(cfg, spec.episodes, spec.seed, 1, Arc::clone(start))
}

/// Runs `spec.episodes` episodes of `spec.steps` steps of `env_cfg` with `controller`,
/// starting as the paper does ([`PaperStart`]).
pub fn evaluate(
    controller: &mut dyn Controller,
    env_cfg: &EnvConfig,
    spec: EvalSpec,
) -> SimResult<EvalResult> {
    evaluate_from(
        controller,
        env_cfg,
        &(Arc::new(PaperStart) as Arc<dyn EpisodeStart>),
        spec,
    )
}

/// [`evaluate`] whose episodes begin as `start` says (a start curriculum).
pub fn evaluate_from(
    controller: &mut dyn Controller,
    env_cfg: &EnvConfig,
    start: &Arc<dyn EpisodeStart>,
    spec: EvalSpec,
) -> SimResult<EvalResult> {
    let EvalSpec {
        episodes,
        steps,
        seed,
    } = spec;
    let n = env_cfg.episode.num_limbs;
    check_limb_count(controller, n)?;
    // Checks the spec before any arena is built.
    let mut envs = start_episodes_from(env_cfg, start, spec)?;
    controller.reset(seed);
    let mut actions = vec![LimbAction::default(); episodes * n];
    let mut result = EvalResult {
        scores: Vec::new(),
        normalized: Vec::new(),
        assembly_sizes: Vec::new(),
        limbs_by_assembly_size: vec![0.0; n],
        unstable: 0,
    };
    let mut done = vec![false; episodes];
    for _ in 0..steps {
        for (env, &finished) in envs.envs().iter().zip(&done) {
            if !finished {
                env.graph()
                    .count_limbs_by_assembly_size(&mut result.limbs_by_assembly_size);
            }
        }
        controller.act_batch(envs.envs(), &mut actions);
        envs.step(&actions)?;
        for f in envs.finished_episodes() {
            if done[f.env] {
                continue;
            }
            done[f.env] = true;
            result.scores.push(f.stats.score);
            result
                .normalized
                .push(f.stats.normalized_score(env_cfg.task, env_cfg.limb.length));
            result
                .assembly_sizes
                .push(f.stats.mean_assembly_size as f64);
            result.unstable += f.stats.unstable as usize;
        }
        if done.iter().all(|&d| d) {
            break;
        }
    }
    let total: f64 = result.limbs_by_assembly_size.iter().sum();
    result
        .limbs_by_assembly_size
        .iter_mut()
        .for_each(|c| *c /= total.max(1.0));
    Ok(result)
}
