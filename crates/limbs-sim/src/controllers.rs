//! Hand-written controllers: a seeded random policy (for tests and benchmarks) and a
//! scripted PD law that raises and holds limbs upright (the stand-up ceiling).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::env::{Env, LimbAction};
use crate::limb::{cross, LimbState};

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

/// A PD law on each limb's orientation that turns its axis (child end to parent end)
/// towards +Z: `τ = kp·θ·n − kd·ω⊥`, with `θ` the angle to vertical, `n` the unit axis of
/// that rotation and `ω⊥` the angular velocity across the limb, in N·m, converted to the
/// limb frame and scaled into [−1, 1] by the torque limit. It never links or unlinks, so it is
/// meant for the `chain` morphology.
///
/// Limbs of a chain rise in turn, from the chain's top end down: limb k (of N, root 0) aims
/// for vertical once limbs k+1.. stand within `stage_tolerance` rad of vertical; the limbs
/// below it lie flat along the chain and the column above it leans back by `lean` rad over
/// its pivot. This rolls the chain up from its free end, each limb lifting the column that
/// already stands on it.
#[derive(Debug, Clone)]
pub struct UprightController {
    /// Proportional gain (N·m per rad). Default 120.
    pub kp: f32,
    /// Derivative gain (N·m·s per rad). Default 8.
    pub kd: f32,
    /// Angle (rad) under which a limb counts as standing, for staging. Default 0.35.
    pub stage_tolerance: f32,
    /// Angle (rad) by which the standing column leans back over the rising limb's pivot,
    /// shifting its weight off that limb. Default 0.1.
    pub lean: f32,
}

impl Default for UprightController {
    fn default() -> Self {
        Self {
            kp: 120.0,
            kd: 8.0,
            stage_tolerance: 0.35,
            lean: 0.1,
        }
    }
}

impl UprightController {
    /// World-frame torque (N·m) that turns `s` towards `target` (a unit vector).
    pub fn torque_towards(&self, s: &LimbState, target: [f32; 3]) -> [f32; 3] {
        let a = s.axis();
        let c = cross(a, target);
        let sin = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
        let cos = a[0] * target[0] + a[1] * target[1] + a[2] * target[2];
        let angle = sin.atan2(cos);
        let n = if sin > 1e-6 {
            [c[0] / sin, c[1] / sin, c[2] / sin]
        } else if cos < 0.0 {
            // Upside down: any horizontal axis perpendicular to the limb will do.
            let h = cross(a, [1.0, 0.0, 0.0]);
            let m = (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt().max(1e-6);
            [h[0] / m, h[1] / m, h[2] / m]
        } else {
            [0.0; 3]
        };
        let w = s.angular_velocity;
        let wa = w[0] * a[0] + w[1] * a[1] + w[2] * a[2];
        let w_perp = [w[0] - wa * a[0], w[1] - wa * a[1], w[2] - wa * a[2]];
        [
            self.kp * angle * n[0] - self.kd * w_perp[0],
            self.kp * angle * n[1] - self.kd * w_perp[1],
            self.kp * angle * n[2] - self.kd * w_perp[2],
        ]
    }
}

impl Controller for UprightController {
    fn act(&mut self, env: &Env, actions: &mut [LimbAction]) {
        let states = env.limb_states();
        let max = env.config().limb.max_torque.max(1e-6);
        let n = states.len();
        let standing = |s: &LimbState| s.axis()[2] >= self.stage_tolerance.cos();
        // The rising limb: the highest-index limb not yet standing (all above it stand).
        let rising = (0..n).rev().find(|&i| !standing(&states[i]));
        // Horizontal heading of the chain (root's axis), for lying flat and leaning back.
        let a0 = states[0].axis();
        let h0 = (a0[0] * a0[0] + a0[1] * a0[1]).sqrt();
        let heading = if h0 > 1e-3 {
            [a0[0] / h0, a0[1] / h0, 0.0]
        } else {
            [1.0, 0.0, 0.0]
        };
        let (sl, cl) = self.lean.sin_cos();
        for i in 0..n {
            let target = match rising {
                // Below the rising limb: lie flat along the chain.
                Some(r) if i < r => heading,
                Some(r) if i == r => [0.0, 0.0, 1.0],
                // Standing above the rising limb: lean back over the pivot to unload it.
                Some(_) => [-heading[0] * sl, -heading[1] * sl, cl],
                None => [0.0, 0.0, 1.0],
            };
            let t = self.torque_towards(&states[i], target);
            let local = states[i].to_limb_frame(t);
            actions[i] = LimbAction {
                torque: [local[0] / max, local[1] / max, 0.0],
                link: false,
                unlink: false,
            };
        }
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
