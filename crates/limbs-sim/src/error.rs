//! Typed errors of the simulator. Every variant names the offending field or input
//! and, where one exists, the valid range, so that a binary can print it as is.

use thiserror::Error;

/// Everything that can go wrong when configuring or driving the arena.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SimError {
    /// A configuration value is outside its valid range.
    #[error("invalid config: `{field}` = {value}; expected {expected}")]
    InvalidConfig {
        /// Dotted path of the field, e.g. `limb.radius`.
        field: String,
        /// The value that was given, formatted.
        value: String,
        /// Human-readable description of the valid range.
        expected: String,
    },
    /// `step` got a number of actions different from the number of limbs.
    #[error("wrong action count: expected {expected} actions (one per limb), got {got}")]
    ActionCount {
        /// Number of limbs (times environments for a batch).
        expected: usize,
        /// Number of actions passed.
        got: usize,
    },
    /// An action holds a NaN or infinite torque.
    #[error("non-finite action: limb {limb} torque[{component}] = {value}; torques must be finite (they are clamped to [-1, 1])")]
    NonFiniteAction {
        /// Index of the limb (global index within a batch).
        limb: usize,
        /// Torque component 0, 1 or 2.
        component: usize,
        /// The offending value.
        value: f32,
    },
    /// A scenario name that is neither shipped nor a readable TOML file.
    #[error("unknown scenario `{name}`; shipped scenarios: {available}")]
    UnknownScenario {
        /// The name that was asked for.
        name: String,
        /// Comma-separated list of shipped scenario names.
        available: String,
    },
    /// A scenario or config file could not be parsed.
    #[error("cannot parse scenario `{source_name}`: {message}")]
    ScenarioParse {
        /// File path or shipped scenario name.
        source_name: String,
        /// Parser message (with line and column).
        message: String,
    },
    /// A `key=value` override did not apply.
    #[error("cannot apply override `{key}`: {message}")]
    Override {
        /// Dotted key as given.
        key: String,
        /// Why it failed.
        message: String,
    },
    /// A reading or writing error, with the path.
    #[error("I/O error on `{path}`: {message}")]
    Io {
        /// The file involved.
        path: String,
        /// The OS message.
        message: String,
    },
    /// A recording could not be (de)serialised.
    #[error("recording format error: {0}")]
    Recording(String),
}

impl SimError {
    /// Shorthand for [`SimError::InvalidConfig`].
    pub fn invalid(field: &str, value: impl std::fmt::Display, expected: &str) -> Self {
        SimError::InvalidConfig {
            field: field.to_string(),
            value: value.to_string(),
            expected: expected.to_string(),
        }
    }
}

/// Result alias used across the crate.
pub type SimResult<T> = Result<T, SimError>;
