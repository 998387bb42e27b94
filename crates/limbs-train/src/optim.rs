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
        step_tensors(
            self.hyper(lr),
            &self.tensors,
            0,
            params,
            grads,
            &mut self.square_avg,
        );
    }

    /// The same step as [`RmsProp::step`] with the tensors cut into two groups of about
    /// equal size that run under `rayon::join` (on the current pool), each group first
    /// finishing its gradient with `finish(offset, part)` (which gets the group's first
    /// parameter index and its slice of `grads`). Per-tensor arithmetic does not depend on
    /// the group, so the result is bit-identical to `finish` on the whole vector followed
    /// by [`RmsProp::step`].
    pub fn step_in_two<F>(&mut self, lr: f64, params: &mut [f32], grads: &mut [f32], finish: F)
    where
        F: Fn(usize, &mut [f32]) + Sync,
    {
        assert_eq!(params.len(), self.square_avg.len(), "parameter count");
        assert_eq!(grads.len(), self.square_avg.len(), "gradient count");
        let hyper = self.hyper(lr);
        let half = params.len() / 2;
        // The first tensor boundary at or past the middle.
        let cut = self
            .tensors
            .iter()
            .position(|r| r.start >= half)
            .unwrap_or(self.tensors.len());
        let at = self.tensors.get(cut).map_or(params.len(), |r| r.start);
        let (t0, t1) = self.tensors.split_at(cut);
        let (p0, p1) = params.split_at_mut(at);
        let (g0, g1) = grads.split_at_mut(at);
        let (s0, s1) = self.square_avg.split_at_mut(at);
        rayon::join(
            || {
                finish(0, g0);
                step_tensors(hyper, t0, 0, p0, g0, s0);
            },
            || {
                finish(at, g1);
                step_tensors(hyper, t1, at, p1, g1, s1);
            },
        );
    }

    fn hyper(&self, lr: f64) -> Hyper {
        Hyper {
            lr: lr as f32,
            alpha: self.alpha,
            epsilon: self.epsilon,
            max_grad_norm: self.max_grad_norm,
        }
    }
}

/// The step's constants, in f32 as the arithmetic uses them.
#[derive(Clone, Copy)]
struct Hyper {
    lr: f32,
    alpha: f32,
    epsilon: f32,
    max_grad_norm: f32,
}

/// The step on `tensors` (ranges into the full vector), whose values start at `offset` in
/// the slices given.
fn step_tensors(
    h: Hyper,
    tensors: &[Range<usize>],
    offset: usize,
    params: &mut [f32],
    grads: &mut [f32],
    square_avg: &mut [f32],
) {
    for range in tensors {
        let local = range.start - offset..range.end - offset;
        let g = &mut grads[local.clone()];
        let norm = g.iter().map(|x| x * x).sum::<f32>().sqrt();
        let coef = (h.max_grad_norm / (norm + f32::MIN_POSITIVE)).min(1.0);
        let s = &mut square_avg[local.clone()];
        let p = &mut params[local];
        for ((g, s), p) in g.iter_mut().zip(s).zip(p) {
            *g *= coef;
            *s = *s * h.alpha + *g * *g * (1.0 - h.alpha);
            *p -= *g / (s.sqrt() + h.epsilon) * h.lr;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use limbs_policy::{FlatPolicy, PolicyConfig, PolicyKind};
    use limbs_sim::OBS_DIM;

    /// `step_in_two` on a two-thread pool gives the bits of `finish` then `step`.
    #[test]
    fn the_split_step_is_the_plain_step() {
        let flat =
            FlatPolicy::new(PolicyKind::Dgn, &PolicyConfig::default(), OBS_DIM, 6, 1).unwrap();
        let cfg = PpoConfig::default();
        let len = flat.layout.len;
        let mut rng = 12345u64;
        let mut noise = || {
            rng = rng
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((rng >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 4.0
        };
        let a: Vec<f32> = (0..len).map(|_| noise()).collect();
        let b: Vec<f32> = (0..len).map(|_| noise()).collect();
        let finish = |offset: usize, part: &mut [f32]| {
            for (i, g) in part.iter_mut().enumerate() {
                *g = a[offset + i] + b[offset + i];
            }
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let (mut plain, mut split) = (
            RmsProp::new(&cfg, &flat.layout),
            RmsProp::new(&cfg, &flat.layout),
        );
        let (mut p1, mut p2) = (flat.values.clone(), flat.values.clone());
        let (mut g1, mut g2) = (vec![0.0; len], vec![0.0; len]);
        for _ in 0..3 {
            finish(0, &mut g1);
            plain.step(3e-4, &mut p1, &mut g1);
            pool.install(|| split.step_in_two(3e-4, &mut p2, &mut g2, finish));
        }
        assert!(p1.iter().zip(&p2).all(|(x, y)| x.to_bits() == y.to_bits()));
        assert!(g1.iter().zip(&g2).all(|(x, y)| x.to_bits() == y.to_bits()));
        assert_eq!(plain, split);
        assert_ne!(p1, flat.values, "the step moved the parameters");
    }
}
