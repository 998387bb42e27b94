//! A batch of arenas stepped together, with auto-reset and optional threads.
//!
//! Buffers are contiguous and environment-major: observations are
//! `num_envs × num_limbs × OBS_DIM`, rewards `num_envs × num_limbs`, flags `num_envs`.
//! When an episode ends in `step`, its final observation is copied to
//! [`VecEnv::final_observations`] (for bootstrapping a truncated episode) and its stats are
//! queued in [`VecEnv::finished_episodes`]. What happens next is the batch's [`Autoreset`]
//! mode: by default ([`Autoreset::SameStep`], Stable-Baselines' and EnvPool's convention,
//! what the trainer uses) the environment is reset at once, so the observation returned for
//! it is the first of the next episode; with [`Autoreset::NextStep`] (Gymnasium's default
//! for vector environments) the step returns the final observation and the *next* step
//! resets that environment instead of stepping it (its actions ignored, reward 0, both
//! flags false).

use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::config::EnvConfig;
use crate::env::{Env, EpisodeStart, EpisodeStats, LimbAction, PaperStart, StepOutcome};
use crate::error::{SimError, SimResult};
use crate::forest::Forest;
use crate::graph::AssemblyGraph;
use crate::obs::OBS_DIM;

/// Seed of environment `k` of a batch seeded with `seed`: independent streams, reproducible.
pub fn env_seed(seed: u64, k: usize) -> u64 {
    seed.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add((k as u64).wrapping_mul(0xD1B5_4A32_D192_ED03))
        ^ 0x5851_F42D_4C95_7F2D
}

/// When an environment whose episode ended starts its next one (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Autoreset {
    /// Reset inside the step that ended the episode; the step returns the new episode's
    /// first observation (the final one is in [`VecEnv::final_observations`]).
    #[default]
    SameStep,
    /// The step that ends the episode returns its final observation; the next step resets
    /// the environment instead of stepping it.
    NextStep,
}

/// A finished episode, as reported by [`VecEnv::finished_episodes`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FinishedEpisode {
    /// Index of the environment in the batch.
    pub env: usize,
    /// Its totals.
    pub stats: EpisodeStats,
}

/// Spins while `busy()` holds, for at most about `limit`; the clock is read every 64 checks
/// (reading it is a call into the kernel's vDSO, dearer than the check).
fn spin_while(busy: impl Fn() -> bool, limit: Duration) {
    let start = Instant::now();
    loop {
        for _ in 0..64 {
            if !busy() {
                return;
            }
            std::hint::spin_loop();
        }
        if start.elapsed() >= limit {
            return;
        }
    }
}

/// Steps the first share on the calling thread and the others on `helpers`; returns when
/// all are done. The caller spins for up to [`CALLER_SPIN`] for the helpers' shares before
/// blocking, so that a share finishing a little after the caller's costs no wake-up.
fn step_beside<'a>(
    helpers: &rayon::ThreadPool,
    mut shares: impl Iterator<Item = Share<'a>>,
    n: usize,
) {
    let done = AtomicUsize::new(0);
    helpers.in_place_scope(|scope| {
        let Some(mine) = shares.next() else {
            return;
        };
        let mut spawned = 0;
        for share in shares {
            spawned += 1;
            let done = &done;
            scope.spawn(move |_| {
                share.run(n);
                done.fetch_add(1, Ordering::Release);
            });
        }
        mine.run(n);
        spin_while(|| done.load(Ordering::Acquire) < spawned, CALLER_SPIN);
    });
}

/// `num_envs` arenas of the same config.
pub struct VecEnv {
    envs: Vec<Env>,
    pool: Option<Arc<rayon::ThreadPool>>,
    autoreset: Autoreset,
    /// Per environment: its episode ended and it resets at the next step ([`Autoreset::NextStep`]).
    pending_reset: Vec<bool>,
    outcomes: Vec<StepOutcome>,
    obs: Vec<f32>,
    final_obs: Vec<f32>,
    final_graphs: Vec<AssemblyGraph>,
    forest: Forest,
    rewards: Vec<f32>,
    finished: Vec<FinishedEpisode>,
    num_limbs: usize,
    /// How long the pool's threads stay awake after a step ([`Self::with_linger`]).
    linger: Duration,
    /// Bumped when a step begins and by [`Self::stop_lingering`]: a lingering thread stops
    /// spinning when it changes.
    steps_begun: Arc<AtomicU64>,
    /// For a caller outside `pool`: `threads − 1` helper threads that step their shares of
    /// the batch while the caller steps the first share itself (built at its first step).
    helpers: Option<Arc<rayon::ThreadPool>>,
}

/// How long a caller stepping beside the helpers spins for their shares before blocking.
const CALLER_SPIN: Duration = Duration::from_millis(1);

/// Steps one environment, or starts its next episode when a reset is pending.
fn step_slot(
    env: &mut Env,
    actions: &[LimbAction],
    out: &mut StepOutcome,
    pending: &mut bool,
) -> SimResult<()> {
    if *pending {
        // Next-step auto-reset: this step starts the next episode instead.
        env.reset(None);
        *pending = false;
        *out = StepOutcome::default();
    } else {
        *out = env.step(actions)?;
    }
    Ok(())
}

/// Contiguous slices of the batch's per-environment state: what one thread steps.
struct Share<'a> {
    envs: &'a mut [Env],
    actions: &'a [LimbAction],
    outcomes: &'a mut [StepOutcome],
    pending: &'a mut [bool],
    results: &'a mut [SimResult<()>],
}

impl Share<'_> {
    fn run(self, n: usize) {
        for ((((env, acts), out), pending), result) in self
            .envs
            .iter_mut()
            .zip(self.actions.chunks(n))
            .zip(self.outcomes.iter_mut())
            .zip(self.pending.iter_mut())
            .zip(self.results.iter_mut())
        {
            *result = step_slot(env, acts, out, pending);
        }
    }
}

/// The most threads a batch steps on (more than any machine this runs on has cores; a
/// larger number is a typo, refused before any thread is started).
pub const MAX_THREADS: usize = 256;

/// The most arenas one batch holds (each is a physics world of its own: this bounds the
/// batch's memory; an evaluation steps one per episode).
pub const MAX_ENVS: usize = 10_000;

impl VecEnv {
    /// Builds `num_envs` arenas seeded by [`env_seed`]; `threads > 1` steps them on a
    /// dedicated pool of that many threads (results are identical for any thread count).
    /// A [`Self::step`] called from inside that pool (a loop under [`Self::thread_pool`]'s
    /// `install`) lets rayon split the batch; one called from any other thread steps the
    /// first of `threads` contiguous shares on the calling thread and the others on
    /// `threads − 1` helper threads, so that a step hands work over once instead of
    /// waking a pool and then the caller.
    pub fn new(cfg: EnvConfig, num_envs: usize, seed: u64, threads: usize) -> SimResult<Self> {
        Self::with_start(cfg, num_envs, seed, threads, Arc::new(PaperStart))
    }

    /// [`VecEnv::new`] whose arenas begin every episode as `start` says (a start curriculum;
    /// [`Env::with_start`]).
    pub fn with_start(
        cfg: EnvConfig,
        num_envs: usize,
        seed: u64,
        threads: usize,
        start: Arc<dyn EpisodeStart>,
    ) -> SimResult<Self> {
        if !(1..=MAX_ENVS).contains(&num_envs) {
            return Err(SimError::invalid(
                "num_envs",
                num_envs,
                &format!("an integer in 1..={MAX_ENVS}"),
            ));
        }
        if !(1..=MAX_THREADS).contains(&threads) {
            return Err(SimError::invalid(
                "threads",
                threads,
                &format!("an integer in 1..={MAX_THREADS}"),
            ));
        }
        let envs = (0..num_envs)
            .map(|k| Env::with_start(cfg.clone(), env_seed(seed, k), Arc::clone(&start)))
            .collect::<SimResult<Vec<_>>>()?;
        let pool = match threads {
            1 => None,
            t => Some(Arc::new(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(t)
                    .build()
                    .map_err(|e| {
                        SimError::invalid(
                            "threads",
                            t,
                            &format!("a number of threads the system can start ({e})"),
                        )
                    })?,
            )),
        };
        let n = cfg.episode.num_limbs;
        let mut v = Self {
            envs,
            pool,
            autoreset: Autoreset::SameStep,
            pending_reset: vec![false; num_envs],
            outcomes: vec![StepOutcome::default(); num_envs],
            obs: vec![0.0; num_envs * n * OBS_DIM],
            final_obs: vec![0.0; num_envs * n * OBS_DIM],
            final_graphs: vec![AssemblyGraph::new(n); num_envs],
            forest: Forest::new(),
            rewards: vec![0.0; num_envs * n],
            finished: Vec::new(),
            num_limbs: n,
            linger: Duration::ZERO,
            steps_begun: Arc::new(AtomicU64::new(0)),
            helpers: None,
        };
        v.gather();
        Ok(v)
    }

    /// The batch with auto-reset mode `mode` (the default is [`Autoreset::SameStep`]).
    pub fn with_autoreset(mut self, mode: Autoreset) -> Self {
        self.autoreset = mode;
        self
    }

    /// The batch with its pool's threads kept awake for up to `linger` after every step
    /// (default zero: they go to sleep as soon as the step is done). A caller with work of
    /// its own between steps (a Python loop drawing actions, the trainer's policy acting
    /// inside the pool) otherwise pays, every step, for waking threads that fell asleep in
    /// the gap, which on a virtual machine whose idle CPUs halt costs more than the gap
    /// itself. One thread fewer than the batch has spins (the caller steps a share itself
    /// and its work needs a CPU), checking for the next step; it stops as soon as that step
    /// begins, `linger` has passed or [`Self::stop_lingering`] is called, so a caller busy
    /// with something else for longer loses at most `linger` of each spinning CPU. Results
    /// do not depend on it. No effect with one thread.
    pub fn with_linger(mut self, linger: Duration) -> Self {
        self.linger = linger;
        self
    }

    /// Sends the threads lingering after the last step ([`Self::with_linger`]) back to
    /// their pool at once, for a caller that will not step again soon (the trainer, at the
    /// end of a rollout, so that the update's forks find them free). No effect otherwise.
    pub fn stop_lingering(&self) {
        self.steps_begun.fetch_add(1, Ordering::AcqRel);
    }

    /// The auto-reset mode.
    pub fn autoreset(&self) -> Autoreset {
        self.autoreset
    }

    /// The pool the arenas step on (`None` with one thread). A caller that runs its own
    /// loop inside it (`pool.install`) shares its threads with the stepping, so that no
    /// thread of the pool spins against the caller's work between steps.
    pub fn thread_pool(&self) -> Option<Arc<rayon::ThreadPool>> {
        self.pool.clone()
    }

    /// Number of environments.
    pub fn num_envs(&self) -> usize {
        self.envs.len()
    }

    /// Limbs per environment.
    pub fn num_limbs(&self) -> usize {
        self.num_limbs
    }

    /// Steps every environment with its slice of `actions` (`num_envs × num_limbs`,
    /// environment-major); ended episodes are reset at once (see the module docs).
    pub fn step(&mut self, actions: &[LimbAction]) -> SimResult<()> {
        let n = self.num_limbs;
        if actions.len() != self.envs.len() * n {
            return Err(SimError::ActionCount {
                expected: self.envs.len() * n,
                got: actions.len(),
            });
        }
        let begun = self.steps_begun.fetch_add(1, Ordering::AcqRel) + 1;
        // Check every action before any arena moves: an error leaves the batch as it was.
        for (i, a) in actions.iter().enumerate() {
            if let Some((component, &value)) =
                a.torque.iter().enumerate().find(|(_, v)| !v.is_finite())
            {
                return Err(SimError::NonFiniteAction {
                    limb: i,
                    component,
                    value,
                });
            }
        }
        let results: Vec<SimResult<()>> = match &self.pool {
            // Inside the pool (the trainer's loop runs there): rayon splits the batch.
            Some(pool) if pool.current_thread_index().is_some() => pool.install(|| {
                self.envs
                    .par_iter_mut()
                    .zip(
                        actions.par_chunks(n).zip(
                            self.outcomes
                                .par_iter_mut()
                                .zip(self.pending_reset.par_iter_mut()),
                        ),
                    )
                    .map(|(env, (acts, (out, pending)))| step_slot(env, acts, out, pending))
                    .collect()
            }),
            // From outside (a Python loop, `limbs bench`), or with one thread.
            _ => self.step_in_shares(actions),
        };
        for (k, r) in results.into_iter().enumerate() {
            r.map_err(|e| match e {
                SimError::NonFiniteAction {
                    limb,
                    component,
                    value,
                } => SimError::NonFiniteAction {
                    limb: k * n + limb,
                    component,
                    value,
                },
                other => other,
            })?;
        }
        let stride = n * OBS_DIM;
        for k in 0..self.envs.len() {
            let o = self.outcomes[k];
            let env = &mut self.envs[k];
            self.rewards[k * n..(k + 1) * n].copy_from_slice(env.rewards());
            if o.terminated || o.truncated {
                self.final_obs[k * stride..(k + 1) * stride].copy_from_slice(env.observations());
                self.final_graphs[k].clone_from(env.graph());
                self.finished.push(FinishedEpisode {
                    env: k,
                    stats: *env.episode_stats(),
                });
                match self.autoreset {
                    Autoreset::SameStep => env.reset(None),
                    Autoreset::NextStep => self.pending_reset[k] = true,
                }
            }
            self.obs[k * stride..(k + 1) * stride].copy_from_slice(env.observations());
        }
        self.gather_forest();
        self.linger_after(begun);
        Ok(())
    }

    /// Keeps the threads that will step the next batch beside the caller (or, inside the
    /// pool, all but the caller's) spinning until step `begun + 1` begins or `linger` passes
    /// ([`Self::with_linger`]).
    fn linger_after(&self, begun: u64) {
        if self.linger.is_zero() {
            return;
        }
        // Beside a caller every helper spins; inside the pool, all but the caller's thread.
        let (pool, spinners) = match (&self.helpers, &self.pool) {
            (Some(h), _) => (h, h.current_num_threads()),
            (None, Some(p)) => (p, p.current_num_threads() - 1),
            (None, None) => return,
        };
        for _ in 0..spinners {
            let (steps_begun, linger) = (self.steps_begun.clone(), self.linger);
            pool.spawn(move || {
                spin_while(|| steps_begun.load(Ordering::Acquire) == begun, linger);
            });
        }
    }

    /// Steps the batch from a thread outside its pool: the caller steps the first of
    /// `threads` contiguous shares and the helper threads the others (with one thread, the
    /// caller steps it all). Returns each environment's result.
    fn step_in_shares(&mut self, actions: &[LimbAction]) -> Vec<SimResult<()>> {
        let n = self.num_limbs;
        let threads = self.pool.as_ref().map_or(1, |p| p.current_num_threads());
        let helpers = (threads > 1).then(|| {
            self.helpers
                .get_or_insert_with(|| {
                    Arc::new(
                        rayon::ThreadPoolBuilder::new()
                            .num_threads(threads - 1)
                            .build()
                            .expect("thread pool"),
                    )
                })
                .clone()
        });
        let mut results: Vec<SimResult<()>> = (0..self.envs.len()).map(|_| Ok(())).collect();
        let per = self.envs.len().div_ceil(threads);
        let shares = self
            .envs
            .chunks_mut(per)
            .zip(actions.chunks(per * n))
            .zip(self.outcomes.chunks_mut(per))
            .zip(self.pending_reset.chunks_mut(per))
            .zip(results.chunks_mut(per))
            .map(|((((envs, actions), outcomes), pending), results)| Share {
                envs,
                actions,
                outcomes,
                pending,
                results,
            });
        match helpers {
            Some(helpers) => step_beside(&helpers, shares, n),
            None => shares.for_each(|share| share.run(n)),
        }
        results
    }

    fn gather(&mut self) {
        let stride = self.num_limbs * OBS_DIM;
        for (k, env) in self.envs.iter().enumerate() {
            self.obs[k * stride..(k + 1) * stride].copy_from_slice(env.observations());
        }
        self.gather_forest();
    }

    /// Rebuilds [`Self::forest`] from the arenas' graphs.
    fn gather_forest(&mut self) {
        self.forest.clear();
        for env in &self.envs {
            self.forest.push_graph(env.graph());
        }
    }

    /// Starts a new episode in environment `k` (its stream restarted from `seed`, or
    /// continued) and clears what the batch holds of its last step: no pending reset, flags
    /// false, rewards 0. The observation buffer is refreshed by the caller ([`Self::gather`]).
    fn reset_slot(&mut self, k: usize, seed: Option<u64>) {
        let n = self.num_limbs;
        self.envs[k].reset(seed);
        self.pending_reset[k] = false;
        self.outcomes[k] = StepOutcome::default();
        self.rewards[k * n..(k + 1) * n]
            .iter_mut()
            .for_each(|r| *r = 0.0);
    }

    /// Resets every environment; with `Some(seed)` they restart from [`env_seed`] streams.
    pub fn reset(&mut self, seed: Option<u64>) {
        for k in 0..self.envs.len() {
            self.reset_slot(k, seed.map(|s| env_seed(s, k)));
        }
        self.finished.clear();
        self.gather();
    }

    /// Resets environment `k` alone: its random stream restarts from `seed` exactly (the
    /// seed a single [`Env`] would be given, not an [`env_seed`]) or, with `None`, continues.
    pub fn reset_env(&mut self, k: usize, seed: Option<u64>) -> SimResult<()> {
        let e = self.envs.len();
        if k >= e {
            return Err(SimError::invalid(
                "environment index",
                k,
                &format!("0..{e} (the batch's num_envs)"),
            ));
        }
        self.reset_slot(k, seed);
        self.gather();
        Ok(())
    }

    /// Resets the environments `k` with `mask[k]` (Gymnasium's `reset_mask`), each from its
    /// [`env_seed`] stream when `seed` is given, else continuing its stream; the others keep
    /// their episodes. Their rewards read 0 and their flags false afterwards; finished episodes
    /// still queued stay queued.
    pub fn reset_masked(&mut self, mask: &[bool], seed: Option<u64>) -> SimResult<()> {
        if mask.len() != self.envs.len() {
            return Err(SimError::invalid(
                "reset mask length",
                mask.len(),
                &format!("{} (the batch's num_envs)", self.envs.len()),
            ));
        }
        for k in (0..mask.len()).filter(|&k| mask[k]) {
            self.reset_slot(k, seed.map(|s| env_seed(s, k)));
        }
        self.gather();
        Ok(())
    }

    /// Observations after the last step (first observations of new episodes where one ended).
    pub fn observations(&self) -> &[f32] {
        &self.obs
    }

    /// Final observations of the episodes that ended in the last step (stale elsewhere).
    pub fn final_observations(&self) -> &[f32] {
        &self.final_obs
    }

    /// The assembly graphs of the episodes that ended in the last step, one per arena
    /// (stale elsewhere).
    pub fn final_graphs(&self) -> &[AssemblyGraph] {
        &self.final_graphs
    }

    /// The batch's assembly graph now: one block of `num_limbs` rows per arena, in order (the
    /// rows of [`Self::observations`]).
    pub fn forest(&self) -> &Forest {
        &self.forest
    }

    /// Per-limb rewards of the last step.
    pub fn rewards(&self) -> &[f32] {
        &self.rewards
    }

    /// Flags of the last step, one per environment.
    pub fn outcomes(&self) -> &[StepOutcome] {
        &self.outcomes
    }

    /// Episodes finished since the last call (drains the queue).
    pub fn finished_episodes(&mut self) -> Vec<FinishedEpisode> {
        std::mem::take(&mut self.finished)
    }

    /// Rebuilds every environment's current episode from its start and the actions taken
    /// since (`starts[k]`, `actions[k]`: see [`Env::replay_episode`]), then refreshes the batch
    /// buffers once.
    pub fn replay_episodes(
        &mut self,
        starts: &[crate::env::RngState],
        actions: &[Vec<LimbAction>],
    ) -> SimResult<()> {
        let e = self.envs.len();
        if starts.len() != e || actions.len() != e {
            return Err(SimError::invalid(
                "replayed num_envs",
                starts.len(),
                &format!("{e} (the batch's num_envs)"),
            ));
        }
        for ((env, start), acts) in self.envs.iter_mut().zip(starts).zip(actions) {
            env.replay_episode(start, acts)?;
        }
        self.pending_reset.iter_mut().for_each(|p| *p = false);
        self.gather();
        Ok(())
    }

    /// The environments, for reading graphs and states.
    pub fn envs(&self) -> &[Env] {
        &self.envs
    }
}
