//! Acting: a trained (or training) policy with its observation normaliser and action
//! distribution behind one call, [`Agent::act_rows`] — CleanRL's `get_action_and_value`.
//!
//! Training rollouts, evaluation, recording, the evaluation suite and the Python package all
//! act through an [`Agent`]; it is a [`Controller`], so everything that runs a hand-written
//! controller runs a trained one the same way.
//!
//! Rows are limbs: row `e·N + i` is limb i of environment e, observations are raw (the
//! arena's units, [`OBS_DIM`] per row) and the assembly graph is a [`Forest`] of the batch.

use limbs_sim::controllers::Controller;
use limbs_sim::{Env, Forest, LimbAction};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::config::VALUE;
use crate::dist::{sample, Sample};
use crate::normalize::{RunningMeanStd, OBS_CLIP};
use crate::{FlatPolicy, Workspace, OUT_DIM};

/// How an agent turns the action distribution into actions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActionMode {
    /// Sample torques and link / unlink decisions (as in training).
    Sampled,
    /// Mean torques; link / unlink when their probability exceeds 0.5 (the suite's default).
    Deterministic,
}

/// Salt mixing an evaluation's or recording's seed into the agent's sampling stream, so that
/// the actions' randomness is independent of the arenas' own streams.
const ACTION_STREAM_SALT: u64 = 0xE7A1;

/// A policy acting on raw observations: normalise, pass messages along the assembly
/// graph, sample.
pub struct Agent {
    policy: FlatPolicy,
    obs_rms: RunningMeanStd,
    log_std: [f32; 3],
    mode: ActionMode,
    rng: ChaCha8Rng,
    ws: Workspace,
    normed: Vec<f32>,
    samples: Vec<Sample>,
    forest: Forest,
    obs: Vec<f32>,
}

impl Agent {
    /// An agent acting with `policy` on observations normalised by `obs_rms`; its sampling
    /// stream starts from seed 0 until [`Controller::reset`] or [`Agent::set_rng`].
    pub fn new(policy: FlatPolicy, obs_rms: RunningMeanStd, mode: ActionMode) -> Self {
        Self {
            log_std: policy.log_std(),
            policy,
            obs_rms,
            mode,
            rng: ChaCha8Rng::seed_from_u64(0),
            ws: Workspace::new(),
            normed: Vec::new(),
            samples: Vec::new(),
            forest: Forest::new(),
            obs: Vec::new(),
        }
    }

    /// The policy it acts with.
    pub fn policy(&self) -> &FlatPolicy {
        &self.policy
    }

    /// Replaces the policy's parameters with `values` (a training run's weights after an
    /// update; the same layout).
    pub fn set_parameters(&mut self, values: &[f32]) {
        self.policy.values.copy_from_slice(values);
        self.log_std = self.policy.log_std();
    }

    /// The observation statistics.
    pub fn obs_rms(&self) -> &RunningMeanStd {
        &self.obs_rms
    }

    /// Folds a batch of raw observations (`rows × OBS_DIM`) into the statistics (training).
    pub fn observe(&mut self, raw_obs: &[f32]) {
        self.obs_rms.update(raw_obs);
    }

    /// The action mode.
    pub fn mode(&self) -> ActionMode {
        self.mode
    }

    /// The sampling stream.
    pub fn rng(&self) -> &ChaCha8Rng {
        &self.rng
    }

    /// Replaces the sampling stream (a training run's, or a resumed one).
    pub fn set_rng(&mut self, rng: ChaCha8Rng) {
        self.rng = rng;
    }

    /// Acts on a batch: `raw_obs` is `rows × OBS_DIM`, `forest` the batch's assembly graph
    /// (one row per row of `raw_obs`, arenas in blocks of their limbs); fills `actions` (one
    /// per row) and returns the samples (actions with their log-probabilities and values).
    /// The normalised observations stay readable in [`Agent::normalized`] until the next
    /// call.
    pub fn act_rows(
        &mut self,
        raw_obs: &[f32],
        forest: &Forest,
        actions: &mut [LimbAction],
    ) -> &[Sample] {
        self.obs_rms.normalize(raw_obs, OBS_CLIP, &mut self.normed);
        let out = self.policy.forward(&self.normed, forest, &mut self.ws);
        let deterministic = self.mode == ActionMode::Deterministic;
        sample(
            out,
            &self.log_std,
            deterministic,
            &mut self.rng,
            &mut self.samples,
        );
        for (a, s) in actions.iter_mut().zip(&self.samples) {
            *a = LimbAction {
                torque: s.torque,
                link: s.link,
                unlink: s.unlink,
            };
        }
        &self.samples
    }

    /// The normalised observations of the last [`Agent::act_rows`].
    pub fn normalized(&self) -> &[f32] {
        &self.normed
    }

    /// The samples of the last [`Agent::act_rows`] (one per row).
    pub fn samples(&self) -> &[Sample] {
        &self.samples
    }

    /// Value estimates (one per row) of raw observations, without acting or updating the
    /// statistics.
    pub fn values(&mut self, raw_obs: &[f32], forest: &Forest) -> Vec<f32> {
        let mut normed = Vec::new();
        self.obs_rms.normalize(raw_obs, OBS_CLIP, &mut normed);
        self.policy
            .forward(&normed, forest, &mut self.ws)
            .chunks_exact(OUT_DIM)
            .map(|row| row[VALUE])
            .collect()
    }
}

impl Controller for Agent {
    fn reset(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed ^ ACTION_STREAM_SALT);
    }

    fn required_limbs(&self) -> Option<usize> {
        let n = self.policy.layout.num_limbs;
        (n != 0).then_some(n)
    }

    fn act(&mut self, env: &Env, actions: &mut [LimbAction]) {
        let mut forest = std::mem::take(&mut self.forest);
        forest.clear();
        forest.push_graph(env.graph());
        self.act_rows(env.observations(), &forest, actions);
        self.forest = forest;
    }

    fn act_batch(&mut self, envs: &[Env], actions: &mut [LimbAction]) {
        let (mut obs, mut forest) = (
            std::mem::take(&mut self.obs),
            std::mem::take(&mut self.forest),
        );
        obs.clear();
        forest.clear();
        for env in envs {
            obs.extend_from_slice(env.observations());
            forest.push_graph(env.graph());
        }
        self.act_rows(&obs, &forest, actions);
        (self.obs, self.forest) = (obs, forest);
    }
}
