//! How an episode begins once the terrain is drawn: the paper's start, or a start curriculum
//! that the arena's owner installs ([`Env::with_start`]). Training's chain starts
//! (`episode.start_as_chain`, `episode.start_raise_steps`) are one such curriculum, written
//! in the training crate; the arena itself only spawns, links a chain when asked, and steps.

use rand_chacha::ChaCha8Rng;

use super::Env;
use crate::config::EnvConfig;
use crate::error::{SimError, SimResult};

/// The start of every episode of an arena, called by [`Env::reset`] (and so by every
/// autoreset and by [`Env::replay_episode`]): whatever it draws comes from the arena's own
/// stream, in the same place each time, so that an episode replays from
/// [`Env::episode_start`] bit for bit.
pub trait EpisodeStart: Send + Sync + std::fmt::Debug {
    /// Errors (naming the field and what it may be) if `cfg` asks for a start this one does
    /// not run; called once when the arena is built.
    fn check(&self, cfg: &EnvConfig) -> SimResult<()>;

    /// Whether a `dynamic` episode spawns its limbs linked as chains (the `chain` layout)
    /// instead of apart. Called after the terrain is drawn from `rng`, the arena's stream.
    fn spawn_as_chain(&self, cfg: &EnvConfig, rng: &mut ChaCha8Rng) -> bool;

    /// Runs on the arena just spawned, before the episode begins (`as_chain`: its limbs
    /// spawned linked, always so for `chain`): it may draw from [`Env::stream`] and step the
    /// arena with [`Env::step_before_episode`]. The episode's statistics, rewards and
    /// observations are reset after it.
    fn before_episode(&self, env: &mut Env, as_chain: bool);
}

/// The paper's start: a `dynamic` episode's limbs spawn apart, a `chain` episode's as its
/// chains, and the episode begins there. It draws nothing, and refuses a config that asks
/// for a start curriculum (which the arena would otherwise silently not run).
#[derive(Debug, Clone, Copy, Default)]
pub struct PaperStart;

impl EpisodeStart for PaperStart {
    fn check(&self, cfg: &EnvConfig) -> SimResult<()> {
        let e = &cfg.episode;
        let why = "0 in an arena that starts as the paper does (a start curriculum is run by \
                   training, which builds its arenas with one)";
        if e.start_as_chain != 0.0 {
            return Err(SimError::invalid(
                "episode.start_as_chain",
                e.start_as_chain,
                why,
            ));
        }
        if e.start_raise_steps != 0 {
            return Err(SimError::invalid(
                "episode.start_raise_steps",
                e.start_raise_steps,
                why,
            ));
        }
        Ok(())
    }

    fn spawn_as_chain(&self, _: &EnvConfig, _: &mut ChaCha8Rng) -> bool {
        false
    }

    fn before_episode(&self, _: &mut Env, _: bool) {}
}
