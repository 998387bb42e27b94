//! Collecting a rollout: the policy acts in a batch of arenas for a fixed number of steps.
//!
//! Rows are limbs: row `e·N + i` is limb i of environment e. Each step appends one block of
//! [`Transitions`]: the normalised observations, the assembly graph (so that PPO
//! re-evaluates the policy on the graph it acted on), the sampled actions with their
//! log-probabilities and values, and the scaled rewards, with `γ·V(final observation)` folded
//! into the reward of a time-limit truncation.

use limbs_policy::Agent;
use limbs_sim::{EpisodeStats, Forest, LimbAction, VecEnv, OBS_DIM};

use crate::reward_scale::RewardScaler;
use crate::transition::Transitions;

/// One rollout, `steps × rows` with `rows = envs × limbs`, in step order (row
/// `t·rows + e·limbs + i` is limb i of environment e at step t).
#[derive(Debug, Clone, Default)]
pub struct Rollout {
    /// Steps per environment.
    pub steps: usize,
    /// Environments.
    pub envs: usize,
    /// Limbs per environment.
    pub limbs: usize,
    /// What happened at every limb-step.
    pub transitions: Transitions,
    /// Values of the observations after the last step, `[row]`.
    pub last_value: Vec<f32>,
    /// Episodes that finished during the rollout.
    pub finished: Vec<EpisodeStats>,
}

impl Rollout {
    /// Empties every buffer (keeping its memory) and reserves room for `steps` steps of
    /// `envs × limbs` rows, so that a collection neither grows nor faults in its buffers.
    fn reset_for(&mut self, steps: usize, envs: usize, limbs: usize) {
        self.steps = steps;
        self.envs = envs;
        self.limbs = limbs;
        self.transitions.clear(limbs);
        self.transitions.reserve_exact(steps * envs * limbs);
        self.last_value.clear();
        self.finished.clear();
    }
}

/// Everything the collector carries from one rollout to the next.
pub struct Collector {
    /// The arenas.
    pub envs: VecEnv,
    /// The acting policy (sampling), whose observation statistics are updated while
    /// collecting; the trainer swaps its weights in after each update.
    pub agent: Agent,
    /// Reward scaling (used when `scale` is on).
    pub rewards: RewardScaler,
    /// Whether to scale rewards.
    pub scale: bool,
    /// Discount, for the truncation bootstrap.
    pub gamma: f32,
    actions: Vec<LimbAction>,
    /// Per environment: the actions taken since its current episode began (step-major),
    /// which with [`limbs_sim::Env::episode_start`] rebuild the arena on resume.
    history: Vec<Vec<LimbAction>>,
    /// A finished rollout handed back by [`Collector::recycle`], whose buffers the next
    /// collection fills.
    spare: Rollout,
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
    /// A collector of `agent`'s actions in `envs`.
    pub fn new(envs: VecEnv, agent: Agent, rewards: RewardScaler, scale: bool, gamma: f32) -> Self {
        let rows = envs.num_envs() * envs.num_limbs();
        Self {
            agent,
            rewards,
            scale,
            gamma,
            actions: vec![LimbAction::default(); rows],
            history: vec![Vec::new(); envs.num_envs()],
            envs,
            spare: Rollout::default(),
        }
    }

    /// The state to save for an exact resume.
    pub fn state(&self) -> CollectorState {
        CollectorState {
            rng: limbs_sim::RngState::of(self.agent.rng()),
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
        self.agent.set_rng(state.rng.to_rng());
        Ok(())
    }

    /// Hands a used rollout back, so that the next [`Collector::collect`] reuses its memory
    /// (its contents are discarded).
    pub fn recycle(&mut self, ro: Rollout) {
        self.spare = ro;
    }

    /// Runs `steps` steps of the agent in every arena.
    /// Its buffers are those of the last rollout given to [`Collector::recycle`], if any.
    pub fn collect(&mut self, steps: usize) -> Result<Rollout, limbs_sim::SimError> {
        let e = self.envs.num_envs();
        let n = self.envs.num_limbs();
        let rows = e * n;
        let mut ro = std::mem::take(&mut self.spare);
        ro.reset_for(steps, e, n);
        let mut reset = vec![false; rows];
        let mut fin_graph = Forest::new();
        for _ in 0..steps {
            let raw = self.envs.observations();
            self.agent.observe(raw);
            let forest = self.envs.forest();
            self.agent.act_rows(raw, forest, &mut self.actions);
            ro.transitions.push_action(&self.agent, forest);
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
                fin_graph.clear();
                for &k in &truncated {
                    fin_obs.extend_from_slice(
                        &self.envs.final_observations()[k * n * OBS_DIM..(k + 1) * n * OBS_DIM],
                    );
                    fin_graph.push_graph(&self.envs.final_graphs()[k]);
                }
                let values = self.agent.values(&fin_obs, &fin_graph);
                for (j, &k) in truncated.iter().enumerate() {
                    for i in 0..n {
                        r[k * n + i] += self.gamma * values[j * n + i];
                    }
                }
            }
            ro.transitions.push_outcome(&r, &reset);
            ro.finished
                .extend(self.envs.finished_episodes().into_iter().map(|f| f.stats));
        }
        // No step follows until the update is done: free the lingering threads for it.
        self.envs.stop_lingering();
        ro.last_value = self
            .agent
            .values(self.envs.observations(), self.envs.forest());
        Ok(ro)
    }
}
