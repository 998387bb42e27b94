//! # limbs-train
//!
//! PPO for self-assembling limbs, readable top to bottom in [`trainer`]: collect a rollout
//! from a batch of arenas with the acting agent ([`rollout`]), form advantages ([`gae`]),
//! optimise the clipped objective ([`ppo`]; the loss and its gradient alone in [`loss`],
//! RMSProp in [`optim`]), scale rewards
//! ([`reward_scale`]), log ([`metrics`]), evaluate (`limbs_sim::evaluate`) and checkpoint
//! ([`checkpoint`]). Configuration lives in [`config`]. Plots and tables are
//! `limbs-report`'s.

pub mod checkpoint;
pub mod config;
pub mod curriculum;
pub mod gae;
pub mod loss;
pub mod metrics;
pub mod optim;
pub mod ppo;
pub mod reward_scale;
pub mod rollout;
pub mod run_folder;
pub mod trainer;
pub mod transition;

pub use checkpoint::{load_model, Loaded};
pub use config::{AdvantageMode, PpoConfig, TrainConfig};

use thiserror::Error;

/// Errors of training and evaluation.
#[derive(Debug, Error)]
pub enum TrainError {
    /// A configuration value is outside its valid range.
    #[error("invalid config: `{field}` = {value}; expected {expected}")]
    InvalidConfig {
        /// Dotted field name.
        field: String,
        /// Given value.
        value: String,
        /// Valid range.
        expected: String,
    },
    /// A config file could not be parsed.
    #[error("cannot parse `{source_name}`: {message}")]
    Parse {
        /// File or name.
        source_name: String,
        /// Parser message.
        message: String,
    },
    /// A `KEY=VALUE` override did not apply.
    #[error("cannot apply override `{key}`: {message}")]
    Override {
        /// The key.
        key: String,
        /// Why.
        message: String,
    },
    /// The arena rejected something.
    #[error(transparent)]
    Sim(#[from] limbs_sim::SimError),
    /// The policy rejected something.
    #[error(transparent)]
    Policy(#[from] limbs_policy::PolicyError),
    /// A file could not be read or written.
    #[error("I/O error on `{path}`: {message}")]
    Io {
        /// The path.
        path: String,
        /// The OS message.
        message: String,
    },
    /// A run folder cannot be used as asked (in use, already holding a run, nothing to
    /// resume, an edited config).
    #[error("run folder `{path}`: {message}")]
    RunFolder {
        /// The folder.
        path: String,
        /// What is wrong and what to do.
        message: String,
    },
    /// Training diverged: a loss or a weight became NaN or infinite. Nothing of the
    /// diverged update was written; the folder's last checkpoint is the last good one.
    #[error("training diverged at update {update}: {what}; {}. Lower ppo.lr or ppo.max_grad_norm and start again (or resume from the kept checkpoint)", match .last_checkpoint {
        Some(u) => format!("the last good checkpoint (update {u}) is kept"),
        None => "no checkpoint had been written yet".to_string(),
    })]
    Diverged {
        /// The update whose result was not finite.
        update: usize,
        /// What was not finite.
        what: String,
        /// The update of the checkpoint left in the folder, if any.
        last_checkpoint: Option<usize>,
    },
    /// A checkpoint is unreadable or does not fit.
    #[error("checkpoint `{path}`: {message}")]
    Checkpoint {
        /// The path.
        path: String,
        /// What is wrong.
        message: String,
    },
}

/// The text of a run's small file (`config.toml`, `command.txt`, a training config), read
/// within [`limbs_sim::files::MAX_CONFIG_BYTES`].
pub(crate) fn read_config_text(path: &std::path::Path) -> std::io::Result<String> {
    limbs_sim::files::read_text_limited(path, limbs_sim::files::MAX_CONFIG_BYTES, "configs")
}

/// The text of a log (`metrics.jsonl`, `eval.jsonl`, their CSVs), read within
/// [`limbs_sim::files::MAX_LOG_BYTES`].
pub(crate) fn read_log_text(path: &std::path::Path) -> std::io::Result<String> {
    limbs_sim::files::read_text_limited(path, limbs_sim::files::MAX_LOG_BYTES, "logs")
}

/// Wraps an I/O error with its path.
pub(crate) fn io_err(path: impl AsRef<std::path::Path>, e: impl std::fmt::Display) -> TrainError {
    TrainError::Io {
        path: path.as_ref().display().to_string(),
        message: e.to_string(),
    }
}
