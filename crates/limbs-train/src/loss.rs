//! The PPO loss of one minibatch, apart from the loop that feeds it: the clipped surrogate,
//! the (optionally clipped) value loss and the entropy bonus, in either advantage mode.
//!
//! `loss = −E[min(ρ·A, clip(ρ, 1 ± ε)·A)] + c_v · ½·E[max((V − R)², (V_clip − R)²)] − c_e · E[H]`
//! with `ρ = exp(log π − log π_old)`: per limb row (`per_limb`), or per environment step with
//! the joint log-ratio summed over its limbs and the step's advantage (`joint`, Algorithm 2).
//!
//! [`loss_gradient`] is what training runs: the loss's terms and its gradient with respect
//! to the policy outputs and the torque log-std, in closed form, over plain slices (a shard
//! of a minibatch's [`Transitions`] at a time). The `limbs-reference` crate writes the same loss on burn
//! tensors and holds this gradient to burn's autodiff of it.

use limbs_policy::config::VALUE;
use limbs_policy::dist::{softplus_f32 as softplus, HALF_LN_2PI};

use crate::config::{AdvantageMode, PpoConfig};
use crate::transition::Transitions;

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// What the update aims at on some rows of a minibatch (one entry per row of their
/// [`Transitions`]).
#[derive(Debug, Clone, Copy)]
pub struct Targets<'a> {
    /// Advantages per row (in `joint` mode the step's advantage on each of its rows).
    pub advantages: &'a [f32],
    /// Returns (value targets), per row.
    pub returns: &'a [f32],
}

/// The loss terms summed over some rows; dividing by the minibatch's counts gives the
/// means [`LossTerms`] holds.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LossSums {
    /// Σ −min(ρ·A, clip(ρ)·A) over ratios (rows, or steps in `joint` mode).
    pub policy: f64,
    /// Σ ½·max((V − R)², (V_clip − R)²) over rows.
    pub value: f64,
    /// Σ H over rows.
    pub entropy: f64,
    /// Σ (ρ − 1) − ln ρ over ratios.
    pub approx_kl: f64,
    /// Ratios outside 1 ± clip.
    pub clipped: f64,
}

impl std::ops::AddAssign for LossSums {
    fn add_assign(&mut self, o: Self) {
        self.policy += o.policy;
        self.value += o.value;
        self.entropy += o.entropy;
        self.approx_kl += o.approx_kl;
        self.clipped += o.clipped;
    }
}

/// How many rows and ratios the whole minibatch has: the loss is a mean over them, so a
/// shard's gradient is scaled by the minibatch's counts, not its own.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MinibatchCounts {
    /// Rows (limb-steps).
    pub rows: usize,
    /// Ratios: rows in `per_limb` mode, environment steps in `joint` mode.
    pub ratios: usize,
}

/// The PPO loss of `batch` (some whole environment steps of a minibatch, aiming at
/// `targets`) under the policy outputs `out` (`rows × OUT_DIM`) and the torque log-std
/// `log_std`: fills `d_out` with ∂loss/∂out (`rows × OUT_DIM`) and returns
/// ∂loss/∂log_std and the sums of the terms. The loss is the minibatch mean (`counts`), so
/// the gradients of the shards of a minibatch add up to the minibatch's gradient.
pub fn loss_gradient(
    out: &[f32],
    log_std: [f32; 3],
    batch: &Transitions,
    targets: Targets,
    counts: MinibatchCounts,
    cfg: &PpoConfig,
    d_out: &mut Vec<f32>,
) -> ([f32; 3], LossSums) {
    use limbs_policy::config::{LINK, OUT_DIM, UNLINK};
    let rows = batch.rows();
    assert_eq!(out.len(), rows * OUT_DIM, "outputs: rows × OUT_DIM");
    d_out.clear();
    d_out.resize(rows * OUT_DIM, 0.0);
    let sigma = log_std.map(f32::exp);
    let clip = cfg.clip as f32;
    // Log-probabilities of the stored actions.
    let mut lp = Vec::with_capacity(rows);
    for r in 0..rows {
        let o = &out[r * OUT_DIM..(r + 1) * OUT_DIM];
        let mut g = 0.0f32;
        for k in 0..3 {
            let z = (batch.torque[r * 3 + k] - o[k]) / sigma[k];
            g += z * z * -0.5 - log_std[k] - HALF_LN_2PI;
        }
        let bern = |l: f32, a: f32| a * l - softplus(l);
        lp.push(g + bern(o[LINK], batch.link[r]) + bern(o[UNLINK], batch.unlink[r]));
    }
    // ∂(policy loss)/∂lp per row.
    let mut d_lp = vec![0.0f32; rows];
    let mut sums = LossSums::default();
    let ratio_n = counts.ratios as f32;
    let ratio_term = |log_ratio: f32, adv: f32, sums: &mut LossSums| -> f32 {
        let ratio = log_ratio.exp();
        let surr1 = ratio * adv;
        let clamped = ratio.clamp(1.0 - clip, 1.0 + clip);
        let surr2 = clamped * adv;
        sums.policy -= surr1.min(surr2) as f64;
        sums.approx_kl += ((ratio - 1.0) - log_ratio) as f64;
        sums.clipped += ((ratio - 1.0).abs() > clip) as u8 as f64;
        // The unclipped branch, or the clipped one inside its bounds, passes the gradient.
        let d_min = if surr1 <= surr2 || (1.0 - clip..=1.0 + clip).contains(&ratio) {
            adv
        } else {
            0.0
        };
        -d_min * ratio / ratio_n
    };
    match cfg.advantages {
        AdvantageMode::PerLimb => {
            for r in 0..rows {
                d_lp[r] = ratio_term(lp[r] - batch.log_prob[r], targets.advantages[r], &mut sums);
            }
        }
        AdvantageMode::Joint => {
            let n = batch.limbs;
            for s in 0..batch.steps() {
                let span = s * n..(s + 1) * n;
                let log_ratio: f32 = span.clone().map(|r| lp[r] - batch.log_prob[r]).sum();
                let d = ratio_term(log_ratio, targets.advantages[s * n], &mut sums);
                d_lp[span].fill(d);
            }
        }
    }
    let rows_n = counts.rows as f32;
    let mut d_log_std = [0.0f32; 3];
    for r in 0..rows {
        let o = &out[r * OUT_DIM..(r + 1) * OUT_DIM];
        let d = &mut d_out[r * OUT_DIM..(r + 1) * OUT_DIM];
        let c = d_lp[r];
        for k in 0..3 {
            let z = (batch.torque[r * 3 + k] - o[k]) / sigma[k];
            d[k] = c * z / sigma[k];
            d_log_std[k] += c * (z * z - 1.0);
        }
        // Entropy: the Gaussian's Σ(log σ + ½ + ½ln 2π) and each Bernoulli's
        // softplus(l) − σ(l)·l, whose derivative is −σ(l)(1 − σ(l))·l.
        let mut h = log_std.iter().map(|&s| s + 0.5 + HALF_LN_2PI).sum::<f32>();
        for (col, a) in [(LINK, batch.link[r]), (UNLINK, batch.unlink[r])] {
            let l = o[col];
            let p = sigmoid(l);
            h += softplus(l) - p * l;
            d[col] = c * (a - p) + cfg.ent_coef as f32 * p * (1.0 - p) * l / rows_n;
        }
        sums.entropy += h as f64;
        // Value loss.
        let v = o[VALUE];
        let ret = targets.returns[r];
        let err = (v - ret) * (v - ret);
        let (loss, d_v) = if cfg.clip_value {
            let old = batch.value[r];
            let delta = v - old;
            let v_clip = old + delta.clamp(-clip, clip);
            let err_clip = (v_clip - ret) * (v_clip - ret);
            if err >= err_clip {
                (err, 2.0 * (v - ret))
            } else if (-clip..=clip).contains(&delta) {
                (err_clip, 2.0 * (v_clip - ret))
            } else {
                (err_clip, 0.0)
            }
        } else {
            (err, 2.0 * (v - ret))
        };
        sums.value += 0.5 * loss as f64;
        d[VALUE] = cfg.vf_coef as f32 * 0.5 * d_v / rows_n;
    }
    let shard_share = rows as f32 / rows_n;
    for d in &mut d_log_std {
        *d -= cfg.ent_coef as f32 * shard_share;
    }
    (d_log_std, sums)
}
