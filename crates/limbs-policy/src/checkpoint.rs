//! Named tensors of a policy, as safetensors checkpoints hold them.
//!
//! Names follow the networks: `main.layers.{k}.weight` (`[in, out]`),
//! `main.layers.{k}.bias`, `up.layers.{k}.*` (for `dgn-both`) and `log_std` (`[3]`)
//! ([`crate::FlatPolicy::named`], [`crate::FlatPolicy::from_named`]).

/// A tensor by name: shape and row-major f32 data.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedTensor {
    /// Dotted name.
    pub name: String,
    /// Shape.
    pub shape: Vec<usize>,
    /// Row-major values.
    pub data: Vec<f32>,
}
