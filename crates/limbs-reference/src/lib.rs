//! # limbs-reference
//!
//! The limbs policies and the PPO loss written a second time, on burn 0.22's tensors and
//! autodiff (its pure-Rust CPU backend `flex`): the reference that the networks users run
//! are held to. Training, acting and checkpoints use `limbs_policy::FlatPolicy` (flat
//! parameters, hand-fused forward and backward passes) and `limbs_train::loss`'s
//! closed-form gradient; this crate's tests check both against burn's autodiff, and its
//! benchmark (`cargo bench -p limbs-reference`) measures what the fast path gains. No
//! binary, library or wheel of the product depends on it.
//!
//! * [`Policy`] — every network kind as a burn module, built from (and converted back
//!   to) a [`limbs_policy::FlatPolicy`], value for value.
//! * [`plan`] — a batch's level plan as index tensors.
//! * [`dist`] — the action distribution's log-probability and entropy on tensors.
//! * [`loss`] — the PPO loss on tensors.

pub mod dist;
pub mod loss;
pub mod plan;
pub mod policy;

pub use plan::{DevicePlan, ToDevice};
pub use policy::{Mlp, Policy};

use burn::prelude::Device;

/// The CPU device the reference runs on.
pub fn cpu() -> Device {
    Device::flex()
}
