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

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::math::{Rotation, Vector};
use rapier3d::prelude::*;

use crate::config::{Actuation, EnvConfig, Morphology, Task};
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
    gusts: Vec<Gust>,
    applied_gusts: Vec<Option<Gust>>,
    states: Vec<LimbState>,
    touches: Vec<[Touch; 2]>,
    obs: Vec<f32>,
    rewards: Vec<f32>,
    stats: EpisodeStats,
    done: bool,
    // Scratch, kept to avoid allocation in `step`.
    assembly_scratch: Vec<f32>,
    assembly_of_step: Vec<u32>,
    num_assemblies_step: usize,
}

impl Env {
    /// Validates `cfg` and starts the first episode from `seed`.
    pub fn new(cfg: EnvConfig, seed: u64) -> SimResult<Self> {
        cfg.validate()?;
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
            gusts: vec![Gust::default(); n],
            applied_gusts: vec![None; n],
            states: vec![LimbState::default(); n],
            touches: vec![[Touch::Nothing; 2]; n],
            obs: vec![0.0; n * OBS_DIM],
            rewards: vec![0.0; n],
            stats: EpisodeStats::default(),
            done: false,
            assembly_scratch: Vec::with_capacity(2 * n),
            assembly_of_step: vec![0; n],
            num_assemblies_step: n,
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
        self.gusts.iter_mut().for_each(|g| *g = Gust::default());
        self.applied_gusts.iter_mut().for_each(|g| *g = None);
        self.bodies.clear();
        self.colliders.clear();
        let placements = self.spawn_placements();
        for (i, (p, q)) in placements.into_iter().enumerate() {
            let (body, collider) = physics::insert_limb(&mut self.world, &self.cfg, i, p, q);
            self.bodies.push(body);
            self.colliders.push(collider);
        }
        if self.cfg.episode.morphology == Morphology::Chain {
            let half = 0.5 * self.cfg.limb.length;
            for k in 1..n {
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
        self.stats = EpisodeStats::default();
        self.done = false;
        self.read_states();
        self.update_touches();
        self.rewards.iter_mut().for_each(|r| *r = 0.0);
        self.write_observations();
        self.update_assembly_stats();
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
        self.world.step();
        self.cap_angular_speed();
        self.read_states();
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

    fn apply_morphology(&mut self, actions: &[LimbAction]) {
        for (i, a) in actions.iter().enumerate() {
            let Some(parent) = self.graph.parent(i).filter(|_| a.unlink) else {
                continue;
            };
            if let Some(joint) = self.docks[i].take().and_then(|d| d.joint) {
                self.world.remove_impulse_joint(joint);
            }
            let (world, colliders) = (&mut self.world, &self.colliders);
            self.exclusions.allow(world, colliders, parent, i);
            for &sibling in self.graph.children(parent) {
                self.exclusions.allow(world, colliders, sibling as usize, i);
            }
            self.graph.unlink(i);
        }
        let range = self.cfg.limb.magnet_range * self.cfg.limb.length;
        let half = 0.5 * self.cfg.limb.length;
        for (i, a) in actions.iter().enumerate() {
            if !a.link {
                continue;
            }
            let Some((j, _)) = self.nearest_linkable(i, range) else {
                continue;
            };
            let dock =
                physics::create_dock(&mut self.world, self.bodies[i], self.bodies[j], half, false);
            self.docks[j] = Some(dock);
            let (world, bodies, colliders) = (&mut self.world, &self.bodies, &self.colliders);
            self.exclusions.exclude(world, bodies, colliders, i, j);
            for &sibling in self.graph.children(i) {
                self.exclusions
                    .exclude(world, bodies, colliders, j, sibling as usize);
            }
            self.graph.link(i, j);
        }
    }

    /// Nearest child end that limb `i` could link to within `range` metres of its parent end:
    /// `(limb, squared distance)`. Ties go to the lower index.
    fn nearest_linkable(&self, i: usize, range: f32) -> Option<(usize, f32)> {
        let p = self.states[i].parent_end;
        let mut best: Option<(usize, f32)> = None;
        let r2 = range * range;
        for j in 0..self.states.len() {
            if !self.graph.can_link(i, j) {
                continue;
            }
            let d2 = dist2(p, self.states[j].child_end);
            if d2 <= r2 && best.is_none_or(|(_, b)| d2 < b) {
                best = Some((j, d2));
            }
        }
        best
    }

    fn freeze_assemblies_for_reward(&mut self) {
        let n = self.bodies.len();
        self.num_assemblies_step = self.graph.num_assemblies();
        for i in 0..n {
            self.assembly_of_step[i] = self.graph.assembly_of(i) as u32;
        }
        if self.cfg.task == Task::Locomotion {
            // Centre-of-mass x of each assembly before the physics (equal limb masses).
            let k = self.num_assemblies_step;
            self.assembly_scratch.clear();
            self.assembly_scratch.resize(2 * k, 0.0);
            for i in 0..n {
                let a = self.assembly_of_step[i] as usize;
                self.assembly_scratch[a] += self.states[i].position[0];
                self.assembly_scratch[k + a] += 1.0;
            }
            for a in 0..k {
                self.assembly_scratch[a] /= self.assembly_scratch[k + a];
            }
        }
    }

    fn apply_forces(&mut self, actions: &[LimbAction]) {
        let l = &self.cfg.limb;
        let half = 0.5 * l.length;
        let axial_max = l.max_torque * l.axial_torque_scale;
        let buoyancy = if self.cfg.water.enabled {
            self.cfg.water.buoyancy * l.mass * self.cfg.world.gravity
        } else {
            0.0
        };
        for i in 0..self.bodies.len() {
            let gust = if self.cfg.wind.enabled {
                advance_gust(
                    &mut self.gusts[i],
                    &self.cfg.wind,
                    self.cfg.world.dt,
                    half,
                    &mut self.rng,
                )
            } else {
                None
            };
            self.applied_gusts[i] = gust;
            let body = &mut self.world.bodies[self.bodies[i]];
            body.reset_forces(false);
            body.reset_torques(false);
            if buoyancy > 0.0 {
                body.add_force(Vector::new(0.0, 0.0, buoyancy), false);
            }
            if let Some(g) = gust {
                let point = body
                    .position()
                    .transform_point(Vector::new(0.0, 0.0, g.axial_offset));
                body.add_force_at_point(to_vec(g.force), point, false);
            }
        }
        for (child, dock) in self.docks.iter_mut().enumerate() {
            if let (Some(d), Some(parent)) = (dock.as_mut(), self.graph.parent(child)) {
                physics::pull_dock(
                    &mut self.world,
                    d,
                    self.bodies[parent],
                    self.bodies[child],
                    half,
                    l.magnet_stiffness,
                    l.magnet_damping,
                    l.magnet_force,
                );
            }
        }
        for (i, a) in actions.iter().enumerate() {
            let t = a.torque;
            let body = &mut self.world.bodies[self.bodies[i]];
            let rot = *body.rotation();
            // Angular velocity in the limb frame, for the motor's torque–speed line.
            let w = rot.inverse() * body.angvel();
            let fade = |tau: f32, w: f32| {
                if tau * w > 0.0 {
                    tau * (1.0 - w.abs() / l.motor_speed).max(0.0)
                } else {
                    tau
                }
            };
            let local = Vector::new(
                fade(t[0].clamp(-1.0, 1.0) * l.max_torque, w.x),
                fade(t[1].clamp(-1.0, 1.0) * l.max_torque, w.y),
                fade(t[2].clamp(-1.0, 1.0) * axial_max, w.z),
            );
            let world_torque = rot * local;
            match l.actuation {
                Actuation::SelfTorque => body.add_torque(world_torque, false),
                Actuation::Joint => {
                    if let Some(p) = self.graph.parent(i) {
                        body.add_torque(world_torque, false);
                        self.world.bodies[self.bodies[p]].add_torque(-world_torque, false);
                    }
                }
            }
        }
    }

    fn cap_angular_speed(&mut self) {
        let cap = self.cfg.limb.max_angular_speed;
        for &h in &self.bodies {
            let body = &mut self.world.bodies[h];
            let w = body.angvel();
            let s = w.length();
            if s > cap {
                body.set_angvel(w * (cap / s), false);
            }
        }
    }

    fn read_states(&mut self) {
        let half = 0.5 * self.cfg.limb.length;
        for (i, &h) in self.bodies.iter().enumerate() {
            let b = &self.world.bodies[h];
            let p = b.translation();
            let q = *b.rotation();
            let axis = q * Vector::Z;
            let v = b.linvel();
            let w = b.angvel();
            self.states[i] = LimbState {
                position: p.into(),
                orientation: [q.x, q.y, q.z, q.w],
                linear_velocity: v.into(),
                angular_velocity: w.into(),
                parent_end: (p + axis * half).into(),
                child_end: (p - axis * half).into(),
            };
        }
    }

    fn states_are_sane(&self) -> bool {
        if !self.world.quarantine().is_empty() {
            return false;
        }
        let vmax2 = self.cfg.world.max_linear_speed.powi(2);
        let t = &self.terrain;
        let (x0, x1) = (t.x_min - PIT_MARGIN, t.x_max() + PIT_MARGIN);
        let (y0, y1) = (t.y_min - PIT_MARGIN, -t.y_min + PIT_MARGIN);
        let z0 = t.pit_floor - 2.0 * self.cfg.limb.length;
        self.states.iter().all(|s| {
            let finite = s.position.iter().all(|v| v.is_finite())
                && s.linear_velocity.iter().all(|v| v.is_finite())
                && s.angular_velocity.iter().all(|v| v.is_finite())
                && s.orientation.iter().all(|v| v.is_finite());
            let [x, y, z] = s.position;
            let v = s.linear_velocity;
            finite
                && v[0] * v[0] + v[1] * v[1] + v[2] * v[2] <= vmax2
                && (x0..=x1).contains(&x)
                && (y0..=y1).contains(&y)
                && (z0..=1000.0).contains(&z)
        })
    }

    /// Replaces non-finite state components by zeros, so that no NaN reaches an observation.
    fn sanitize_states(&mut self) {
        let clean = |v: &mut [f32]| {
            for x in v {
                if !x.is_finite() {
                    *x = 0.0;
                }
            }
        };
        for s in &mut self.states {
            clean(&mut s.position);
            clean(&mut s.linear_velocity);
            clean(&mut s.angular_velocity);
            clean(&mut s.parent_end);
            clean(&mut s.child_end);
            if !s.orientation.iter().all(|v| v.is_finite()) {
                s.orientation = [0.0, 0.0, 0.0, 1.0];
            }
        }
    }

    fn update_touches(&mut self) {
        let l = &self.cfg.limb;
        let hs = l.half_segment();
        let floor_reach = l.radius + TOUCH_TOLERANCE;
        let limb_reach = 2.0 * l.radius + TOUCH_TOLERANCE;
        // A point farther than this from a limb's centre is out of its reach (exact bound).
        let centre_reach2 = (hs + limb_reach) * (hs + limb_reach);
        let n = self.states.len();
        for i in 0..n {
            let (child_c, parent_c) = self.states[i].segment(hs);
            let mut out = [Touch::Nothing; 2];
            for (k, c) in [parent_c, child_c].into_iter().enumerate() {
                if self.terrain.distance_to_ground(c, floor_reach + 0.01) <= floor_reach {
                    out[k] = Touch::Floor;
                    continue;
                }
                for j in 0..n {
                    if j == i || dist2(c, self.states[j].position) > centre_reach2 {
                        continue;
                    }
                    let (a, b) = self.states[j].segment(hs);
                    if point_segment_distance(c, a, b) <= limb_reach {
                        out[k] = Touch::Limb;
                        break;
                    }
                }
            }
            self.touches[i] = out;
        }
    }

    fn compute_rewards(&mut self) {
        let n = self.states.len();
        let k = self.num_assemblies_step;
        match self.cfg.task {
            Task::Standup => {
                let (hs, r) = (self.cfg.limb.half_segment(), self.cfg.limb.radius);
                self.assembly_scratch.clear();
                self.assembly_scratch.resize(k, f32::MIN);
                for i in 0..n {
                    let a = self.assembly_of_step[i] as usize;
                    let top = self.states[i].top(hs, r);
                    if top > self.assembly_scratch[a] {
                        self.assembly_scratch[a] = top;
                    }
                }
                for i in 0..n {
                    self.rewards[i] = self.assembly_scratch[self.assembly_of_step[i] as usize];
                }
            }
            Task::Locomotion => {
                // assembly_scratch[0..k] holds the x before; [k..2k] the limb counts.
                let base = self.assembly_scratch.len();
                self.assembly_scratch.resize(base + k, 0.0);
                for i in 0..n {
                    let a = self.assembly_of_step[i] as usize;
                    self.assembly_scratch[base + a] += self.states[i].position[0];
                }
                for i in 0..n {
                    let a = self.assembly_of_step[i] as usize;
                    let after = self.assembly_scratch[base + a] / self.assembly_scratch[k + a];
                    self.rewards[i] = after - self.assembly_scratch[a];
                }
            }
        }
    }

    fn write_observations(&mut self) {
        let l = &self.cfg.limb;
        let sense2 = (l.link_sensor_range * l.length).powi(2);
        let side = obs::HEIGHT_GRID_SIDE;
        for i in 0..self.states.len() {
            let s = self.states[i];
            let target = self.nearest_linkable(i, f32::INFINITY);
            let o = &mut self.obs[i * OBS_DIM..(i + 1) * OBS_DIM];
            o[obs::POSITION..obs::POSITION + 3].copy_from_slice(&s.position);
            o[obs::LINEAR_VELOCITY..obs::LINEAR_VELOCITY + 3].copy_from_slice(&s.linear_velocity);
            o[obs::ORIENTATION..obs::ORIENTATION + 4].copy_from_slice(&s.orientation);
            o[obs::ANGULAR_VELOCITY..obs::ANGULAR_VELOCITY + 3]
                .copy_from_slice(&s.angular_velocity);
            match target {
                Some((j, d2)) if d2 <= sense2 => {
                    let c = self.states[j].child_end;
                    for k in 0..3 {
                        o[obs::LINK_TARGET + k] = c[k] - s.parent_end[k];
                    }
                    o[obs::LINK_TARGET_FOUND] = 1.0;
                }
                _ => {
                    o[obs::LINK_TARGET..obs::LINK_TARGET + 3].fill(0.0);
                    o[obs::LINK_TARGET_FOUND] = 0.0;
                }
            }
            o[obs::PARENT_TOUCH..obs::PARENT_TOUCH + 3]
                .copy_from_slice(&self.touches[i][0].one_hot());
            o[obs::CHILD_TOUCH..obs::CHILD_TOUCH + 3]
                .copy_from_slice(&self.touches[i][1].one_hot());
            self.terrain.sample_grid(
                s.position[0],
                s.position[1],
                l.height_grid_spacing,
                side,
                &mut o[obs::HEIGHT_GRID..obs::HEIGHT_GRID + side * side],
            );
        }
    }

    fn update_assembly_stats(&mut self) {
        let n = self.states.len();
        self.stats.mean_assembly_size = n as f32 / self.graph.num_assemblies() as f32;
        self.stats.max_assembly_size = self.graph.max_assembly_size();
    }

    /// Spawn poses: random positions in the spawn square (side `spawn_spacing·sqrt(N)`,
    /// clipped to the terrain's spawn band), random headings, lying horizontally just above
    /// the ground, no two capsules closer than `2·radius + 0.05` m. For `chain`, one straight
    /// line of limbs through the spawn centre with a random heading.
    fn spawn_placements(&mut self) -> Vec<(Vector, Rotation)> {
        let n = self.cfg.episode.num_limbs;
        let l = self.cfg.limb.clone();
        let e = &self.cfg.episode;
        let half = 0.5 * l.length;
        let centre_x = self.cfg.terrain.spawn_x;
        let band = (self.cfg.terrain.spawn_half_width() - half).max(0.0);
        let lift = l.radius + e.spawn_clearance;
        let ground_under = |t: &Terrain, c: [f32; 3], d: [f32; 3]| -> f32 {
            (0..=8)
                .map(|k| {
                    let s = (k as f32 / 8.0 - 0.5) * l.length;
                    t.height_at(c[0] + d[0] * s, c[1] + d[1] * s)
                })
                .fold(f32::MIN, f32::max)
        };
        if e.morphology == Morphology::Chain {
            let yaw = self.rng.random::<f32>() * std::f32::consts::TAU;
            let d = [yaw.cos(), yaw.sin(), 0.0];
            let q = Rotation::from_rotation_arc(Vector::Z, to_vec(d));
            let total = n as f32 * l.length;
            let mut out = Vec::with_capacity(n);
            for k in 0..n {
                let s = -0.5 * total + (k as f32 + 0.5) * l.length;
                let c = [centre_x + d[0] * s, d[1] * s, 0.0];
                out.push(c);
            }
            let z = out
                .iter()
                .map(|c| ground_under(&self.terrain, *c, d))
                .fold(f32::MIN, f32::max)
                + lift;
            return out
                .into_iter()
                .map(|c| (Vector::new(c[0], c[1], z), q))
                .collect();
        }
        let mut side = e.spawn_spacing * (n as f32).sqrt();
        let min_gap = 2.0 * l.radius + 0.05;
        let hs = l.half_segment();
        let mut placed: Vec<([f32; 3], [f32; 3], [f32; 3])> = Vec::with_capacity(n);
        let mut tries = 0;
        while placed.len() < n {
            tries += 1;
            if tries % 500 == 0 {
                side *= 1.1;
            }
            let x = centre_x + (self.rng.random::<f32>() - 0.5) * side;
            let y = ((self.rng.random::<f32>() - 0.5) * side).clamp(-band, band);
            let yaw = self.rng.random::<f32>() * std::f32::consts::TAU;
            let d = [yaw.cos(), yaw.sin(), 0.0];
            let a = [x - d[0] * hs, y - d[1] * hs, 0.0];
            let b = [x + d[0] * hs, y + d[1] * hs, 0.0];
            if placed
                .iter()
                .any(|(_, pa, pb)| segment_segment_distance(a, b, *pa, *pb) < min_gap)
            {
                continue;
            }
            placed.push(([x, y, yaw], a, b));
        }
        placed
            .into_iter()
            .map(|([x, y, yaw], _, _)| {
                let d = [yaw.cos(), yaw.sin(), 0.0];
                let z = ground_under(&self.terrain, [x, y, 0.0], d) + lift;
                (
                    Vector::new(x, y, z),
                    Rotation::from_rotation_arc(Vector::Z, to_vec(d)),
                )
            })
            .collect()
    }

    /// Moves limb `i` to `position` (m, world) with `orientation` (`[x, y, z, w]`, normalised
    /// here) and `linear_velocity` (m/s), at rest otherwise, and refreshes sensors and
    /// observations. For tests and hand-made set-ups; joints are not moved along.
    pub fn place_limb(
        &mut self,
        i: usize,
        position: [f32; 3],
        orientation: [f32; 4],
        linear_velocity: [f32; 3],
    ) -> SimResult<()> {
        if i >= self.bodies.len() {
            return Err(SimError::invalid(
                "limb index",
                i,
                &format!("an index in 0..{}", self.bodies.len()),
            ));
        }
        let all_finite = position
            .iter()
            .chain(&orientation)
            .chain(&linear_velocity)
            .all(|v| v.is_finite());
        let [x, y, z, w] = orientation;
        let norm = (x * x + y * y + z * z + w * w).sqrt();
        if !all_finite || norm < 1e-6 {
            return Err(SimError::invalid(
                "place_limb pose",
                format!("{position:?} {orientation:?} {linear_velocity:?}"),
                "finite numbers and a non-zero quaternion",
            ));
        }
        let q = Rotation::from_xyzw(x / norm, y / norm, z / norm, w / norm);
        let body = &mut self.world.bodies[self.bodies[i]];
        body.set_position(rapier3d::math::Pose::from_parts(to_vec(position), q), true);
        body.set_linvel(to_vec(linear_velocity), true);
        body.set_angvel(Vector::ZERO, true);
        self.read_states();
        self.update_touches();
        self.write_observations();
        Ok(())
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

/// The exact state of a ChaCha8 random stream (key, stream and word position), serialisable:
/// checkpoints store where an arena's stream stood when its episode began
/// ([`Env::episode_start`]) and the trainer's sampling and shuffling streams.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct RngState {
    /// The 256-bit ChaCha key.
    pub key: [u8; 32],
    /// The ChaCha stream.
    pub stream: u64,
    /// Position in the stream in 32-bit words, as (high, low) 64-bit halves.
    pub word_pos: [u64; 2],
}

impl RngState {
    /// Captures the state of `rng`.
    pub fn of(rng: &ChaCha8Rng) -> Self {
        let pos = rng.get_word_pos();
        Self {
            key: rng.get_seed(),
            stream: rng.get_stream(),
            word_pos: [(pos >> 64) as u64, pos as u64],
        }
    }

    /// A generator in exactly the captured state.
    pub fn to_rng(&self) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::from_seed(self.key);
        rng.set_stream(self.stream);
        rng.set_word_pos(((self.word_pos[0] as u128) << 64) | self.word_pos[1] as u128);
        rng
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controllers::{Controller, RandomController};
    use crate::scenario;

    /// Runs random actions in a crowded arena of `n` limbs and checks, every step, that no
    /// docked parent–child pair and no pair of siblings has an active contact, while other
    /// limb pairs still do touch. Returns (sibling pairs seen, other limb contacts seen).
    fn excluded_pairs_never_touch(n: usize) -> (usize, usize) {
        let cfg = scenario::load("standup")
            .unwrap()
            .with_overrides(&[
                format!("episode.num_limbs={n}"),
                "episode.spawn_spacing=0.8".into(),
            ])
            .unwrap();
        let mut env = Env::new(cfg, 3).unwrap();
        let mut policy = RandomController::new(4);
        policy.p_link = 0.3;
        let mut actions = vec![LimbAction::default(); n];
        let (mut siblings_seen, mut others_touching) = (0, 0);
        for _ in 0..400 {
            policy.act(&env, &mut actions);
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
                    } else {
                        others_touching += touching(a, b) as usize;
                        assert!(!env.exclusions.is_excluded(a, b), "{a}-{b} excluded");
                    }
                }
            }
        }
        (siblings_seen, others_touching)
    }

    #[test]
    fn docked_and_sibling_limbs_never_touch_others_do() {
        // 12 limbs: every pair has collision groups; 34: pairs beyond limb 30 use joints.
        for n in [12, 34] {
            let (siblings, others) = excluded_pairs_never_touch(n);
            assert!(siblings > 0, "{n} limbs: no siblings formed");
            assert!(others > 0, "{n} limbs: no other limb contacts");
        }
    }
}
