//! Collecting a rollout: the policy acts in a batch of arenas for a fixed number of steps.
//!
//! Rows are limbs: row `e·N + i` is limb i of environment e. Each step stores the normalised
//! observations, the assembly graph (so that PPO re-evaluates the policy on the graph it
//! acted on), the sampled actions with their log-probabilities and values, and the scaled
//! rewards, with `γ·V(final observation)` folded into the reward of a time-limit truncation.

use burn::prelude::*;
use limbs_policy::dist::{sample, Sample};
use limbs_policy::{LevelPlan, Policy, OUT_DIM};
use limbs_sim::{EpisodeStats, LimbAction, VecEnv, OBS_DIM};
use rand_chacha::ChaCha8Rng;

use crate::normalize::{RewardScaler, RunningMeanStd};

/// Clip of normalised observations.
pub const OBS_CLIP: f32 = 10.0;

/// One rollout, `steps × rows` with `rows = envs × limbs`.
#[derive(Debug, Clone, Default)]
pub struct Rollout {
    /// Steps per environment.
    pub steps: usize,
    /// Environments.
    pub envs: usize,
    /// Limbs per environment.
    pub limbs: usize,
    /// Normalised observations, `[t][row][OBS_DIM]`.
    pub obs: Vec<f32>,
    /// Parent limb within the same environment, −1 for none, `[t][row]`.
    pub parents: Vec<i32>,
    /// Sampled (unclamped) torques, `[t][row][3]`.
    pub torque: Vec<f32>,
    /// Link decisions (0/1), `[t][row]`.
    pub link: Vec<f32>,
    /// Unlink decisions (0/1), `[t][row]`.
    pub unlink: Vec<f32>,
    /// Log-probabilities at sampling time, `[t][row]`.
    pub log_prob: Vec<f32>,
    /// Value estimates, `[t][row]`.
    pub value: Vec<f32>,
    /// Scaled rewards (truncation bootstrap folded in), `[t][row]`.
    pub reward: Vec<f32>,
    /// Whether the episode ended at this step, `[t][row]`.
    pub reset: Vec<bool>,
    /// Values of the observations after the last step, `[row]`.
    pub last_value: Vec<f32>,
    /// Episodes that finished during the rollout.
    pub finished: Vec<EpisodeStats>,
}

/// Evaluates `policy` on normalised observations of whole environments (`rows × OBS_DIM`)
/// with env-local parent arrays of `limbs` each; returns `rows × OUT_DIM`.
pub fn forward_rows(
    policy: &Policy,
    obs: &[f32],
    parents: &[i32],
    limbs: usize,
    device: &Device,
) -> Vec<f32> {
    let rows = parents.len();
    let global: Vec<i32> = parents
        .iter()
        .enumerate()
        .map(|(r, &p)| {
            if p < 0 {
                -1
            } else {
                (r / limbs * limbs) as i32 + p
            }
        })
        .collect();
    let plan = LevelPlan::from_parents(&global).to_device(device);
    let x = Tensor::<2>::from_data(TensorData::new(obs.to_vec(), [rows, OBS_DIM]), device);
    policy
        .forward(x, &plan)
        .into_data()
        .try_to_vec::<f32>()
        .expect("f32 outputs")
}

/// The torque log-std of a policy, on the CPU.
pub fn log_std_of(policy: &Policy) -> [f32; 3] {
    let v = policy
        .log_std
        .val()
        .into_data()
        .try_to_vec::<f32>()
        .expect("f32");
    [v[0], v[1], v[2]]
}

/// Turns samples into arena actions.
pub fn to_actions(samples: &[Sample], actions: &mut [LimbAction]) {
    for (a, s) in actions.iter_mut().zip(samples) {
        *a = LimbAction {
            torque: s.torque,
            link: s.link,
            unlink: s.unlink,
        };
    }
}

/// Everything the collector carries from one rollout to the next.
pub struct Collector {
    /// The arenas.
    pub envs: VecEnv,
    /// Observation statistics (updated while collecting).
    pub obs_rms: RunningMeanStd,
    /// Reward scaling (used when `scale` is on).
    pub rewards: RewardScaler,
    /// Whether to scale rewards.
    pub scale: bool,
    /// Sampling stream.
    pub rng: ChaCha8Rng,
    /// Discount, for the truncation bootstrap.
    pub gamma: f32,
    samples: Vec<Sample>,
    actions: Vec<LimbAction>,
    normed: Vec<f32>,
    /// Per environment: the actions taken since its current episode began (step-major),
    /// which with [`limbs_sim::Env::episode_start`] rebuild the arena on resume.
    history: Vec<Vec<LimbAction>>,
}

/// What a checkpoint needs to continue a collection exactly: the sampling stream and, per
/// environment, the start of its current episode and the actions taken since.
#[derive(Debug, Clone, PartialEq)]
pub struct CollectorState {
    /// The action-sampling random stream.
    pub rng: limbs_sim::RngState,
    /// Per environment: where its random stream stood when its current episode began.
    pub episode_starts: Vec<limbs_sim::RngState>,
    /// Per environment: the actions of its current episode so far (`steps × limbs`).
    pub actions: Vec<Vec<LimbAction>>,
}

impl Collector {
    /// A collector over `envs`.
    pub fn new(
        envs: VecEnv,
        obs_rms: RunningMeanStd,
        rewards: RewardScaler,
        scale: bool,
        rng: ChaCha8Rng,
        gamma: f32,
    ) -> Self {
        let rows = envs.num_envs() * envs.num_limbs();
        Self {
            obs_rms,
            rewards,
            scale,
            rng,
            gamma,
            samples: Vec::with_capacity(rows),
            actions: vec![LimbAction::default(); rows],
            normed: Vec::with_capacity(rows * OBS_DIM),
            history: vec![Vec::new(); envs.num_envs()],
            envs,
        }
    }

    /// The state to save for an exact resume.
    pub fn state(&self) -> CollectorState {
        CollectorState {
            rng: limbs_sim::RngState::of(&self.rng),
            episode_starts: self.envs.envs().iter().map(|e| e.episode_start()).collect(),
            actions: self.history.clone(),
        }
    }

    /// Continues from a saved [`CollectorState`]: rebuilds every arena's current episode by
    /// replaying its actions and restores the sampling stream.
    pub fn restore(&mut self, state: &CollectorState) -> Result<(), limbs_sim::SimError> {
        self.envs
            .replay_episodes(&state.episode_starts, &state.actions)?;
        self.history = state.actions.clone();
        self.rng = state.rng.to_rng();
        Ok(())
    }

    fn current_parents(&self, out: &mut Vec<i32>) {
        out.clear();
        for env in self.envs.envs() {
            out.extend_from_slice(env.graph().parents());
        }
    }

    /// Runs `steps` steps of `policy` (an inference copy) in every arena.
    pub fn collect(
        &mut self,
        policy: &Policy,
        steps: usize,
        device: &Device,
    ) -> Result<Rollout, limbs_sim::SimError> {
        let e = self.envs.num_envs();
        let n = self.envs.num_limbs();
        let rows = e * n;
        let log_std = log_std_of(policy);
        let mut ro = Rollout {
            steps,
            envs: e,
            limbs: n,
            ..Default::default()
        };
        let mut parents = Vec::with_capacity(rows);
        let mut reset = vec![false; rows];
        for _ in 0..steps {
            let raw = self.envs.observations();
            self.obs_rms.update(raw);
            self.obs_rms.normalize(raw, OBS_CLIP, &mut self.normed);
            self.current_parents(&mut parents);
            let out = forward_rows(policy, &self.normed, &parents, n, device);
            sample(&out, &log_std, false, &mut self.rng, &mut self.samples);
            to_actions(&self.samples, &mut self.actions);
            ro.obs.extend_from_slice(&self.normed);
            ro.parents.extend_from_slice(&parents);
            for s in &self.samples {
                ro.torque.extend_from_slice(&s.torque);
                ro.link.push(s.link as u8 as f32);
                ro.unlink.push(s.unlink as u8 as f32);
                ro.log_prob.push(s.log_prob);
                ro.value.push(s.value);
            }
            self.envs.step(&self.actions)?;
            let mut r = self.envs.rewards().to_vec();
            for (k, o) in self.envs.outcomes().iter().enumerate() {
                let ended = o.terminated || o.truncated;
                if ended {
                    self.history[k].clear();
                } else {
                    self.history[k].extend_from_slice(&self.actions[k * n..(k + 1) * n]);
                }
                reset[k * n..(k + 1) * n]
                    .iter_mut()
                    .for_each(|x| *x = ended);
            }
            if self.scale {
                self.rewards.scale(&mut r, &reset);
            }
            // Truncated episodes bootstrap from the value of their final observation.
            let truncated: Vec<usize> = (0..e)
                .filter(|&k| self.envs.outcomes()[k].truncated)
                .collect();
            if !truncated.is_empty() {
                let mut fin_obs = Vec::with_capacity(truncated.len() * n * OBS_DIM);
                let mut fin_par = Vec::with_capacity(truncated.len() * n);
                for &k in &truncated {
                    fin_obs.extend_from_slice(
                        &self.envs.final_observations()[k * n * OBS_DIM..(k + 1) * n * OBS_DIM],
                    );
                    fin_par.extend_from_slice(&self.envs.final_parents()[k * n..(k + 1) * n]);
                }
                let mut fin_norm = Vec::new();
                self.obs_rms.normalize(&fin_obs, OBS_CLIP, &mut fin_norm);
                let out = forward_rows(policy, &fin_norm, &fin_par, n, device);
                for (j, &k) in truncated.iter().enumerate() {
                    for i in 0..n {
                        r[k * n + i] +=
                            self.gamma * out[(j * n + i) * OUT_DIM + limbs_policy::model::VALUE];
                    }
                }
            }
            ro.reward.extend_from_slice(&r);
            ro.reset.extend_from_slice(&reset);
            ro.finished
                .extend(self.envs.finished_episodes().into_iter().map(|f| f.stats));
        }
        let raw = self.envs.observations().to_vec();
        self.obs_rms.normalize(&raw, OBS_CLIP, &mut self.normed);
        self.current_parents(&mut parents);
        let out = forward_rows(policy, &self.normed, &parents, n, device);
        ro.last_value = out
            .chunks_exact(OUT_DIM)
            .map(|row| row[limbs_policy::model::VALUE])
            .collect();
        Ok(ro)
    }
}
