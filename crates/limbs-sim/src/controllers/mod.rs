//! Hand-written controllers: a seeded random policy (for tests and benchmarks) and a
//! scripted PD law that raises and holds limbs upright (the stand-up ceiling).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod upright;

use crate::env::{Env, LimbAction};
pub use upright::UprightController;

/// A policy that picks every limb's action from the environment's state: a hand-written
/// controller here, or a trained agent (`limbs_policy::Agent`). [`crate::evaluation`] and
/// [`crate::record`] run any of them the same way.
pub trait Controller {
    /// Restarts the controller's own random stream for an evaluation or a recording whose
    /// first arena is seeded `seed`. Default: nothing (a deterministic controller).
    fn reset(&mut self, _seed: u64) {}

    /// The only limb count this controller can act for, if it has one (a monolithic
    /// policy). Default `None`: any.
    fn required_limbs(&self) -> Option<usize> {
        None
    }

    /// Fills `actions` (one per limb) for the current state of `env`.
    fn act(&mut self, env: &Env, actions: &mut [LimbAction]);

    /// Fills `actions` (`envs.len() × num_limbs`, environment-major) for a batch of arenas
    /// of one config. Default: [`Controller::act`] per arena; a neural policy overrides it
    /// to evaluate the whole batch in one pass.
    fn act_batch(&mut self, envs: &[Env], actions: &mut [LimbAction]) {
        let Some(n) = envs.first().map(Env::num_limbs) else {
            return;
        };
        for (env, chunk) in envs.iter().zip(actions.chunks_mut(n)) {
            self.act(env, chunk);
        }
    }
}

/// Checks that `controller` can act for `num_limbs` limbs; the error names the field.
pub fn check_limb_count(controller: &dyn Controller, num_limbs: usize) -> crate::SimResult<()> {
    match controller.required_limbs() {
        Some(k) if k != num_limbs => Err(crate::SimError::invalid(
            "episode.num_limbs",
            num_limbs,
            &format!("{k} (a monolithic policy only controls the limb count it was trained on)"),
        )),
        _ => Ok(()),
    }
}

/// Uniform random torques in [−1, 1]³ and Bernoulli link / unlink decisions.
#[derive(Debug, Clone)]
pub struct RandomController {
    rng: ChaCha8Rng,
    /// Probability per limb and step of a `link` request.
    pub p_link: f32,
    /// Probability per limb and step of an `unlink` request.
    pub p_unlink: f32,
}

/// Salt mixing an evaluation's or recording's seed into the random controller's stream.
const RANDOM_STREAM_SALT: u64 = 0xA5A5_A5A5;

impl RandomController {
    /// A random controller with its own seed; `p_link` 0.1 and `p_unlink` 0.02 per step.
    pub fn new(seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            p_link: 0.1,
            p_unlink: 0.02,
        }
    }
}

impl Controller for RandomController {
    fn reset(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed ^ RANDOM_STREAM_SALT);
    }

    fn act(&mut self, _env: &Env, actions: &mut [LimbAction]) {
        for a in actions.iter_mut() {
            *a = LimbAction {
                torque: [
                    self.rng.random_range(-1.0..=1.0),
                    self.rng.random_range(-1.0..=1.0),
                    self.rng.random_range(-1.0..=1.0),
                ],
                link: self.rng.random::<f32>() < self.p_link,
                unlink: self.rng.random::<f32>() < self.p_unlink,
            };
        }
    }
}

impl Controller for UprightController {
    fn act(&mut self, env: &Env, actions: &mut [LimbAction]) {
        self.act_on(env.limb_states(), env.config().limb.max_torque, actions);
    }
}

/// Runs one episode of `steps` steps (or until it ends) with `controller` and returns the
/// stats of the episode.
pub fn run_episode(
    env: &mut Env,
    controller: &mut dyn Controller,
    steps: usize,
) -> crate::SimResult<crate::EpisodeStats> {
    let mut actions = vec![LimbAction::default(); env.num_limbs()];
    for _ in 0..steps {
        controller.act(env, &mut actions);
        let out = env.step(&actions)?;
        if out.terminated || out.truncated {
            break;
        }
    }
    Ok(*env.episode_stats())
}
