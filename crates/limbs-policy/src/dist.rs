//! The action distribution: a diagonal Gaussian over the 3 torques with a state-independent
//! log-std, and independent Bernoullis for `link` and `unlink`.
//!
//! Torque samples are stored unclamped (the arena clamps them to [−1, 1]); log-probabilities
//! are of the unclamped sample, as in the PyTorch PPO the paper built on.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::config::{LINK, OUT_DIM, UNLINK, VALUE};

/// ½·ln(2π), the Gaussian log-density's constant per dimension.
pub const HALF_LN_2PI: f32 = 0.918_938_5;

/// softplus(x) = ln(1 + eˣ) of one value, computed stably (the sampler's and the PPO loss's
/// Bernoulli terms).
#[inline]
pub fn softplus_f32(x: f32) -> f32 {
    x.max(0.0) + (-x.abs()).exp().ln_1p()
}

/// One sampled action per limb row, with its log-probability and the value estimate.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sample {
    /// Torque sample (unclamped).
    pub torque: [f32; 3],
    /// Link decision.
    pub link: bool,
    /// Unlink decision.
    pub unlink: bool,
    /// Log-probability of the whole action.
    pub log_prob: f32,
    /// Value estimate of the row.
    pub value: f32,
}

fn standard_normal(rng: &mut ChaCha8Rng) -> f32 {
    // Box–Muller; u1 in (0, 1] so the log is finite.
    let u1: f32 = 1.0 - rng.random::<f32>();
    let u2: f32 = rng.random::<f32>();
    (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
}

/// Samples actions from output rows (`rows × 6`, row-major); `deterministic` takes the mean
/// torque and thresholds the link probabilities at 0.5.
pub fn sample(
    out: &[f32],
    log_std: &[f32; 3],
    deterministic: bool,
    rng: &mut ChaCha8Rng,
    samples: &mut Vec<Sample>,
) {
    samples.clear();
    for row in out.chunks_exact(OUT_DIM) {
        let mut s = Sample {
            value: row[VALUE],
            ..Default::default()
        };
        let mut lp = 0.0f32;
        for k in 0..3 {
            let sigma = log_std[k].exp();
            let eps = if deterministic {
                0.0
            } else {
                standard_normal(rng)
            };
            s.torque[k] = row[k] + sigma * eps;
            lp += -0.5 * eps * eps - log_std[k] - HALF_LN_2PI;
        }
        for (col, slot) in [(LINK, &mut s.link), (UNLINK, &mut s.unlink)] {
            let logit = row[col];
            let p = 1.0 / (1.0 + (-logit).exp());
            *slot = if deterministic {
                p > 0.5
            } else {
                rng.random::<f32>() < p
            };
            let a = if *slot { 1.0 } else { 0.0 };
            lp += a * logit - softplus_f32(logit);
        }
        s.log_prob = lp;
        samples.push(s);
    }
}
