//! The PPO loss of one minibatch on burn tensors, differentiated by burn's autodiff: the
//! reference for `limbs_train::loss::loss_gradient`, the closed form training runs (the
//! clipped surrogate, the optionally clipped value loss and the entropy bonus, per limb or
//! joint over an environment step's limbs).

use burn::prelude::*;
use limbs_policy::config::VALUE;
use limbs_train::config::{AdvantageMode, PpoConfig};

use crate::dist::{entropy, log_prob};

/// One minibatch as burn tensors (for [`ppo_loss`]): `steps` environment steps of `limbs` rows each, row-major.
#[derive(Debug, Clone)]
pub struct Minibatch {
    /// Environment steps in the minibatch.
    pub steps: usize,
    /// Limbs per step.
    pub limbs: usize,
    /// Stored (unclamped) torques, `[rows, 3]`.
    pub torque: Tensor<2>,
    /// Link decisions 0/1, `[rows, 1]`.
    pub link: Tensor<2>,
    /// Unlink decisions 0/1, `[rows, 1]`.
    pub unlink: Tensor<2>,
    /// Log-probabilities at sampling time, `[rows, 1]`.
    pub old_log_prob: Tensor<2>,
    /// Value estimates at sampling time, `[rows, 1]`.
    pub old_value: Tensor<2>,
    /// Advantages, `[rows, 1]` (in `joint` mode the step's advantage on each of its rows).
    pub advantages: Tensor<2>,
    /// Returns (value targets), `[rows, 1]`.
    pub returns: Tensor<2>,
}

/// The loss and its terms (scalars, `[1]`); only `total` carries the gradient that matters.
#[derive(Debug, Clone)]
pub struct LossTerms {
    /// `policy + vf_coef · value − ent_coef · entropy`.
    pub total: Tensor<1>,
    /// Clipped surrogate loss.
    pub policy: Tensor<1>,
    /// Value loss (before the coefficient).
    pub value: Tensor<1>,
    /// Mean entropy per row.
    pub entropy: Tensor<1>,
    /// Approximate KL(old ‖ new), `E[(ρ − 1) − ln ρ]` (no gradient).
    pub approx_kl: Tensor<1>,
    /// Fraction of ratios outside `1 ± clip` (no gradient).
    pub clipfrac: Tensor<1>,
}

/// The reference: the PPO loss of `mb` on burn tensors, under the policy outputs `out` (`[rows, OUT_DIM]`) and torque
/// log-std `log_std` (`[3]`).
pub fn ppo_loss(out: Tensor<2>, log_std: Tensor<1>, mb: &Minibatch, cfg: &PpoConfig) -> LossTerms {
    let (g, n) = (mb.steps, mb.limbs);
    let lp = log_prob(
        out.clone(),
        log_std.clone(),
        mb.torque.clone(),
        mb.link.clone(),
        mb.unlink.clone(),
    );
    let (log_ratio, adv_t) = match cfg.advantages {
        AdvantageMode::PerLimb => (lp - mb.old_log_prob.clone(), mb.advantages.clone()),
        AdvantageMode::Joint => {
            let d = (lp - mb.old_log_prob.clone()).reshape([g, n]).sum_dim(1);
            (d, mb.advantages.clone().reshape([g, n]).narrow(1, 0, 1))
        }
    };
    let ratio = log_ratio.clone().exp();
    let surr1 = ratio.clone() * adv_t.clone();
    let surr2 = ratio.clone().clamp(1.0 - cfg.clip, 1.0 + cfg.clip) * adv_t;
    let policy_loss = surr1.min_pair(surr2).mean().neg();
    let v = out.clone().narrow(1, VALUE, 1);
    let ret_t = mb.returns.clone();
    let v_err = (v.clone() - ret_t.clone()).powi_scalar(2);
    let value_loss = if cfg.clip_value {
        let old_v = mb.old_value.clone();
        let v_clip = old_v.clone() + (v - old_v).clamp(-cfg.clip, cfg.clip);
        v_err.max_pair((v_clip - ret_t).powi_scalar(2)).mean() * 0.5
    } else {
        v_err.mean() * 0.5
    };
    let ent = entropy(out, log_std).mean();
    let total = policy_loss.clone() + value_loss.clone() * cfg.vf_coef - ent.clone() * cfg.ent_coef;
    let ratio_d = ratio.detach();
    let approx_kl = ((ratio_d.clone() - 1.0) - log_ratio.detach()).mean();
    let clipfrac = (ratio_d - 1.0).abs().greater_elem(cfg.clip).float().mean();
    LossTerms {
        total,
        policy: policy_loss,
        value: value_loss,
        entropy: ent,
        approx_kl,
        clipfrac,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cpu;
    use limbs_train::loss::{loss_gradient, MinibatchCounts, Targets};
    use limbs_train::transition::Transitions;

    const HALF_LN_2PI: f64 = 0.918_938_533_204_672_7;
    const LN2: f64 = std::f64::consts::LN_2;

    fn t2(v: &[f32], rows: usize, cols: usize) -> Tensor<2> {
        Tensor::from_data(TensorData::new(v.to_vec(), [rows, cols]), &cpu())
    }

    fn scalar(t: Tensor<1>) -> f64 {
        t.into_scalar::<f32>() as f64
    }

    /// Log-probability of a zero torque and no link / unlink under zero means, zero logits
    /// and log-std 0: three standard-normal densities at 0 and two Bernoulli(½) zeros.
    fn lp0() -> f64 {
        -3.0 * HALF_LN_2PI - 2.0 * LN2
    }

    /// Two rows whose new/old probability ratios are 1.5 and 0.5 (outputs: zero means and
    /// logits, values 1 and 0).
    fn batch(steps: usize, limbs: usize, advantages: [f32; 2]) -> (Tensor<2>, Minibatch) {
        let out = t2(&[0., 0., 0., 0., 0., 1., 0., 0., 0., 0., 0., 0.], 2, 6);
        let old_lp = [(lp0() - 1.5f64.ln()) as f32, (lp0() - 0.5f64.ln()) as f32];
        let mb = Minibatch {
            steps,
            limbs,
            torque: t2(&[0.0; 6], 2, 3),
            link: t2(&[0.0; 2], 2, 1),
            unlink: t2(&[0.0; 2], 2, 1),
            old_log_prob: t2(&old_lp, 2, 1),
            old_value: t2(&[0.5, 1.0], 2, 1),
            advantages: t2(&advantages, 2, 1),
            returns: t2(&[2.0, 0.0], 2, 1),
        };
        (out, mb)
    }

    fn zeros3() -> Tensor<1> {
        Tensor::from_data(TensorData::new(vec![0.0f32; 3], [3]), &cpu())
    }

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-5, "{a} vs {b}");
    }

    #[test]
    fn per_limb_surrogate_is_clipped_on_the_pessimistic_side() {
        let cfg = PpoConfig::default(); // clip 0.2, vf 0.5, ent 0.01, clipped values
        let (out, mb) = batch(2, 1, [1.0, -2.0]);
        let l = ppo_loss(out, zeros3(), &mb, &cfg);
        // Row 0: ratio 1.5, A = 1: min(1.5, 1.2) = 1.2. Row 1: ratio 0.5, A = −2:
        // min(−1, 0.8·−2) = −1.6. Loss = −mean = 0.2.
        close(scalar(l.policy.clone()), 0.2);
        // Both ratios are outside 1 ± 0.2.
        close(scalar(l.clipfrac.clone()), 1.0);
        // KL estimate: mean of (ρ − 1) − ln ρ.
        close(
            scalar(l.approx_kl.clone()),
            ((0.5 - 1.5f64.ln()) + (-0.5 - 0.5f64.ln())) / 2.0,
        );
        // Values 1 and 0 against returns 2 and 0, old values 0.5 and 1: clipped to 0.7 and
        // 0.8; the larger error per row is 1.69 and 0.64, so ½·mean = 0.5825.
        close(scalar(l.value.clone()), 0.5825);
        // Entropy per row: 3·(½ + ½ln2π) for the Gaussian plus 2·ln 2 for the Bernoullis.
        let h = 3.0 * (0.5 + HALF_LN_2PI) + 2.0 * LN2;
        close(scalar(l.entropy.clone()), h);
        close(scalar(l.total), 0.2 + 0.5 * 0.5825 - 0.01 * h);
    }

    #[test]
    fn unclipped_value_loss_is_half_the_mean_squared_error() {
        let cfg = PpoConfig {
            clip_value: false,
            ..PpoConfig::default()
        };
        let (out, mb) = batch(2, 1, [1.0, -2.0]);
        close(
            scalar(ppo_loss(out, zeros3(), &mb, &cfg).value),
            0.5 * (1.0 + 0.0) / 2.0,
        );
    }

    #[test]
    fn entropy_grows_with_the_log_std() {
        let cfg = PpoConfig::default();
        let (out, mb) = batch(2, 1, [1.0, -2.0]);
        let ls = Tensor::from_data(TensorData::new(vec![0.5f32, -0.5, 1.0], [3]), &cpu());
        let l = ppo_loss(out, ls, &mb, &cfg);
        close(
            scalar(l.entropy),
            1.0 + 3.0 * (0.5 + HALF_LN_2PI) + 2.0 * LN2,
        );
    }

    #[test]
    fn joint_mode_uses_the_product_of_the_limbs_ratios_and_the_steps_advantage() {
        let cfg = PpoConfig {
            advantages: AdvantageMode::Joint,
            ..PpoConfig::default()
        };
        // One step of two limbs: joint ratio 1.5·0.5 = 0.75, inside neither clip bound's
        // favour: with A = 1, min(0.75, 0.8) = 0.75; with A = −1, min(−0.75, −0.8) = −0.8.
        let (out, mb) = batch(1, 2, [1.0, 1.0]);
        let l = ppo_loss(out, zeros3(), &mb, &cfg);
        close(scalar(l.policy), -0.75);
        close(scalar(l.approx_kl), -0.25 - 0.75f64.ln());
        close(scalar(l.clipfrac), 1.0);
        let (out, mb) = batch(1, 2, [-1.0, -1.0]);
        close(scalar(ppo_loss(out, zeros3(), &mb, &cfg).policy), 0.8);
    }

    /// The closed-form gradient against burn's autodiff of [`ppo_loss`], for both advantage
    /// modes and both value losses, on random outputs (ratios inside and outside the clip).
    #[test]
    fn the_closed_form_gradient_is_burns() {
        use rand::{Rng, SeedableRng};
        let (g, n) = (5, 3);
        let rows = g * n;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let mut r = |lo: f32, hi: f32, k: usize| -> Vec<f32> {
            (0..k).map(|_| rng.random_range(lo..hi)).collect()
        };
        let out = r(-1.5, 1.5, rows * 6);
        let log_std = r(-1.0, 0.5, 3);
        let torque = r(-2.0, 2.0, rows * 3);
        let link: Vec<f32> = r(0.0, 1.0, rows).iter().map(|x| x.round()).collect();
        let unlink: Vec<f32> = r(0.0, 1.0, rows).iter().map(|x| x.round()).collect();
        let noise = r(-0.4, 0.4, rows);
        let old_v = r(-1.0, 1.0, rows);
        let adv_rows = r(-2.0, 2.0, rows);
        // Joint mode reads the step's advantage from its first row.
        let adv_steps: Vec<f32> = (0..rows).map(|k| adv_rows[k / n * n]).collect();
        let returns = r(-1.0, 1.0, rows);
        // Old log-probabilities near the current ones, so that some ratios are clipped and
        // some not.
        let t0 = |v: &[f32], c: usize| t2(v, v.len() / c, c);
        let lp = log_prob(
            t0(&out, 6),
            Tensor::from_data(TensorData::new(log_std.clone(), [3]), &cpu()),
            t0(&torque, 3),
            t0(&link, 1),
            t0(&unlink, 1),
        )
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
        let old_lp_of = |scale: f32| -> Vec<f32> {
            lp.iter().zip(&noise).map(|(a, b)| a + b * scale).collect()
        };
        for mode in [AdvantageMode::PerLimb, AdvantageMode::Joint] {
            for clip_value in [true, false] {
                let cfg = PpoConfig {
                    advantages: mode,
                    clip_value,
                    ..PpoConfig::default()
                };
                // Joint ratios multiply n limbs' ratios: smaller per-row noise.
                let old_lp = old_lp_of(if mode == AdvantageMode::Joint {
                    0.5
                } else {
                    1.0
                });
                let adv = if mode == AdvantageMode::Joint {
                    &adv_steps
                } else {
                    &adv_rows
                };
                let ad = cpu().autodiff();
                let t = |v: &[f32], c: usize| -> Tensor<2> {
                    Tensor::from_data(TensorData::new(v.to_vec(), [v.len() / c, c]), &ad)
                };
                let out_t = t(&out, 6).require_grad();
                let ls_t = Tensor::<1>::from_data(TensorData::new(log_std.clone(), [3]), &ad)
                    .require_grad();
                let mb = Minibatch {
                    steps: g,
                    limbs: n,
                    torque: t(&torque, 3),
                    link: t(&link, 1),
                    unlink: t(&unlink, 1),
                    old_log_prob: t(&old_lp, 1),
                    old_value: t(&old_v, 1),
                    advantages: t(adv, 1),
                    returns: t(&returns, 1),
                };
                let terms = ppo_loss(out_t.clone(), ls_t.clone(), &mb, &cfg);
                let grads = terms.total.backward();
                let want_out = out_t
                    .grad(&grads)
                    .unwrap()
                    .into_data()
                    .try_to_vec::<f32>()
                    .unwrap();
                let want_ls = ls_t
                    .grad(&grads)
                    .unwrap()
                    .into_data()
                    .try_to_vec::<f32>()
                    .unwrap();
                let batch = Transitions {
                    limbs: n,
                    torque: torque.clone(),
                    link: link.clone(),
                    unlink: unlink.clone(),
                    log_prob: old_lp.clone(),
                    value: old_v.clone(),
                    ..Transitions::default()
                };
                let targets = Targets {
                    advantages: adv,
                    returns: &returns,
                };
                let counts = MinibatchCounts {
                    rows,
                    ratios: if mode == AdvantageMode::Joint {
                        g
                    } else {
                        rows
                    },
                };
                let mut d_out = Vec::new();
                let ls = [log_std[0], log_std[1], log_std[2]];
                let (d_ls, sums) =
                    loss_gradient(&out, ls, &batch, targets, counts, &cfg, &mut d_out);
                let what = format!("{mode:?}, clip_value {clip_value}");
                for (k, (a, b)) in d_out.iter().zip(&want_out).enumerate() {
                    assert!(
                        (a - b).abs() < 1e-6 + 1e-4 * b.abs(),
                        "{what}: d_out[{k}] {a} vs {b}"
                    );
                }
                for k in 0..3 {
                    assert!(
                        (d_ls[k] - want_ls[k]).abs() < 1e-5,
                        "{what}: d_log_std[{k}] {} vs {}",
                        d_ls[k],
                        want_ls[k]
                    );
                }
                let ratios = counts.ratios as f64;
                close(sums.policy / ratios, scalar(terms.policy));
                close(sums.value / rows as f64, scalar(terms.value));
                close(sums.entropy / rows as f64, scalar(terms.entropy));
                close(sums.approx_kl / ratios, scalar(terms.approx_kl));
                close(sums.clipped / ratios, scalar(terms.clipfrac));
                // Some ratios were clipped and some not, so both branches were checked.
                assert!(
                    sums.clipped > 0.0 && sums.clipped < ratios,
                    "{what}: {}",
                    sums.clipped
                );
            }
        }
    }
}
