//! The optimiser: RMSProp with per-tensor gradient-norm clipping over a flat parameter
//! vector, the same arithmetic as the burn optimiser the project used before
//! (`burn::optim::RmsPropConfig` with momentum 0, not centred, and
//! `GradientClippingConfig::Norm` applied to each parameter tensor on its own).
//!
//! Per tensor `θ` with gradient `g`: `g ← g · min(1, c / (‖g‖₂ + f32::MIN_POSITIVE))`,
//! `s ← α·s + (1 − α)·g²`, `θ ← θ − lr · g / (√s + ε)`.

use std::ops::Range;

use limbs_policy::fused::Layout;

use crate::config::PpoConfig;

/// RMSProp state over one policy's flat parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct RmsProp {
    alpha: f32,
    epsilon: f32,
    max_grad_norm: f32,
    /// The running mean of squared gradients, one per parameter (the layout's order).
    pub square_avg: Vec<f32>,
    tensors: Vec<Range<usize>>,
}

impl RmsProp {
    /// A fresh optimiser (zero averages) for a policy of `layout` with `cfg`'s settings.
    pub fn new(cfg: &PpoConfig, layout: &Layout) -> Self {
        Self {
            alpha: cfg.rmsprop_alpha,
            epsilon: cfg.rmsprop_eps,
            max_grad_norm: cfg.max_grad_norm,
            square_avg: vec![0.0; layout.len],
            tensors: layout.tensors.iter().map(|(_, r, _)| r.clone()).collect(),
        }
    }

    /// One step: clips `grads` per tensor (in place), updates the averages and the
    /// parameters `params`.
    pub fn step(&mut self, lr: f64, params: &mut [f32], grads: &mut [f32]) {
        assert_eq!(params.len(), self.square_avg.len(), "parameter count");
        assert_eq!(grads.len(), self.square_avg.len(), "gradient count");
        let lr = lr as f32;
        for range in &self.tensors {
            let g = &mut grads[range.clone()];
            let norm = g.iter().map(|x| x * x).sum::<f32>().sqrt();
            let coef = (self.max_grad_norm / (norm + f32::MIN_POSITIVE)).min(1.0);
            let s = &mut self.square_avg[range.clone()];
            let p = &mut params[range.clone()];
            for ((g, s), p) in g.iter_mut().zip(s).zip(p) {
                *g *= coef;
                *s = *s * self.alpha + *g * *g * (1.0 - self.alpha);
                *p -= *g / (s.sqrt() + self.epsilon) * lr;
            }
        }
    }
}
