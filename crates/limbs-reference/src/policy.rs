//! The policy networks as one burn module type selected by [`PolicyKind`]: the Dynamic
//! Graph Network and its variants, and the monolithic baseline, evaluated level by level
//! with burn's tensor operations (gathers, scatter-adds, concatenations), so that burn's
//! autodiff differentiates them.

use burn::module::Param;
use burn::nn::Linear;
use burn::prelude::*;
use burn::tensor::activation::relu;
use burn::tensor::IndexingUpdateOp;
use limbs_policy::checkpoint::NamedTensor;
use limbs_policy::config::OUT_DIM;
use limbs_policy::fused::{LayerSpan, Layout, NetLayout, NormSpan, RELATIONS};
use limbs_policy::{FlatPolicy, PolicyConfig, PolicyError, PolicyKind};

use crate::plan::{Assemblies, DevicePlan};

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

/// Builds modules from a flat parameter vector, numbering their parameter ids in the order
/// they are made.
struct Builder<'a> {
    next_id: u64,
    values: &'a [f32],
    device: &'a Device,
}

impl Builder<'_> {
    fn id(&mut self) -> burn::module::ParamId {
        self.next_id += 1;
        burn::module::ParamId::from(self.next_id)
    }

    fn vector(&mut self, offset: usize, len: usize) -> Param<Tensor<1>> {
        let data = TensorData::new(self.values[offset..offset + len].to_vec(), [len]);
        let mut p = Param::from_tensor(Tensor::<1>::from_data(data, self.device));
        p.id = self.id();
        p
    }

    fn matrix(&mut self, offset: usize, rows: usize, cols: usize) -> Param<Tensor<2>> {
        let data = TensorData::new(
            self.values[offset..offset + rows * cols].to_vec(),
            [rows, cols],
        );
        let mut p = Param::from_tensor(Tensor::<2>::from_data(data, self.device));
        p.id = self.id();
        p
    }

    fn linear(&mut self, s: &LayerSpan) -> Linear {
        let weight = self.matrix(s.weight, s.fan_in, s.fan_out);
        Linear {
            weight,
            bias: Some(self.vector(s.bias, s.fan_out)),
        }
    }

    fn mlp(&mut self, net: &NetLayout) -> Mlp {
        Mlp {
            layers: net.layers.iter().map(|s| self.linear(s)).collect(),
        }
    }

    fn norm(&mut self, n: &NormSpan, width: usize) -> Norm {
        let gain = self.vector(n.gain, width);
        Norm {
            gain,
            bias: self.vector(n.bias, width),
        }
    }
}

/// A layer norm's gains and biases.
#[derive(Module, Debug)]
pub struct Norm {
    /// Gains.
    pub gain: Param<Tensor<1>>,
    /// Biases.
    pub bias: Param<Tensor<1>>,
}

impl Norm {
    /// `(x − μ)/√(σ² + ε) · gain + bias` over each row of `x`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let [_, w] = x.dims();
        let mean = x.clone().mean_dim(1);
        let centred = x - mean;
        let var = centred.clone().powf_scalar(2.0).mean_dim(1);
        let xhat = centred / (var + 1e-5).sqrt();
        xhat * self.gain.val().reshape([1, w]) + self.bias.val().reshape([1, w])
    }
}

/// One pre-norm transformer block.
#[derive(Module, Debug)]
pub struct Block {
    /// Norm before the attention.
    pub norm1: Norm,
    /// Query projection.
    pub query: Linear,
    /// Key projection.
    pub key: Linear,
    /// Value projection.
    pub value: Linear,
    /// Output projection.
    pub out: Linear,
    /// Norm before the feed-forward layers.
    pub norm2: Norm,
    /// First feed-forward layer.
    pub ff1: Linear,
    /// Second feed-forward layer.
    pub ff2: Linear,
    /// `attn-graph`: attention biases, `[heads, relations]`.
    pub relation_bias: Option<Param<Tensor<2>>>,
}

/// The transformer of an attention kind, before its head.
#[derive(Module, Debug)]
pub struct Transformer {
    /// Observation to token.
    pub embed: Linear,
    /// The blocks.
    pub blocks: Vec<Block>,
    /// The final norm.
    pub norm: Norm,
}

/// The policy module: networks plus the state-independent torque log-std.
#[derive(Module, Debug)]
pub struct Policy {
    /// The action network (the only one except for `dgn-both`).
    pub main: Mlp,
    /// The bottom-up message network of `dgn-both`.
    pub up: Option<Mlp>,
    /// The transformer of an attention kind (its head is `main`).
    pub attention: Option<Transformer>,
    /// Log standard deviation of the torque Gaussian, per torque axis.
    pub log_std: Param<Tensor<1>>,
    #[module(skip)]
    layout: Layout,
}

impl Policy {
    /// A freshly initialised network: [`FlatPolicy::new`]'s parameters as a burn module.
    pub fn new(
        kind: PolicyKind,
        cfg: &PolicyConfig,
        obs_dim: usize,
        num_limbs: usize,
        seed: u64,
        device: &Device,
    ) -> Result<Self, PolicyError> {
        Ok(Self::from_flat(
            &FlatPolicy::new(kind, cfg, obs_dim, num_limbs, seed)?,
            device,
        ))
    }

    /// The burn module holding `flat`'s parameters, value for value. Parameter ids are
    /// numbered in initialisation order (the message network of `dgn-both` first), so
    /// that two modules of the same layout name their parameters alike.
    pub fn from_flat(flat: &FlatPolicy, device: &Device) -> Self {
        let l = &flat.layout;
        let mut b = Builder {
            next_id: 0,
            values: &flat.values,
            device,
        };
        let attention = l.attention.as_ref().map(|a| Transformer {
            embed: b.linear(&a.embed),
            blocks: a
                .blocks
                .iter()
                .map(|blk| Block {
                    norm1: b.norm(&blk.norm1, a.width),
                    query: b.linear(&blk.query),
                    key: b.linear(&blk.key),
                    value: b.linear(&blk.value),
                    out: b.linear(&blk.out),
                    norm2: b.norm(&blk.norm2, a.width),
                    ff1: b.linear(&blk.ff1),
                    ff2: b.linear(&blk.ff2),
                    relation_bias: blk.relation_bias.map(|r| b.matrix(r, a.heads, RELATIONS)),
                })
                .collect(),
            norm: b.norm(&a.norm, a.width),
        });
        let up = l.up.as_ref().map(|net| b.mlp(net));
        let main = b.mlp(&l.main);
        let log_std = b.vector(l.log_std, 3);
        Self {
            main,
            up,
            attention,
            log_std,
            layout: l.clone(),
        }
    }

    /// The module's parameters as a [`FlatPolicy`] of its layout.
    pub fn to_flat(&self) -> FlatPolicy {
        let l = &self.layout;
        FlatPolicy::from_named(l.kind, &l.config(), l.obs_dim, l.num_limbs, &self.named())
            .expect("a module's tensors fit its own layout")
    }

    /// Replaces the parameters with `tensors` (by the checkpoint's names), keeping the
    /// layout and the device; the error names a missing, misshapen or non-finite tensor.
    pub fn load_named(&mut self, tensors: &[NamedTensor]) -> Result<(), PolicyError> {
        let l = &self.layout;
        let flat = FlatPolicy::from_named(l.kind, &l.config(), l.obs_dim, l.num_limbs, tensors)?;
        *self = Self::from_flat(&flat, &self.log_std.val().device());
        Ok(())
    }

    /// Every parameter as a named tensor (the checkpoint's names).
    pub fn named(&self) -> Vec<NamedTensor> {
        fn export<const D: usize>(name: String, p: &Param<Tensor<D>>, out: &mut Vec<NamedTensor>) {
            let t = p.val();
            let shape = t.dims().to_vec();
            let data = t.into_data().try_to_vec::<f32>().expect("f32 tensor");
            out.push(NamedTensor { name, shape, data });
        }
        let mut out = Vec::new();
        let mlp = |prefix: &str, m: &Mlp, out: &mut Vec<NamedTensor>| {
            for (k, l) in m.layers.iter().enumerate() {
                export(format!("{prefix}.layers.{k}.weight"), &l.weight, out);
                if let Some(b) = &l.bias {
                    export(format!("{prefix}.layers.{k}.bias"), b, out);
                }
            }
        };
        let linear = |name: String, l: &Linear, out: &mut Vec<NamedTensor>| {
            export(format!("{name}.weight"), &l.weight, out);
            export(
                format!("{name}.bias"),
                l.bias.as_ref().expect("a bias"),
                out,
            );
        };
        let norm = |name: String, n: &Norm, out: &mut Vec<NamedTensor>| {
            export(format!("{name}.gain"), &n.gain, out);
            export(format!("{name}.bias"), &n.bias, out);
        };
        if let Some(t) = &self.attention {
            linear("attn.embed".into(), &t.embed, &mut out);
            for (b, blk) in t.blocks.iter().enumerate() {
                let name = |part: &str| format!("attn.blocks.{b}.{part}");
                norm(name("norm1"), &blk.norm1, &mut out);
                linear(name("query"), &blk.query, &mut out);
                linear(name("key"), &blk.key, &mut out);
                linear(name("value"), &blk.value, &mut out);
                linear(name("out"), &blk.out, &mut out);
                norm(name("norm2"), &blk.norm2, &mut out);
                linear(name("ff1"), &blk.ff1, &mut out);
                linear(name("ff2"), &blk.ff2, &mut out);
                if let Some(r) = &blk.relation_bias {
                    export(name("relation_bias"), r, &mut out);
                }
            }
            norm("attn.norm".into(), &t.norm, &mut out);
        }
        mlp("main", &self.main, &mut out);
        if let Some(up) = &self.up {
            mlp("up", up, &mut out);
        }
        export("log_std".into(), &self.log_std, &mut out);
        out
    }

    /// The variant.
    pub fn kind(&self) -> PolicyKind {
        self.layout.kind
    }

    /// The limb count a monolithic policy was built for (0 for a DGN).
    pub fn num_limbs(&self) -> usize {
        self.layout.num_limbs
    }

    /// Observation length per limb.
    pub fn obs_dim(&self) -> usize {
        self.layout.obs_dim
    }

    /// Message length.
    pub fn message_dim(&self) -> usize {
        self.layout.message_dim
    }

    /// Evaluates the policy on `obs` (`[rows, obs_dim]`) with the batch's graph `plan`;
    /// returns `[rows, OUT_DIM]` in row order.
    ///
    /// For `monolithic`, rows must come in contiguous groups of `num_limbs` (one environment
    /// step each) and the plan is not used.
    pub fn forward(&self, obs: Tensor<2>, plan: &DevicePlan) -> Tensor<2> {
        let device = obs.device();
        let m = self.layout.message_dim;
        let rows = plan.num_rows;
        match self.layout.kind {
            PolicyKind::Attention | PolicyKind::AttentionGraph => {
                let t = self
                    .attention
                    .as_ref()
                    .expect("an attention kind's transformer");
                let groups = plan
                    .assemblies
                    .as_ref()
                    .expect("an attention kind needs the plan of a Forest (its assemblies)");
                let heads = self.layout.attention.as_ref().expect("layout").heads;
                self.main.forward(t.forward(obs, groups, heads))
            }
            PolicyKind::Monolithic => {
                let n = self.layout.num_limbs;
                let x = obs.reshape([rows / n, n * self.layout.obs_dim]);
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

impl Transformer {
    /// The tokens of `obs` (`[rows, obs_dim]`) after the blocks and the final norm, each
    /// token attending to the tokens of its own assembly (`groups`), in row order.
    pub fn forward(&self, obs: Tensor<2>, groups: &Assemblies, heads: usize) -> Tensor<2> {
        let mut x = relu(self.embed.forward(obs));
        let [rows, w] = x.dims();
        let dh = w / heads;
        let scale = 1.0 / (dh as f32).sqrt();
        for blk in &self.blocks {
            let a = blk.norm1.forward(x.clone());
            let (q, k, v) = (
                blk.query.forward(a.clone()),
                blk.key.forward(a.clone()),
                blk.value.forward(a),
            );
            let mut outs = Vec::with_capacity(heads);
            for h in 0..heads {
                let qh = q.clone().narrow(1, h * dh, dh);
                let kh = k.clone().narrow(1, h * dh, dh);
                let vh = v.clone().narrow(1, h * dh, dh);
                let mut s = qh.matmul(kh.transpose()) * scale + groups.mask.clone();
                if let Some(rb) = &blk.relation_bias {
                    let bias = rb
                        .val()
                        .narrow(0, h, 1)
                        .reshape([RELATIONS])
                        .select(0, groups.relation.clone())
                        .reshape([rows, rows]);
                    s = s + bias;
                }
                outs.push(burn::tensor::activation::softmax(s, 1).matmul(vh));
            }
            x = x + blk.out.forward(Tensor::cat(outs, 1));
            let c = blk.norm2.forward(x.clone());
            x = x + blk.ff2.forward(relu(blk.ff1.forward(c)));
        }
        self.norm.forward(x)
    }
}

fn restore_order(outs: Vec<Option<Tensor<2>>>, plan: &DevicePlan) -> Tensor<2> {
    let all: Vec<Tensor<2>> = outs
        .into_iter()
        .map(|o| o.expect("every level evaluated"))
        .collect();
    Tensor::cat(all, 0).select(0, plan.inverse.clone())
}
