//! The PPO update: clipped surrogate, clipped value loss, entropy bonus, RMSProp.
//!
//! Minibatches are sets of whole environment steps (all N limbs of a step together), so
//! each minibatch carries complete assembly graphs and the policy is re-evaluated on
//! exactly the graph it acted on.
//!
//! The forward and backward passes are the fused ones of [`limbs_policy::fused`]; each
//! minibatch is cut into [`SHARDS`] shards of whole steps, run in parallel when the update
//! has threads, whose gradients are summed in a fixed order.

use limbs_policy::{FlatPolicy, Workspace};
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::config::{AdvantageMode, PpoConfig};
use crate::gae::gae;
use crate::loss::{loss_gradient, LossSums, MinibatchCounts, Targets};
use crate::optim::RmsProp;
use crate::rollout::Rollout;
use crate::transition::Transitions;

/// Shards per minibatch: each minibatch's environment steps are cut into this many
/// contiguous parts whose gradients are computed independently (on as many threads as the
/// update has) and summed in shard order, so that a run gives the same result bit for bit
/// for any thread count.
pub const SHARDS: usize = 2;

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

/// One shard of a minibatch: the transitions of some of its environment steps with their
/// targets, and the buffers of their gradient, reused from minibatch to minibatch.
#[derive(Default)]
struct Shard {
    batch: Transitions,
    advantages: Vec<f32>,
    returns: Vec<f32>,
    ws: Workspace,
    d_out: Vec<f32>,
    grads: Vec<f32>,
    d_log_std: [f32; 3],
    sums: LossSums,
}

impl Shard {
    /// Gathers the rows of environment steps `steps` (indices `t·E + env`) of `ro`.
    fn gather(&mut self, ro: &Rollout, steps: &[usize], adv: &[f32], returns: &[f32]) {
        let n = ro.limbs;
        self.batch.clear(n);
        self.advantages.clear();
        self.returns.clear();
        for &s in steps {
            // Its rows are contiguous in the rollout.
            let rows = s * n..(s + 1) * n;
            self.batch.extend_from(&ro.transitions, rows.clone());
            self.advantages.extend_from_slice(&adv[rows.clone()]);
            self.returns.extend_from_slice(&returns[rows]);
        }
    }

    /// Forward, loss and backward of the gathered shard under `policy`: fills `grads`,
    /// `d_log_std` and `sums`.
    fn gradient(&mut self, policy: &FlatPolicy, counts: MinibatchCounts, cfg: &PpoConfig) {
        self.grads.clear();
        self.grads.resize(policy.layout.len, 0.0);
        let out = policy.forward(&self.batch.obs, &self.batch.graph, &mut self.ws);
        let targets = Targets {
            advantages: &self.advantages,
            returns: &self.returns,
        };
        let (d_log_std, sums) = loss_gradient(
            out,
            policy.log_std(),
            &self.batch,
            targets,
            counts,
            cfg,
            &mut self.d_out,
        );
        policy.backward(&mut self.ws, &self.d_out, &mut self.grads);
        self.d_log_std = d_log_std;
        self.sums = sums;
    }
}

/// GAE advantages and returns of every limb row of `ro` (before any normalisation).
pub fn per_limb_advantages(ro: &Rollout, cfg: &PpoConfig) -> crate::gae::Advantages {
    gae(
        &ro.transitions.reward,
        &ro.transitions.value,
        &ro.transitions.reset,
        &ro.last_value,
        cfg.gamma,
        cfg.gae_lambda,
    )
}

/// What the PPO loss fits on a rollout: per limb row, its advantage (as the config's mode
/// and normalisation say) and its return, and how well the rollout's values explained the
/// returns.
pub struct PpoTargets {
    /// Advantage of every limb row (joint mode: each step's one advantage, on all its limbs).
    pub advantages: Vec<f32>,
    /// Per-limb GAE return of every limb row.
    pub returns: Vec<f32>,
    /// `1 − Var(R − V) / Var(R)` (NaN when the returns have no variance).
    pub explained_variance: f64,
}

/// The advantages and returns of `ro` under `cfg` (GAE per limb or per environment,
/// normalised when `cfg.normalize_advantages`).
pub fn targets(ro: &Rollout, cfg: &PpoConfig) -> PpoTargets {
    let n = ro.limbs;
    let per_limb = per_limb_advantages(ro, cfg);
    let mut adv = match cfg.advantages {
        AdvantageMode::PerLimb => per_limb.advantages,
        AdvantageMode::Joint => {
            // One stream per environment: summed rewards and values.
            let sum =
                |v: &[f32]| -> Vec<f32> { v.chunks_exact(n).map(|c| c.iter().sum()).collect() };
            let reset_env: Vec<bool> = ro.transitions.reset.chunks_exact(n).map(|c| c[0]).collect();
            let joint = gae(
                &sum(&ro.transitions.reward),
                &sum(&ro.transitions.value),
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
    let returns = per_limb.returns;
    let explained_variance = {
        let m = returns.iter().map(|&r| r as f64).sum::<f64>() / returns.len() as f64;
        let var_r = returns.iter().map(|&r| (r as f64 - m).powi(2)).sum::<f64>();
        let var_e = returns
            .iter()
            .zip(&ro.transitions.value)
            .map(|(&r, &v)| (r as f64 - v as f64).powi(2))
            .sum::<f64>();
        if var_r > 0.0 {
            1.0 - var_e / var_r
        } else {
            f64::NAN
        }
    };
    PpoTargets {
        advantages: adv,
        returns,
        explained_variance,
    }
}

/// Runs `run(k, shard)` for every shard, on the current pool's threads when `parallel`.
fn each_shard(parallel: bool, shards: &mut [Shard], run: impl Fn(usize, &mut Shard) + Sync) {
    if parallel {
        shards
            .par_iter_mut()
            .enumerate()
            .for_each(|(k, s)| run(k, s));
    } else {
        for (k, s) in shards.iter_mut().enumerate() {
            run(k, s);
        }
    }
}

/// Runs the PPO epochs on `ro`, updating `policy` and `optim`; returns the stats. `pool`
/// runs the shards of each minibatch in parallel (the result is the same without it).
pub fn update(
    policy: &mut FlatPolicy,
    optim: &mut RmsProp,
    ro: &Rollout,
    cfg: &PpoConfig,
    lr: f64,
    rng: &mut ChaCha8Rng,
    pool: Option<&rayon::ThreadPool>,
) -> UpdateStats {
    let (t_steps, e, n) = (ro.steps, ro.envs, ro.limbs);
    let PpoTargets {
        advantages: adv,
        returns,
        explained_variance,
    } = targets(ro, cfg);
    let returns = &returns;
    let steps_total = t_steps * e; // environment steps in the rollout
    let mb_steps = (steps_total / cfg.minibatches).max(1);
    let mut order: Vec<usize> = (0..steps_total).collect();
    let mut stats = UpdateStats {
        explained_variance,
        ..Default::default()
    };
    let mut shards: Vec<Shard> = (0..SHARDS).map(|_| Shard::default()).collect();
    let mut grads = vec![0.0f32; policy.layout.len];
    let log_std = policy.layout.log_std;
    let mut count = 0.0;
    let parallel = pool.is_some();
    let mut epochs = || {
        for _ in 0..cfg.epochs {
            order.shuffle(rng);
            for chunk in order.chunks(mb_steps) {
                let g = chunk.len();
                let counts = MinibatchCounts {
                    rows: g * n,
                    ratios: match cfg.advantages {
                        AdvantageMode::PerLimb => g * n,
                        AdvantageMode::Joint => g,
                    },
                };
                let frozen = &*policy;
                let run = |k: usize, s: &mut Shard| {
                    s.gather(
                        ro,
                        &chunk[k * g / SHARDS..(k + 1) * g / SHARDS],
                        &adv,
                        returns,
                    );
                    if s.batch.rows() > 0 {
                        s.gradient(frozen, counts, cfg);
                    } else {
                        s.grads.clear();
                        s.grads.resize(frozen.layout.len, 0.0);
                        s.d_log_std = [0.0; 3];
                        s.sums = LossSums::default();
                    }
                };
                each_shard(parallel, &mut shards, run);
                // Sum in shard order: the same bits whatever ran where.
                let mut d_log_std = shards[0].d_log_std;
                let mut sums = shards[0].sums;
                for s in &shards[1..] {
                    for (a, b) in d_log_std.iter_mut().zip(s.d_log_std) {
                        *a += b;
                    }
                    sums += s.sums;
                }
                let shards = &shards;
                let finish = |offset: usize, part: &mut [f32]| {
                    let range = offset..offset + part.len();
                    part.copy_from_slice(&shards[0].grads[range.clone()]);
                    for s in &shards[1..] {
                        for (a, b) in part.iter_mut().zip(&s.grads[range.clone()]) {
                            *a += b;
                        }
                    }
                    for (j, d) in (log_std..log_std + 3).zip(d_log_std) {
                        if range.contains(&j) {
                            part[j - offset] += d;
                        }
                    }
                };
                if parallel {
                    optim.step_in_two(lr, &mut policy.values, &mut grads, finish);
                } else {
                    finish(0, &mut grads);
                    optim.step(lr, &mut policy.values, &mut grads);
                }
                if cfg.max_log_std < f32::INFINITY {
                    for v in &mut policy.values[log_std..log_std + 3] {
                        *v = v.min(cfg.max_log_std);
                    }
                }
                let (rows, ratios) = (counts.rows as f64, counts.ratios as f64);
                stats.policy_loss += sums.policy / ratios;
                stats.value_loss += sums.value / rows;
                stats.entropy += sums.entropy / rows;
                stats.approx_kl += sums.approx_kl / ratios;
                stats.clipfrac += sums.clipped / ratios;
                count += 1.0;
            }
        }
    };
    // The whole update runs on the pool's threads, so that each minibatch's fork costs a
    // steal rather than a hand-over from an outside thread.
    match pool {
        Some(pool) => pool.install(epochs),
        None => epochs(),
    }
    stats.policy_loss /= count;
    stats.value_loss /= count;
    stats.entropy /= count;
    stats.approx_kl /= count;
    stats.clipfrac /= count;
    stats
}
