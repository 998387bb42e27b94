//! The policies' fast path: every network kind as one flat parameter vector
//! ([`FlatPolicy`]) with a hand-fused forward and backward pass on the `gemm` crate.
//!
//! burn builds an autodiff graph per operation; for networks this small (64 wide, a few
//! hundred rows per minibatch) its bookkeeping costs more than the arithmetic (see
//! BENCHMARKS.md, "Training profile"). This module does the same arithmetic with
//! preallocated buffers: the training update and rollout inference use it, and its outputs
//! and gradients are checked against burn's by the tests in `tests/fused.rs`. burn's
//! [`crate::Policy`] stays the checkpoint and reference representation:
//! [`FlatPolicy::from_policy`] and [`FlatPolicy::to_policy`] convert, value for value.

pub mod linalg;
mod network;
mod params;

pub use network::Workspace;
pub use params::{FlatPolicy, LayerSpan, Layout, NetLayout};
