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
use limbs_policy::fused::{Layout, NetLayout};
use limbs_policy::{FlatPolicy, PolicyConfig, PolicyError, PolicyKind};

use crate::plan::DevicePlan;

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
        let mut next_id = 0u64;
        let mut param = |range: std::ops::Range<usize>, shape: Vec<usize>| {
            next_id += 1;
            let data = TensorData::new(flat.values[range].to_vec(), shape);
            (data, burn::module::ParamId::from(next_id))
        };
        let mut mlp = |net: &NetLayout| Mlp {
            layers: net
                .layers
                .iter()
                .map(|s| {
                    let (w, wid) = param(
                        s.weight..s.weight + s.fan_in * s.fan_out,
                        vec![s.fan_in, s.fan_out],
                    );
                    let (b, bid) = param(s.bias..s.bias + s.fan_out, vec![s.fan_out]);
                    let mut weight = Param::from_tensor(Tensor::<2>::from_data(w, device));
                    weight.id = wid;
                    let mut bias = Param::from_tensor(Tensor::<1>::from_data(b, device));
                    bias.id = bid;
                    Linear {
                        weight,
                        bias: Some(bias),
                    }
                })
                .collect(),
        };
        let up = l.up.as_ref().map(&mut mlp);
        let main = mlp(&l.main);
        let (ls, id) = param(l.log_std..l.log_std + 3, vec![3]);
        let mut log_std = Param::from_tensor(Tensor::<1>::from_data(ls, device));
        log_std.id = id;
        Self {
            main,
            up,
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

fn restore_order(outs: Vec<Option<Tensor<2>>>, plan: &DevicePlan) -> Tensor<2> {
    let all: Vec<Tensor<2>> = outs
        .into_iter()
        .map(|o| o.expect("every level evaluated"))
        .collect();
    Tensor::cat(all, 0).select(0, plan.inverse.clone())
}
