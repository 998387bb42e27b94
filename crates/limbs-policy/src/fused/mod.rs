//! The policies' fast path: every network kind as one flat parameter vector
//! ([`FlatPolicy`]) with a hand-fused forward and backward pass on the `gemm` crate.
//!
//! An autodiff library builds a graph per operation; for networks this small (64 wide, a
//! few hundred rows per minibatch) its bookkeeping costs more than the arithmetic. This
//! module does the same arithmetic with preallocated buffers: training, acting and
//! checkpoints all use it. Its outputs and gradients are held to burn's autodiff by the
//! `limbs-reference` crate's tests, and `cargo bench -p limbs-reference` measures what it
//! gains over burn.

pub mod linalg;
mod network;
mod params;

pub use network::Workspace;
pub use params::{
    AttentionBlock, AttentionLayout, FlatPolicy, LayerSpan, Layout, NetLayout, NormSpan, RELATIONS,
};
