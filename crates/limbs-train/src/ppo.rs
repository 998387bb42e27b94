//! The PPO update: clipped surrogate, clipped value loss, entropy bonus, RMSProp.
//!
//! Minibatches are sets of whole environment steps (all N limbs of a step together), so
//! each minibatch carries complete assembly graphs and the policy is re-evaluated on
//! exactly the graph it acted on.

use burn::grad_clipping::GradientClippingConfig;
use burn::optim::{GradientsParams, ModuleOptimizer, RmsPropConfig};
use burn::prelude::*;
use limbs_policy::{LevelPlan, Policy};
use limbs_sim::OBS_DIM;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

use crate::config::{AdvantageMode, PpoConfig};
use crate::gae::gae;
use crate::loss::{ppo_loss, Minibatch};
use crate::rollout::Rollout;

/// The optimiser of the paper: RMSProp with PyTorch's defaults (momentum 0, not burn's 0.9).
pub fn optimizer(cfg: &PpoConfig) -> ModuleOptimizer {
    RmsPropConfig::new()
        .with_alpha(cfg.rmsprop_alpha)
        .with_epsilon(cfg.rmsprop_eps)
        .with_momentum(0.0)
        .with_grad_clipping(Some(GradientClippingConfig::Norm(cfg.max_grad_norm)))
        .init()
}

/// Means over one update, logged with CleanRL's names.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct UpdateStats {
    /// Clipped surrogate loss.
    pub policy_loss: f64,
    /// Value loss (before the coefficient).
    pub value_loss: f64,
    /// Mean entropy per limb.
    pub entropy: f64,
    /// Approximate KL(old ‖ new), `E[(r − 1) − ln r]`.
    pub approx_kl: f64,
    /// Fraction of ratios outside the clip range.
    pub clipfrac: f64,
    /// `1 − Var(R − V) / Var(R)` of the rollout's values.
    pub explained_variance: f64,
}

fn tensor2(data: Vec<f32>, rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(data, [rows, cols]), device)
}

fn scalar(t: Tensor<1>) -> f64 {
    t.into_scalar::<f32>() as f64
}

/// Runs the PPO epochs on `ro`; returns the updated policy and the stats.
pub fn update(
    mut policy: Policy,
    optim: &mut ModuleOptimizer,
    ro: &Rollout,
    cfg: &PpoConfig,
    lr: f64,
    rng: &mut ChaCha8Rng,
    device: &Device,
) -> (Policy, UpdateStats) {
    let (t_steps, e, n) = (ro.steps, ro.envs, ro.limbs);
    // Advantages and returns per limb row.
    let per_limb = gae(
        &ro.reward,
        &ro.value,
        &ro.reset,
        &ro.last_value,
        cfg.gamma,
        cfg.gae_lambda,
    );
    let mut adv = match cfg.advantages {
        AdvantageMode::PerLimb => per_limb.advantages.clone(),
        AdvantageMode::Joint => {
            // One stream per environment: summed rewards and values.
            let sum =
                |v: &[f32]| -> Vec<f32> { v.chunks_exact(n).map(|c| c.iter().sum()).collect() };
            let reset_env: Vec<bool> = ro.reset.chunks_exact(n).map(|c| c[0]).collect();
            let joint = gae(
                &sum(&ro.reward),
                &sum(&ro.value),
                &reset_env,
                &sum(&ro.last_value),
                cfg.gamma,
                cfg.gae_lambda,
            );
            joint
                .advantages
                .iter()
                .flat_map(|&a| std::iter::repeat_n(a, n))
                .collect()
        }
    };
    if cfg.normalize_advantages {
        let m = adv.iter().map(|&a| a as f64).sum::<f64>() / adv.len() as f64;
        let s =
            (adv.iter().map(|&a| (a as f64 - m).powi(2)).sum::<f64>() / adv.len() as f64).sqrt();
        adv.iter_mut()
            .for_each(|a| *a = ((*a as f64 - m) / (s + 1e-8)) as f32);
    }
    let returns = &per_limb.returns;
    let explained_variance = {
        let m = returns.iter().map(|&r| r as f64).sum::<f64>() / returns.len() as f64;
        let var_r = returns.iter().map(|&r| (r as f64 - m).powi(2)).sum::<f64>();
        let var_e = returns
            .iter()
            .zip(&ro.value)
            .map(|(&r, &v)| (r as f64 - v as f64).powi(2))
            .sum::<f64>();
        if var_r > 0.0 {
            1.0 - var_e / var_r
        } else {
            f64::NAN
        }
    };

    let steps_total = t_steps * e; // environment steps in the rollout
    let mb_steps = (steps_total / cfg.minibatches).max(1);
    let mut order: Vec<usize> = (0..steps_total).collect();
    let mut stats = UpdateStats {
        explained_variance,
        ..Default::default()
    };
    let mut count = 0.0;
    for _ in 0..cfg.epochs {
        order.shuffle(rng);
        for chunk in order.chunks(mb_steps) {
            let g = chunk.len();
            let mb_rows = g * n;
            let mut obs = Vec::with_capacity(mb_rows * OBS_DIM);
            let mut parents = Vec::with_capacity(mb_rows);
            let (mut torque, mut link, mut unlink) = (
                Vec::with_capacity(mb_rows * 3),
                Vec::with_capacity(mb_rows),
                Vec::with_capacity(mb_rows),
            );
            let (mut old_lp, mut old_v, mut a, mut ret) = (
                Vec::with_capacity(mb_rows),
                Vec::with_capacity(mb_rows),
                Vec::with_capacity(mb_rows),
                Vec::with_capacity(mb_rows),
            );
            for (j, &s) in chunk.iter().enumerate() {
                // Environment step s = t·E + env; its rows are contiguous in the rollout.
                let r0 = s * n;
                obs.extend_from_slice(&ro.obs[r0 * OBS_DIM..(r0 + n) * OBS_DIM]);
                for i in 0..n {
                    let p = ro.parents[r0 + i];
                    parents.push(if p < 0 { -1 } else { (j * n) as i32 + p });
                }
                torque.extend_from_slice(&ro.torque[r0 * 3..(r0 + n) * 3]);
                link.extend_from_slice(&ro.link[r0..r0 + n]);
                unlink.extend_from_slice(&ro.unlink[r0..r0 + n]);
                old_lp.extend_from_slice(&ro.log_prob[r0..r0 + n]);
                old_v.extend_from_slice(&ro.value[r0..r0 + n]);
                a.extend_from_slice(&adv[r0..r0 + n]);
                ret.extend_from_slice(&returns[r0..r0 + n]);
            }
            let plan = LevelPlan::from_parents(&parents).to_device(device);
            let out = policy.forward(tensor2(obs, mb_rows, OBS_DIM, device), &plan);
            let mb = Minibatch {
                steps: g,
                limbs: n,
                torque: tensor2(torque, mb_rows, 3, device),
                link: tensor2(link, mb_rows, 1, device),
                unlink: tensor2(unlink, mb_rows, 1, device),
                old_log_prob: tensor2(old_lp, mb_rows, 1, device),
                old_value: tensor2(old_v, mb_rows, 1, device),
                advantages: tensor2(a, mb_rows, 1, device),
                returns: tensor2(ret, mb_rows, 1, device),
            };
            let terms = ppo_loss(out, policy.log_std.val(), &mb, cfg);
            let grads = terms.total.backward();
            let grads = GradientsParams::from_grads(grads, &policy);
            policy = optim.step(lr, policy, grads);
            stats.policy_loss += scalar(terms.policy.detach());
            stats.value_loss += scalar(terms.value.detach());
            stats.entropy += scalar(terms.entropy.detach());
            stats.approx_kl += scalar(terms.approx_kl);
            stats.clipfrac += scalar(terms.clipfrac);
            count += 1.0;
        }
    }
    stats.policy_loss /= count;
    stats.value_loss /= count;
    stats.entropy /= count;
    stats.approx_kl /= count;
    stats.clipfrac /= count;
    (policy, stats)
}
