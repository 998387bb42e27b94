//! Evaluating a policy: N episodes of a scenario, stepped together, scores as the arena
//! counts them (sum over steps of the mean reward over limbs).

use burn::prelude::*;
use limbs_policy::dist::{sample, Sample};
use limbs_policy::Policy;
use limbs_sim::{EnvConfig, LimbAction, VecEnv};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::normalize::RunningMeanStd;
use crate::rollout::{forward_rows, log_std_of, to_actions, OBS_CLIP};
use crate::TrainError;

/// Result of an evaluation.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EvalResult {
    /// Raw score of each episode.
    pub scores: Vec<f64>,
    /// Normalised score of each episode.
    pub normalized: Vec<f64>,
    /// Mean assembly size at the end of each episode.
    pub assembly_sizes: Vec<f64>,
    /// Entry `k - 1`: the fraction of limb-steps (every limb at every step of every
    /// episode, before its action) spent in an assembly of `k` limbs.
    pub limbs_by_assembly_size: Vec<f64>,
    /// Episodes ended by the guard rails.
    pub unstable: usize,
}

/// Mean and population standard deviation.
pub fn mean_std(xs: &[f64]) -> (f64, f64) {
    let n = xs.len().max(1) as f64;
    let m = xs.iter().sum::<f64>() / n;
    (
        m,
        (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt(),
    )
}

/// What an evaluation runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EvalSpec {
    /// Number of episodes (stepped together).
    pub episodes: usize,
    /// Steps per episode (the paper's test length is 1200).
    pub steps: usize,
    /// Seed of the first episode's arena; also seeds the action sampling.
    pub seed: u64,
    /// Act with mean torques and thresholded link decisions instead of sampling.
    pub deterministic: bool,
}

/// Runs `spec.episodes` episodes of `spec.steps` steps of `env_cfg` with `policy`.
pub fn evaluate(
    policy: &Policy,
    obs_rms: &RunningMeanStd,
    env_cfg: &EnvConfig,
    spec: EvalSpec,
    device: &Device,
) -> Result<EvalResult, TrainError> {
    let EvalSpec {
        episodes,
        steps,
        seed,
        deterministic,
    } = spec;
    let mut cfg = env_cfg.clone();
    cfg.episode.max_steps = steps;
    let n = cfg.episode.num_limbs;
    if policy.num_limbs() != 0 && policy.num_limbs() != n {
        return Err(TrainError::InvalidConfig {
            field: "episode.num_limbs".into(),
            value: n.to_string(),
            expected: format!(
                "{} (a monolithic policy only controls the limb count it was trained on)",
                policy.num_limbs()
            ),
        });
    }
    let mut envs = VecEnv::new(cfg.clone(), episodes, seed, 1)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xE7A1);
    let log_std = log_std_of(policy);
    let mut actions = vec![LimbAction::default(); episodes * n];
    let mut samples: Vec<Sample> = Vec::new();
    let mut normed = Vec::new();
    let mut parents = Vec::new();
    let mut result = EvalResult {
        scores: Vec::new(),
        normalized: Vec::new(),
        assembly_sizes: Vec::new(),
        limbs_by_assembly_size: vec![0.0; n],
        unstable: 0,
    };
    let mut done = vec![false; episodes];
    for _ in 0..steps {
        obs_rms.normalize(envs.observations(), OBS_CLIP, &mut normed);
        parents.clear();
        for (env, &finished) in envs.envs().iter().zip(&done) {
            parents.extend_from_slice(env.graph().parents());
            if !finished {
                env.graph()
                    .count_limbs_by_assembly_size(&mut result.limbs_by_assembly_size);
            }
        }
        let out = forward_rows(policy, &normed, &parents, n, device);
        sample(&out, &log_std, deterministic, &mut rng, &mut samples);
        to_actions(&samples, &mut actions);
        envs.step(&actions)?;
        for f in envs.finished_episodes() {
            if done[f.env] {
                continue;
            }
            done[f.env] = true;
            result.scores.push(f.stats.score);
            result
                .normalized
                .push(f.stats.normalized_score(cfg.task, cfg.limb.length));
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
