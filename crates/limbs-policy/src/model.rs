//! The policy networks: the Dynamic Graph Network and its variants, and the monolithic
//! baseline, behind one module type selected by [`PolicyKind`].
//!
//! Every variant maps a batch of limb rows (observations, normalised) to one output row per
//! limb: `[torque mean x3, link logit, unlink logit, value]` ([`OUT_DIM`] = 6).

use burn::module::Param;
use burn::nn::Linear;
use burn::prelude::*;
use burn::tensor::activation::relu;
use burn::tensor::IndexingUpdateOp;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::plan::DevicePlan;
use crate::PolicyError;

/// Outputs per limb row: 3 torque means, link logit, unlink logit, value.
pub const OUT_DIM: usize = 6;
/// Column of the link logit in an output row.
pub const LINK: usize = 3;
/// Column of the unlink logit.
pub const UNLINK: usize = 4;
/// Column of the value.
pub const VALUE: usize = 5;

/// Which network, and how messages flow.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PolicyKind {
    /// The paper's DGN: one shared network per limb; each limb receives the sum of its
    /// children's messages and sends one to its parent (leaves to root, within the step).
    #[serde(rename = "dgn")]
    Dgn,
    /// DGN with messages forced to zero (the paper's Algorithm 3).
    #[serde(rename = "dgn-nomsg")]
    DgnNoMsg,
    /// DGN with messages from the root to the leaves: each limb receives its parent's message.
    #[serde(rename = "dgn-topdown")]
    DgnTopDown,
    /// Both directions (as in SMP): a bottom-up pass of a message network, then a top-down
    /// pass of the action network that also receives the children's bottom-up messages.
    #[serde(rename = "dgn-both")]
    DgnBoth,
    /// One network over the concatenated observations of all N limbs, emitting all N rows.
    #[serde(rename = "monolithic")]
    Monolithic,
}

impl PolicyKind {
    /// The config name of this kind.
    pub fn name(self) -> &'static str {
        match self {
            PolicyKind::Dgn => "dgn",
            PolicyKind::DgnNoMsg => "dgn-nomsg",
            PolicyKind::DgnTopDown => "dgn-topdown",
            PolicyKind::DgnBoth => "dgn-both",
            PolicyKind::Monolithic => "monolithic",
        }
    }
}

/// Architecture and initialisation of a policy; the network kind comes with the method
/// (`limbs_policy::Method`), not from here.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PolicyConfig {
    /// Read only: the network kind that configs written before `method` existed kept here
    /// (`[policy] kind = "monolithic"`). A training config turns it into its method and
    /// clears it; it is never written.
    #[serde(rename = "kind", skip_serializing)]
    pub legacy_kind: Option<PolicyKind>,
    /// Width of the hidden layers. Default 64.
    pub hidden: usize,
    /// Fully connected layers (the paper: 4). Default 4.
    pub layers: usize,
    /// Message length (the paper: 32). Default 32.
    pub message_dim: usize,
    /// Initial log standard deviation of the torque Gaussian. Default −0.5.
    pub init_log_std: f32,
    /// Initial bias of the link logit. Default 0 (p = 0.5).
    pub init_link_logit: f32,
    /// Initial bias of the unlink logit. Default −3 (p ≈ 0.05).
    pub init_unlink_logit: f32,
}

impl Default for PolicyConfig {
    fn default() -> Self {
        Self {
            legacy_kind: None,
            hidden: 64,
            layers: 4,
            message_dim: 32,
            init_log_std: -0.5,
            init_link_logit: 0.0,
            init_unlink_logit: -3.0,
        }
    }
}

impl PolicyConfig {
    /// Checks the values; the error names the field.
    pub fn validate(&self) -> Result<(), PolicyError> {
        let bad = |field: &str, value: String, expected: &str| {
            Err(PolicyError::InvalidConfig {
                field: field.into(),
                value,
                expected: expected.into(),
            })
        };
        if !(1..=4096).contains(&self.hidden) {
            return bad("policy.hidden", self.hidden.to_string(), "1..=4096");
        }
        if !(2..=16).contains(&self.layers) {
            return bad("policy.layers", self.layers.to_string(), "2..=16");
        }
        if !(1..=1024).contains(&self.message_dim) {
            return bad(
                "policy.message_dim",
                self.message_dim.to_string(),
                "1..=1024",
            );
        }
        for (f, v) in [
            ("policy.init_log_std", self.init_log_std),
            ("policy.init_link_logit", self.init_link_logit),
            ("policy.init_unlink_logit", self.init_unlink_logit),
        ] {
            if !(v.is_finite() && v.abs() <= 20.0) {
                return bad(f, v.to_string(), "a number in [-20, 20]");
            }
        }
        Ok(())
    }
}

/// A stack of fully connected layers with ReLU between them (none after the last).
#[derive(Module, Debug)]
pub struct Mlp {
    /// The layers, input first.
    pub layers: Vec<Linear>,
}

impl Mlp {
    /// Runs the stack on `x` (`[rows, in]`) and returns `[rows, out]`.
    pub fn forward(&self, mut x: Tensor<2>) -> Tensor<2> {
        let last = self.layers.len() - 1;
        for (k, layer) in self.layers.iter().enumerate() {
            x = layer.forward(x);
            if k < last {
                x = relu(x);
            }
        }
        x
    }
}

/// The policy module: networks plus the state-independent torque log-std.
#[derive(Module, Debug)]
pub struct Policy {
    /// The action network (the only one except for `dgn-both`).
    pub main: Mlp,
    /// The bottom-up message network of `dgn-both`.
    pub up: Option<Mlp>,
    /// Log standard deviation of the torque Gaussian, per torque axis.
    pub log_std: Param<Tensor<1>>,
    #[module(skip)]
    kind: PolicyKind,
    #[module(skip)]
    message_dim: usize,
    #[module(skip)]
    num_limbs: usize,
    #[module(skip)]
    obs_dim: usize,
}

/// Deterministic parameter ids, so that optimiser state saved with a checkpoint finds its
/// parameters again after a reload.
struct Init {
    rng: ChaCha8Rng,
    next_id: u64,
}

impl Init {
    fn param<const D: usize>(&mut self, t: Tensor<D>) -> Param<Tensor<D>> {
        let mut p = Param::from_tensor(t);
        self.next_id += 1;
        p.id = burn::module::ParamId::from(self.next_id);
        p
    }

    /// PyTorch's default `nn.Linear` initialisation, U(±1/√fan_in), times `gain(column)`.
    fn linear(
        &mut self,
        fan_in: usize,
        fan_out: usize,
        gain: &dyn Fn(usize) -> f32,
        bias: Option<&[f32]>,
        device: &Device,
    ) -> Linear {
        let k = 1.0 / (fan_in as f32).sqrt();
        let w: Vec<f32> = (0..fan_in * fan_out)
            .map(|i| self.rng.random_range(-k..k) * gain(i % fan_out))
            .collect();
        let mut b: Vec<f32> = (0..fan_out)
            .map(|c| self.rng.random_range(-k..k) * gain(c))
            .collect();
        if let Some(fixed) = bias {
            for (dst, src) in b.iter_mut().zip(fixed) {
                *dst = *src;
            }
        }
        Linear {
            weight: self.param(Tensor::from_data(
                TensorData::new(w, [fan_in, fan_out]),
                device,
            )),
            bias: Some(self.param(Tensor::from_data(TensorData::new(b, [fan_out]), device))),
        }
    }

    /// An MLP whose last layer's first `head_cols` columns (actions and values) start 10x
    /// smaller, so that the initial policy is near its biases; message columns keep gain 1.
    fn mlp(
        &mut self,
        dims: &[usize],
        head_cols: usize,
        out_bias: Option<&[f32]>,
        device: &Device,
    ) -> Mlp {
        let n = dims.len() - 1;
        let head = move |c: usize| if c < head_cols { 0.1 } else { 1.0 };
        let one = |_: usize| 1.0;
        Mlp {
            layers: (0..n)
                .map(|k| {
                    let last = k == n - 1;
                    let gain: &dyn Fn(usize) -> f32 = if last { &head } else { &one };
                    self.linear(
                        dims[k],
                        dims[k + 1],
                        gain,
                        if last { out_bias } else { None },
                        device,
                    )
                })
                .collect(),
        }
    }
}

impl Policy {
    /// A freshly initialised network of `kind` for limbs with `obs_dim` observations;
    /// `num_limbs` is the fixed limb count of a monolithic policy (ignored by the DGN variants).
    pub fn new(
        kind: PolicyKind,
        cfg: &PolicyConfig,
        obs_dim: usize,
        num_limbs: usize,
        seed: u64,
        device: &Device,
    ) -> Result<Self, PolicyError> {
        cfg.validate()?;
        let mut init = Init {
            rng: ChaCha8Rng::seed_from_u64(seed),
            next_id: 0,
        };
        let h = cfg.hidden;
        let m = cfg.message_dim;
        let hidden = |input: usize, output: usize| {
            let mut d = vec![input];
            d.extend(std::iter::repeat_n(h, cfg.layers - 1));
            d.push(output);
            d
        };
        let head_bias = |rows: usize| {
            let mut b = Vec::with_capacity(rows * OUT_DIM);
            for _ in 0..rows {
                b.extend([
                    0.0,
                    0.0,
                    0.0,
                    cfg.init_link_logit,
                    cfg.init_unlink_logit,
                    0.0,
                ]);
            }
            b
        };
        let (main, up) = match kind {
            PolicyKind::Monolithic => {
                if num_limbs == 0 {
                    return Err(PolicyError::InvalidConfig {
                        field: "num_limbs".into(),
                        value: "0".into(),
                        expected: "at least 1 for a monolithic policy".into(),
                    });
                }
                let bias = head_bias(num_limbs);
                (
                    init.mlp(
                        &hidden(obs_dim * num_limbs, OUT_DIM * num_limbs),
                        OUT_DIM * num_limbs,
                        Some(&bias),
                        device,
                    ),
                    None,
                )
            }
            PolicyKind::DgnBoth => {
                let up = init.mlp(&hidden(obs_dim + m, m), 0, None, device);
                let mut bias = head_bias(1);
                bias.extend(std::iter::repeat_n(0.0, m));
                (
                    init.mlp(
                        &hidden(obs_dim + 2 * m, OUT_DIM + m),
                        OUT_DIM,
                        Some(&bias),
                        device,
                    ),
                    Some(up),
                )
            }
            _ => {
                let mut bias = head_bias(1);
                bias.extend(std::iter::repeat_n(0.0, m));
                (
                    init.mlp(
                        &hidden(obs_dim + m, OUT_DIM + m),
                        OUT_DIM,
                        Some(&bias),
                        device,
                    ),
                    None,
                )
            }
        };
        let log_std = init.param(Tensor::from_data(
            TensorData::new(vec![cfg.init_log_std; 3], [3]),
            device,
        ));
        Ok(Self {
            main,
            up,
            log_std,
            kind,
            message_dim: m,
            num_limbs,
            obs_dim,
        })
    }

    /// The variant.
    pub fn kind(&self) -> PolicyKind {
        self.kind
    }

    /// The limb count a monolithic policy was built for (0 for a DGN).
    pub fn num_limbs(&self) -> usize {
        if self.kind == PolicyKind::Monolithic {
            self.num_limbs
        } else {
            0
        }
    }

    /// Observation length per limb.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Message length.
    pub fn message_dim(&self) -> usize {
        self.message_dim
    }

    /// Evaluates the policy on `obs` (`[rows, obs_dim]`) with the batch's graph `plan`;
    /// returns `[rows, OUT_DIM]` in row order.
    ///
    /// For `monolithic`, rows must come in contiguous groups of `num_limbs` (one environment
    /// step each) and the plan is not used.
    pub fn forward(&self, obs: Tensor<2>, plan: &DevicePlan) -> Tensor<2> {
        let device = obs.device();
        let m = self.message_dim;
        let rows = plan.num_rows;
        match self.kind {
            PolicyKind::Monolithic => {
                let n = self.num_limbs;
                let x = obs.reshape([rows / n, n * self.obs_dim]);
                self.main.forward(x).reshape([rows, OUT_DIM])
            }
            PolicyKind::DgnNoMsg => {
                let zeros = Tensor::zeros([rows, m], &device);
                self.main
                    .forward(Tensor::cat(vec![obs, zeros], 1))
                    .narrow(1, 0, OUT_DIM)
            }
            PolicyKind::Dgn => {
                let levels = plan.levels.len();
                let mut outs: Vec<Option<Tensor<2>>> = vec![None; levels];
                let mut incoming: Option<Tensor<2>> = None;
                for d in (0..levels).rev() {
                    let x = obs.clone().select(0, plan.levels[d].clone());
                    let msg_in = incoming
                        .take()
                        .unwrap_or_else(|| Tensor::zeros([plan.sizes[d], m], &device));
                    let y = self.main.forward(Tensor::cat(vec![x, msg_in], 1));
                    if d > 0 {
                        let msg = y.clone().narrow(1, OUT_DIM, m);
                        incoming = Some(
                            Tensor::zeros([plan.sizes[d - 1], m], &device).select_assign(
                                0,
                                plan.parent_pos[d].clone(),
                                msg,
                                IndexingUpdateOp::Add,
                            ),
                        );
                    }
                    outs[d] = Some(y.narrow(1, 0, OUT_DIM));
                }
                restore_order(outs, plan)
            }
            PolicyKind::DgnTopDown => {
                let levels = plan.levels.len();
                let mut outs: Vec<Option<Tensor<2>>> = vec![None; levels];
                let mut from_parent: Option<Tensor<2>> = None;
                for (d, out) in outs.iter_mut().enumerate() {
                    let x = obs.clone().select(0, plan.levels[d].clone());
                    let msg_in = match from_parent.take() {
                        Some(parent_msgs) => parent_msgs.select(0, plan.parent_pos[d].clone()),
                        None => Tensor::zeros([plan.sizes[d], m], &device),
                    };
                    let y = self.main.forward(Tensor::cat(vec![x, msg_in], 1));
                    from_parent = Some(y.clone().narrow(1, OUT_DIM, m));
                    *out = Some(y.narrow(1, 0, OUT_DIM));
                }
                restore_order(outs, plan)
            }
            PolicyKind::DgnBoth => {
                let up_net = self.up.as_ref().expect("dgn-both has an up network");
                let levels = plan.levels.len();
                // Bottom-up: each level's summed children messages, kept for the second pass.
                let mut child_sums: Vec<Option<Tensor<2>>> = vec![None; levels];
                let mut incoming: Option<Tensor<2>> = None;
                for d in (0..levels).rev() {
                    let x = obs.clone().select(0, plan.levels[d].clone());
                    let msg_in = incoming
                        .take()
                        .unwrap_or_else(|| Tensor::zeros([plan.sizes[d], m], &device));
                    child_sums[d] = Some(msg_in.clone());
                    if d > 0 {
                        let msg = up_net.forward(Tensor::cat(vec![x, msg_in], 1));
                        incoming = Some(
                            Tensor::zeros([plan.sizes[d - 1], m], &device).select_assign(
                                0,
                                plan.parent_pos[d].clone(),
                                msg,
                                IndexingUpdateOp::Add,
                            ),
                        );
                    }
                }
                let mut outs: Vec<Option<Tensor<2>>> = vec![None; levels];
                let mut from_parent: Option<Tensor<2>> = None;
                for (d, out) in outs.iter_mut().enumerate() {
                    let x = obs.clone().select(0, plan.levels[d].clone());
                    let down = match from_parent.take() {
                        Some(p) => p.select(0, plan.parent_pos[d].clone()),
                        None => Tensor::zeros([plan.sizes[d], m], &device),
                    };
                    let up = child_sums[d].take().expect("filled in the first pass");
                    let y = self.main.forward(Tensor::cat(vec![x, up, down], 1));
                    from_parent = Some(y.clone().narrow(1, OUT_DIM, m));
                    *out = Some(y.narrow(1, 0, OUT_DIM));
                }
                restore_order(outs, plan)
            }
        }
    }
}

fn restore_order(outs: Vec<Option<Tensor<2>>>, plan: &DevicePlan) -> Tensor<2> {
    let all: Vec<Tensor<2>> = outs
        .into_iter()
        .map(|o| o.expect("every level evaluated"))
        .collect();
    Tensor::cat(all, 0).select(0, plan.inverse.clone())
}
