//! Start curricula: how training's arenas begin their episodes when the config asks for more
//! than the paper's start (limbs apart). A reset wrapper over the arena
//! ([`limbs_sim::EpisodeStart`]): the arena spawns, links and steps; the curriculum decides.
//!
//! [`ChainStart`] reads `episode.start_as_chain` (a `dynamic` episode starts as one linked
//! chain with that probability) and `episode.start_raise_steps` (a chain start begins after a
//! uniform draw of up to that many steps of the scripted raise,
//! [`limbs_sim::controllers::UprightController`], so the policy meets every stage of a tower
//! being raised). Both are levers of the calibration study (`docs/calibration.md`); the
//! paper's protocol sets neither.

use std::sync::Arc;

use limbs_sim::config::Morphology;
use limbs_sim::controllers::UprightController;
use limbs_sim::{EnvConfig, EpisodeStart, LimbAction, PaperStart, SimError, SimResult};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// The start of `cfg`'s episodes: [`ChainStart`] when `cfg` sets a start curriculum,
/// otherwise the paper's ([`PaperStart`]). What every arena built from a training config
/// starts with (the trainer's, the evaluations', the Python package's).
pub fn start_for(cfg: &EnvConfig) -> Arc<dyn EpisodeStart> {
    let e = &cfg.episode;
    if e.start_as_chain > 0.0 || e.start_raise_steps > 0 {
        Arc::new(ChainStart::of(cfg))
    } else {
        Arc::new(PaperStart)
    }
}

/// Chain starts and the scripted raise before them (see the module's doc).
#[derive(Debug, Clone)]
pub struct ChainStart {
    /// Probability that a `dynamic` episode starts as one chain (`episode.start_as_chain`).
    pub probability: f32,
    /// Most steps of the scripted raise before a chain start begins
    /// (`episode.start_raise_steps`; 0: none, and no draw).
    pub raise_steps: usize,
    /// The scripted raise.
    pub raise: UprightController,
}

impl ChainStart {
    /// The curriculum `cfg`'s episode section asks for.
    pub fn of(cfg: &EnvConfig) -> Self {
        Self {
            probability: cfg.episode.start_as_chain,
            raise_steps: cfg.episode.start_raise_steps,
            raise: UprightController::default(),
        }
    }
}

impl EpisodeStart for ChainStart {
    fn check(&self, cfg: &EnvConfig) -> SimResult<()> {
        // The ranges are the config's own (`EnvConfig::validate`); the arena runs this
        // curriculum only on the config that records it.
        let own = Self::of(cfg);
        let made = "the value of the arena's ChainStart (build it with ChainStart::of(config))";
        if own.probability != self.probability {
            return Err(SimError::invalid(
                "episode.start_as_chain",
                own.probability,
                &format!("{}, {made}", self.probability),
            ));
        }
        if own.raise_steps != self.raise_steps {
            return Err(SimError::invalid(
                "episode.start_raise_steps",
                own.raise_steps,
                &format!("{}, {made}", self.raise_steps),
            ));
        }
        Ok(())
    }

    fn spawn_as_chain(&self, cfg: &EnvConfig, rng: &mut ChaCha8Rng) -> bool {
        // No draw at probability 0: the stream is that of a config without the curriculum.
        debug_assert_eq!(cfg.episode.morphology, Morphology::Dynamic);
        self.probability > 0.0 && rng.random::<f32>() < self.probability
    }

    fn before_episode(&self, env: &mut limbs_sim::Env, as_chain: bool) {
        if !as_chain || self.raise_steps == 0 {
            return;
        }
        let steps = env.stream().random_range(0..=self.raise_steps);
        let torque_limit = env.config().limb.max_torque;
        let mut actions = vec![LimbAction::default(); env.num_limbs()];
        for _ in 0..steps {
            self.raise
                .act_on(env.limb_states(), torque_limit, &mut actions);
            match env.step_before_episode(&actions) {
                Ok(out) if !out.unstable => {}
                // The guard rails fired: the episode begins from where the raise stopped.
                _ => break,
            }
        }
    }
}
