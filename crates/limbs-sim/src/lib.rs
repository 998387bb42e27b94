//! # limbs-sim
//!
//! The arena of *limbs*: primitive limbs in a Rapier physics world that link up into
//! assemblies of their own design (Pathak et al., NeurIPS 2019, "Learning to Control
//! Self-Assembling Morphologies").
//!
//! * [`Env`] — one arena with a Gymnasium-like `reset` / `step` API;
//!   [`VecEnv`] — a batch of arenas stepped together (same-step auto-reset, optional threads).
//! * [`EnvConfig`] — every parameter, in SI units, Z up, +X forward; [`scenario`] — the
//!   named, data-driven scenarios of the paper's tables.
//! * [`obs`] — the per-limb observation layout; [`AssemblyGraph`] — who is linked to whom
//!   in an arena; [`Forest`] — the assembly graph of a batch of rows (parent, depth and
//!   assembly of every limb row), the one graph type the agent, the rollout, the update and
//!   the networks take ([`VecEnv::forest`] builds it once per step).
//! * [`record`] — the JSON episode format read by the viewers and by analysis.
//! * [`files`] — reading users' files within a size limit, writing outputs atomically.
//! * [`controllers`] — the [`Controller`] trait, a random policy and a scripted PD
//!   controller (the task's ceiling); [`evaluation`] — N seeded episodes of any controller.
//!
//! ```
//! use limbs_sim::{scenario, Env, LimbAction, OBS_DIM};
//! let mut env = Env::new(scenario::load("standup")?, 0)?;
//! let actions = vec![LimbAction { torque: [0.0, 0.3, 0.0], link: true, unlink: false }; env.num_limbs()];
//! let out = env.step(&actions)?; // StepOutcome { terminated, truncated, unstable }
//! assert!(!out.terminated && !out.truncated);
//! assert_eq!(env.observations().len(), env.num_limbs() * OBS_DIM);
//! let parents = env.graph().parents(); // the assembly graph, for message passing
//! assert_eq!(parents.len(), 6);
//! # Ok::<(), limbs_sim::SimError>(())
//! ```

pub mod config;
pub mod contacts;
pub mod controllers;
pub mod env;
pub mod error;
pub mod evaluation;
pub mod files;
pub mod forest;
pub mod graph;
pub mod limb;
pub mod obs;
pub mod physics;
pub mod record;
pub mod scenario;
pub mod terrain;
mod validate;
pub mod vec_env;
pub mod wind;

pub use config::{
    Actuation, EnvConfig, EpisodeConfig, LimbConfig, Morphology, SensorFrame, Task, UnlinkContacts,
    WaterConfig, WindConfig, WorldConfig,
};
pub use controllers::Controller;
pub use env::{Env, EpisodeStart, EpisodeStats, LimbAction, PaperStart, RngState, StepOutcome};
pub use error::{SimError, SimResult};
pub use evaluation::{evaluate, EvalResult, EvalSpec, EvalSummary};
pub use forest::Forest;
pub use graph::AssemblyGraph;
pub use limb::LimbState;
pub use obs::{Touch, OBS_DIM};
pub use terrain::{Generator, Terrain, TerrainConfig};
pub use vec_env::{Autoreset, VecEnv};
