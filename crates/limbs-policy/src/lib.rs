//! # limbs-policy
//!
//! Policies for self-assembling limbs (Pathak et al., 2019):
//!
//! * [`PolicyKind`] and [`PolicyConfig`] — the networks: the Dynamic Graph Network with
//!   bottom-up messages (`dgn`, the paper's method), without messages (`dgn-nomsg`),
//!   top-down (`dgn-topdown`) and both ways (`dgn-both`), and the `monolithic` baseline.
//!   Run on the fixed `chain` morphology they give the paper's `dgn-static` and
//!   `monolithic-fixed` baselines.
//! * [`plan`] — the assembly forests of a batch cut into depth levels, so that messages
//!   are passed level by level, batched across every tree of every environment.
//! * [`fused`] — the networks themselves: a policy as one flat parameter vector with a
//!   fused forward and backward pass ([`FlatPolicy`]), its initialisation and its
//!   checkpoint tensors; what trains, acts and is saved.
//! * [`dist`] — the action distribution (Gaussian torques, Bernoulli link/unlink).
//! * [`checkpoint`] — named tensors for safetensors files.
//! * [`Method`] — what the paper compares: a network kind on a body (self-assembling or a
//!   fixed chain); [`METHODS`] is the one table of methods (name, network, body, colour).
//! * [`Agent`] — acting: a policy, its observation normaliser ([`normalize`]) and the
//!   action distribution behind one call; a `limbs_sim::Controller`.
//!
//! The crate has no autodiff library in it: the `limbs-reference` crate holds the same
//! networks on burn 0.22, the reference the fused passes are tested against.

pub mod agent;
pub mod checkpoint;
pub mod config;
pub mod dist;
pub mod fused;
pub mod method;
pub mod normalize;
pub mod plan;

pub use agent::{ActionMode, Agent};
pub use config::{PolicyConfig, PolicyKind, OUT_DIM};
pub use fused::{FlatPolicy, Workspace};
pub use method::{Body, Method, MethodSpec, METHODS};
pub use normalize::{RunningMeanStd, OBS_CLIP};
pub use plan::LevelPlan;

use thiserror::Error;

/// Errors of the policy crate.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PolicyError {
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
    /// A checkpoint does not match the policy it is loaded into.
    #[error("checkpoint mismatch: {0}")]
    Checkpoint(String),
}
