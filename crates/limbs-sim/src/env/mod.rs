//! One arena: a Gymnasium-like `reset` / `step` environment of N limbs.
//!
//! ## A step, in order
//! 1. Actions are checked (one per limb, finite torques) and torques clamped to [−1, 1].
//! 2. Morphology (only for `morphology = "dynamic"`): every `unlink` is applied, in ascending
//!    limb order; then every `link`, in ascending limb order, each seeing the graph as left by
//!    the ones before it. A link docks the nearest free child end (of a limb with no parent,
//!    in another assembly) within `limb.magnet_range` limb lengths of the requesting limb's
//!    parent end, measured tip to tip; ties go to the lower limb index. No candidate: no effect.
//! 3. Assembly membership is frozen for the reward of this step.
//! 4. Magnets pull linked child ends in (locking into ball joints when the tips meet);
//!    torques, buoyancy and gusts are applied.
//! 5. Rapier advances `world.dt` with `world.substeps` solver substeps; angular speeds are
//!    capped at `limb.max_angular_speed`.
//! 6. Guard rails: a non-finite state, a speed above `world.max_linear_speed` or a limb
//!    outside the world bounds ends the episode (`terminated` and `unstable`).
//! 7. Sensors, rewards and observations are computed; `truncated` is set at `max_steps`.
//!
//! The episode score is the sum over steps of the mean reward over limbs.
//!
//! The steps live by concern: [`morphology`] (2), [`rewards`] (3 and 7), [`actuation`]
//! (4, 5), [`sensors`] (6, 7), [`spawning`] (the reset's poses); this file holds the
//! environment's state, its `reset` / `step` and its accessors.

mod actuation;
mod morphology;
mod rewards;
mod rng_state;
mod sensors;
mod spawning;
mod start;

use rewards::AssemblySnapshot;
pub use rng_state::RngState;
pub use start::{EpisodeStart, PaperStart};

use std::sync::Arc;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::math::{Rotation, Vector};
use rapier3d::prelude::*;

use crate::config::{Actuation, EnvConfig, Morphology, SensorFrame, Task, UnlinkContacts};
use crate::contacts::ContactExclusions;
use crate::error::{SimError, SimResult};
use crate::graph::AssemblyGraph;
use crate::limb::{dist2, point_segment_distance, segment_segment_distance, LimbState};
use crate::obs::{self, Touch, OBS_DIM};
use crate::physics::{self, Dock};
use crate::terrain::{Terrain, PIT_MARGIN};
use crate::wind::{advance_gust, Gust};

/// Extra distance (m) beyond contact at which an end still counts as touching.
pub const TOUCH_TOLERANCE: f32 = 0.02;

/// What one limb does in one step.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct LimbAction {
    /// Torque command in the limb frame, each component clamped to [−1, 1]: x and y (perpendicular
    /// to the limb) scale by `limb.max_torque`, z (the limb axis) by `max_torque · axial_torque_scale`.
    pub torque: [f32; 3],
    /// Dock the nearest free child end in range onto this limb's parent end.
    pub link: bool,
    /// Release this limb's child end from its parent.
    pub unlink: bool,
}

/// Flags returned by [`Env::step`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StepOutcome {
    /// The episode ended by a terminal event (only the guard rails: there is no failure state).
    pub terminated: bool,
    /// The episode ended by the time limit `episode.max_steps`: bootstrap from the value.
    pub truncated: bool,
    /// The guard rails fired: a body's state became non-finite, too fast or left the world.
    pub unstable: bool,
}

/// Running totals of the current episode.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct EpisodeStats {
    /// Sum over steps of the mean reward over limbs (m·steps for standup, m for locomotion).
    pub score: f64,
    /// Steps taken.
    pub length: usize,
    /// Mean assembly size (limbs per assembly) after the last step.
    pub mean_assembly_size: f32,
    /// Largest assembly after the last step.
    pub max_assembly_size: usize,
    /// Whether the guard rails ended the episode.
    pub unstable: bool,
}

impl EpisodeStats {
    /// The score in limb lengths: for standup the mean top height per step, for
    /// locomotion the distance travelled, both divided by the limb length.
    pub fn normalized_score(&self, task: Task, limb_length: f32) -> f64 {
        match task {
            Task::Standup => self.score / (self.length.max(1) as f64 * limb_length as f64),
            Task::Locomotion => self.score / limb_length as f64,
        }
    }
}

/// One arena of N limbs. Build with [`Env::new`], then alternate [`Env::step`] and read the
/// buffers ([`Env::observations`], [`Env::rewards`], [`Env::graph`]); call [`Env::reset`] after
/// an episode ends.
pub struct Env {
    cfg: EnvConfig,
    rng: ChaCha8Rng,
    /// The random stream as it stood when the current episode began (for [`Env::replay_episode`]).
    episode_start: ChaCha8Rng,
    world: PhysicsWorld,
    terrain: Terrain,
    bodies: Vec<RigidBodyHandle>,
    colliders: Vec<ColliderHandle>,
    docks: Vec<Option<Dock>>,
    graph: AssemblyGraph,
    /// Pairs that may not touch: docked parent and child, siblings on one parent end.
    exclusions: ContactExclusions,
    /// Pairs unlinked but still excluded until their capsules part
    /// (`world.unlink_contacts = "once_apart"`).
    separating: Vec<(usize, usize)>,
    gusts: Vec<Gust>,
    applied_gusts: Vec<Option<Gust>>,
    states: Vec<LimbState>,
    touches: Vec<[Touch; 2]>,
    obs: Vec<f32>,
    rewards: Vec<f32>,
    stats: EpisodeStats,
    done: bool,
    /// Wall time spent inside Rapier's `world.step` since construction (for `limbs bench`).
    physics_time: std::time::Duration,
    /// Assembly membership frozen at the start of a step, for its reward.
    snapshot: AssemblySnapshot,
    /// How each episode begins.
    start: Arc<dyn EpisodeStart>,
}

impl Env {
    /// Validates `cfg` and starts the first episode from `seed`, as the paper starts them
    /// ([`PaperStart`]).
    pub fn new(cfg: EnvConfig, seed: u64) -> SimResult<Self> {
        Self::with_start(cfg, seed, Arc::new(PaperStart))
    }

    /// [`Env::new`] whose episodes begin as `start` says (a start curriculum).
    pub fn with_start(cfg: EnvConfig, seed: u64, start: Arc<dyn EpisodeStart>) -> SimResult<Self> {
        cfg.validate()?;
        start.check(&cfg)?;
        let n = cfg.episode.num_limbs;
        let mut env = Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            episode_start: ChaCha8Rng::seed_from_u64(seed),
            world: physics::new_world(&cfg),
            terrain: Terrain::generate(&cfg.terrain, &mut ChaCha8Rng::seed_from_u64(seed)),
            bodies: Vec::with_capacity(n),
            colliders: Vec::with_capacity(n),
            docks: vec![None; n],
            graph: AssemblyGraph::new(n),
            exclusions: ContactExclusions::new(n),
            separating: Vec::new(),
            gusts: vec![Gust::default(); n],
            applied_gusts: vec![None; n],
            states: vec![LimbState::default(); n],
            touches: vec![[Touch::Nothing; 2]; n],
            obs: vec![0.0; n * OBS_DIM],
            rewards: vec![0.0; n],
            stats: EpisodeStats::default(),
            done: false,
            physics_time: std::time::Duration::ZERO,
            snapshot: AssemblySnapshot::new(n),
            start,
            cfg,
        };
        env.reset(None);
        Ok(env)
    }

    /// Starts a new episode. With `Some(seed)` the environment's random stream restarts
    /// from that seed (same seed, same episode); with `None` it continues.
    pub fn reset(&mut self, seed: Option<u64>) {
        if let Some(s) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(s);
        }
        self.episode_start = self.rng.clone();
        let n = self.cfg.episode.num_limbs;
        self.terrain = Terrain::generate(&self.cfg.terrain, &mut self.rng);
        self.world = physics::new_world(&self.cfg);
        physics::insert_ground(&mut self.world, &self.terrain, self.cfg.world.friction);
        self.graph = AssemblyGraph::new(n);
        self.docks.iter_mut().for_each(|d| *d = None);
        self.exclusions.clear();
        self.separating.clear();
        self.gusts.iter_mut().for_each(|g| *g = Gust::default());
        self.applied_gusts.iter_mut().for_each(|g| *g = None);
        self.bodies.clear();
        self.colliders.clear();
        let as_chain = match self.cfg.episode.morphology {
            Morphology::Chain => true,
            Morphology::Dynamic => self.start.spawn_as_chain(&self.cfg, &mut self.rng),
        };
        let placements = self.spawn_placements(as_chain);
        for (i, (p, q)) in placements.into_iter().enumerate() {
            let (body, collider) = physics::insert_limb(&mut self.world, &self.cfg, i, p, q);
            self.bodies.push(body);
            self.colliders.push(collider);
        }
        if as_chain {
            let half = 0.5 * self.cfg.limb.length;
            let per_chain = self.cfg.episode.chain_length;
            for k in (1..n).filter(|k| per_chain == 0 || k % per_chain != 0) {
                let dock = physics::create_dock(
                    &mut self.world,
                    self.bodies[k - 1],
                    self.bodies[k],
                    half,
                    true,
                );
                self.docks[k] = Some(dock);
                self.exclusions
                    .exclude(&mut self.world, &self.bodies, &self.colliders, k - 1, k);
                self.graph.link(k - 1, k);
            }
        }
        self.read_states();
        self.update_touches();
        Arc::clone(&self.start).before_episode(self, as_chain);
        self.stats = EpisodeStats::default();
        self.done = false;
        self.rewards.iter_mut().for_each(|r| *r = 0.0);
        self.write_observations();
        self.update_assembly_stats();
    }

    /// A control step before the episode begins, for an [`EpisodeStart`]: the arena steps
    /// as [`Env::step`] does, but the step never counts towards `episode.max_steps` and never
    /// ends the episode (the outcome still says whether the guard rails fired).
    pub fn step_before_episode(&mut self, actions: &[LimbAction]) -> SimResult<StepOutcome> {
        self.stats.length = 0;
        self.done = false;
        let out = self.step(actions);
        self.stats.length = 0;
        self.done = false;
        out
    }

    /// The arena's random stream, for an [`EpisodeStart`] to draw its choices from (so that
    /// they replay with the episode).
    pub fn stream(&mut self) -> &mut ChaCha8Rng {
        &mut self.rng
    }

    /// The state of the random stream when the current episode began: with the actions taken
    /// since, it determines the arena exactly (see [`Env::replay_episode`]).
    pub fn episode_start(&self) -> RngState {
        RngState::of(&self.episode_start)
    }

    /// Rebuilds an episode bit for bit: restarts it from `start` (an earlier
    /// [`Env::episode_start`]) and steps `actions` (`steps × num_limbs`, step-major) through
    /// it. Used to resume training exactly; errors if the actions end the episode early.
    pub fn replay_episode(&mut self, start: &RngState, actions: &[LimbAction]) -> SimResult<()> {
        let n = self.cfg.episode.num_limbs;
        if !actions.len().is_multiple_of(n) {
            return Err(SimError::ActionCount {
                expected: n * actions.len().div_ceil(n),
                got: actions.len(),
            });
        }
        self.rng = start.to_rng();
        self.reset(None);
        for (k, a) in actions.chunks_exact(n).enumerate() {
            let o = self.step(a)?;
            if (o.terminated || o.truncated) && (k + 1) * n < actions.len() {
                return Err(SimError::invalid(
                    "replayed actions",
                    actions.len() / n,
                    &format!("at most {} steps: the episode ended there", k + 1),
                ));
            }
        }
        Ok(())
    }

    /// Advances the arena by one control step. `actions` holds one action per limb.
    ///
    /// After an episode has ended (`terminated` or `truncated`), call [`Env::reset`]; a step
    /// on a finished episode is an error-free no-op that returns the same flags.
    pub fn step(&mut self, actions: &[LimbAction]) -> SimResult<StepOutcome> {
        let n = self.bodies.len();
        if actions.len() != n {
            return Err(SimError::ActionCount {
                expected: n,
                got: actions.len(),
            });
        }
        for (i, a) in actions.iter().enumerate() {
            for (c, &v) in a.torque.iter().enumerate() {
                if !v.is_finite() {
                    return Err(SimError::NonFiniteAction {
                        limb: i,
                        component: c,
                        value: v,
                    });
                }
            }
        }
        if self.done {
            return Ok(self.outcome_of_finished());
        }
        if self.cfg.episode.morphology == Morphology::Dynamic {
            self.apply_morphology(actions);
        }
        self.freeze_assemblies_for_reward();
        self.apply_forces(actions);
        let t0 = std::time::Instant::now();
        self.world.step();
        self.physics_time += t0.elapsed();
        self.cap_angular_speed();
        self.read_states();
        self.release_separated_pairs();
        self.stats.length += 1;
        let unstable = !self.states_are_sane();
        if unstable {
            self.sanitize_states();
        }
        self.update_touches();
        self.compute_rewards();
        self.write_observations();
        self.update_assembly_stats();
        let mean_reward = self.rewards.iter().map(|&r| r as f64).sum::<f64>() / n as f64;
        self.stats.score += mean_reward;
        self.stats.unstable = unstable;
        let truncated = !unstable && self.stats.length >= self.cfg.episode.max_steps;
        self.done = unstable || truncated;
        Ok(StepOutcome {
            terminated: unstable,
            truncated,
            unstable,
        })
    }

    fn outcome_of_finished(&self) -> StepOutcome {
        StepOutcome {
            terminated: self.stats.unstable,
            truncated: !self.stats.unstable,
            unstable: self.stats.unstable,
        }
    }

    // ----- read access -----

    /// The configuration this arena was built from.
    pub fn config(&self) -> &EnvConfig {
        &self.cfg
    }

    /// Number of limbs.
    pub fn num_limbs(&self) -> usize {
        self.bodies.len()
    }

    /// Observations of all limbs, `num_limbs × OBS_DIM`, limb-major (layout in [`crate::obs`]).
    pub fn observations(&self) -> &[f32] {
        &self.obs
    }

    /// Reward of each limb for the last step (0 after a reset).
    pub fn rewards(&self) -> &[f32] {
        &self.rewards
    }

    /// The assembly graph after the last step.
    pub fn graph(&self) -> &AssemblyGraph {
        &self.graph
    }

    /// World-frame state of each limb after the last step.
    pub fn limb_states(&self) -> &[LimbState] {
        &self.states
    }

    /// Touch state (parent end, child end) of each limb after the last step.
    pub fn touches(&self) -> &[[Touch; 2]] {
        &self.touches
    }

    /// The gust applied to each limb in the last step, if any.
    pub fn gusts(&self) -> &[Option<Gust>] {
        &self.applied_gusts
    }

    /// The ground of the current episode.
    pub fn terrain(&self) -> &Terrain {
        &self.terrain
    }

    /// Totals of the current (or just finished) episode.
    pub fn episode_stats(&self) -> &EpisodeStats {
        &self.stats
    }

    /// Wall time this arena has spent inside Rapier's step (`PhysicsWorld::step`) since it
    /// was built: with the time of whole [`Env::step`] calls, the share of a step that is
    /// Rapier's and the share that is this crate's layer (docking, sensors, rewards,
    /// observations). Reported by `limbs bench`; it does not affect the simulation.
    pub fn physics_time(&self) -> std::time::Duration {
        self.physics_time
    }

    /// Whether the current episode has ended.
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// Whether the magnet is still pulling limb `child` in (its ball joint not yet locked).
    pub fn is_docking(&self, child: usize) -> bool {
        self.docks[child].is_some_and(|d| !d.is_complete())
    }
}

#[inline]
fn to_vec(a: [f32; 3]) -> Vector {
    Vector::new(a[0], a[1], a[2])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario;

    /// Random actions: uniform torques in [−1, 1]³, `link` with probability 0.3 and
    /// `unlink` with 0.02 per limb and step (the draws of `controllers::RandomController`).
    fn random_actions(rng: &mut ChaCha8Rng, actions: &mut [LimbAction]) {
        for a in actions.iter_mut() {
            *a = LimbAction {
                torque: [
                    rng.random_range(-1.0..=1.0),
                    rng.random_range(-1.0..=1.0),
                    rng.random_range(-1.0..=1.0),
                ],
                link: rng.random::<f32>() < 0.3,
                unlink: rng.random::<f32>() < 0.02,
            };
        }
    }

    /// Runs random actions in a crowded arena of `n` limbs and checks, every step, that no
    /// docked parent–child pair and no pair of siblings has an active contact, while other
    /// limb pairs still do touch. With `world.unlink_contacts = "once_apart"`, an unlinked
    /// pair stays excluded only while its capsules overlap. Returns (sibling pairs seen, other
    /// limb contacts seen, unlinked pairs held apart while overlapping).
    fn excluded_pairs_never_touch(n: usize, unlink_contacts: &str) -> (usize, usize, usize) {
        let cfg = scenario::load("standup")
            .unwrap()
            .with_overrides(&[
                format!("episode.num_limbs={n}"),
                "episode.spawn_spacing=0.8".into(),
                format!("world.unlink_contacts=\"{unlink_contacts}\""),
                // Siblings need a parent end that holds several children (the stand-up
                // scenario's limb holds one).
                "limb.max_children=0".into(),
            ])
            .unwrap();
        let mut env = Env::new(cfg, 3).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut actions = vec![LimbAction::default(); n];
        let (mut siblings_seen, mut others_touching, mut held) = (0, 0, 0);
        let half = env.cfg.limb.half_segment();
        for _ in 0..400 {
            random_actions(&mut rng, &mut actions);
            env.step(&actions).unwrap();
            let touching = |a: usize, b: usize| {
                env.world
                    .narrow_phase
                    .contact_pair(env.colliders[a], env.colliders[b])
                    .is_some_and(|p| p.has_any_active_contact())
            };
            for a in 0..n {
                for b in a + 1..n {
                    let (pa, pb) = (env.graph.parent(a), env.graph.parent(b));
                    let docked = pa == Some(b) || pb == Some(a);
                    let siblings = pa.is_some() && pa == pb;
                    siblings_seen += siblings as usize;
                    if docked || siblings {
                        assert!(!touching(a, b), "limbs {a} and {b} touch");
                        assert!(env.exclusions.is_excluded(a, b));
                    } else if env.exclusions.is_excluded(a, b) {
                        // Only an unlinked pair whose capsules still overlap.
                        let (p1, q1) = env.states[a].segment(half);
                        let (p2, q2) = env.states[b].segment(half);
                        let d = segment_segment_distance(p1, q1, p2, q2);
                        assert!(unlink_contacts == "once_apart", "{a}-{b} excluded");
                        assert!(
                            d < 2.0 * env.cfg.limb.radius,
                            "{a}-{b} apart ({d} m) but excluded"
                        );
                        assert!(
                            env.separating.contains(&(a, b)) || env.separating.contains(&(b, a))
                        );
                        held += 1;
                    } else {
                        others_touching += touching(a, b) as usize;
                    }
                }
            }
        }
        (siblings_seen, others_touching, held)
    }

    #[test]
    fn docked_and_sibling_limbs_never_touch_others_do() {
        // 12 limbs: every pair has collision groups; 34: pairs beyond limb 30 use joints.
        for n in [12, 34] {
            let (siblings, others, held) = excluded_pairs_never_touch(n, "at_once");
            assert!(siblings > 0, "{n} limbs: no siblings formed");
            assert!(others > 0, "{n} limbs: no other limb contacts");
            assert_eq!(held, 0);
        }
    }

    #[test]
    fn unlinked_pairs_touch_again_only_once_apart_when_asked() {
        for n in [12, 34] {
            let (siblings, others, held) = excluded_pairs_never_touch(n, "once_apart");
            assert!(siblings > 0 && others > 0, "{n} limbs");
            assert!(
                held > 0,
                "{n} limbs: no unlinked pair was held while overlapping"
            );
        }
    }
}
