//! The parameters of a policy as one flat `f32` vector, and where each tensor lies in it.
//!
//! The order is the checkpoint's ([`crate::checkpoint::export_policy`]): `main.layers.{k}.weight`
//! (`[in, out]`, row-major), `main.layers.{k}.bias`, then `up.layers.*` for `dgn-both`, then
//! `log_std`. Gradients and optimiser state use the same layout.

use std::ops::Range;

use crate::checkpoint::{export_policy, import_policy, NamedTensor};
use crate::{Policy, PolicyConfig, PolicyError, PolicyKind};
use burn::prelude::Device;

/// One fully connected layer: `y = x · W + b` with `W` `fan_in × fan_out`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LayerSpan {
    /// Offset of `W` (row-major, `fan_in × fan_out`).
    pub weight: usize,
    /// Offset of `b` (`fan_out`).
    pub bias: usize,
    /// Inputs.
    pub fan_in: usize,
    /// Outputs.
    pub fan_out: usize,
}

/// The layers of one MLP, input first (ReLU between them, none after the last).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NetLayout {
    /// The layers.
    pub layers: Vec<LayerSpan>,
}

impl NetLayout {
    /// Width of the network's output.
    pub fn output(&self) -> usize {
        self.layers.last().map_or(0, |l| l.fan_out)
    }
}

/// Where every tensor of a policy lies in its flat parameter vector.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// The network kind.
    pub kind: PolicyKind,
    /// Observation length per limb.
    pub obs_dim: usize,
    /// Message length.
    pub message_dim: usize,
    /// Limb count of a monolithic policy (0 for a DGN).
    pub num_limbs: usize,
    /// The action network.
    pub main: NetLayout,
    /// The bottom-up message network of `dgn-both`.
    pub up: Option<NetLayout>,
    /// Offset of the 3 torque log-stds.
    pub log_std: usize,
    /// Every tensor by checkpoint name, in order, with its range and shape.
    pub tensors: Vec<(String, Range<usize>, Vec<usize>)>,
    /// Total number of parameters.
    pub len: usize,
}

impl Layout {
    /// The architecture, as a [`PolicyConfig`] (initialisation fields at their defaults).
    pub fn config(&self) -> PolicyConfig {
        PolicyConfig {
            hidden: self.main.layers[0].fan_out,
            layers: self.main.layers.len(),
            message_dim: self.message_dim,
            ..PolicyConfig::default()
        }
    }
}

fn net_layout(prefix: &str, tensors: &[NamedTensor], offsets: &[usize]) -> Option<NetLayout> {
    let mut layers = Vec::new();
    for k in 0.. {
        let w = format!("{prefix}.layers.{k}.weight");
        let Some(iw) = tensors.iter().position(|t| t.name == w) else {
            break;
        };
        let b = format!("{prefix}.layers.{k}.bias");
        let ib = tensors.iter().position(|t| t.name == b)?;
        let shape = &tensors[iw].shape;
        layers.push(LayerSpan {
            weight: offsets[iw],
            bias: offsets[ib],
            fan_in: shape[0],
            fan_out: shape[1],
        });
    }
    (!layers.is_empty()).then_some(NetLayout { layers })
}

/// A policy's parameters, flat, with their layout.
#[derive(Debug, Clone, PartialEq)]
pub struct FlatPolicy {
    /// Where each tensor lies.
    pub layout: Layout,
    /// The values.
    pub values: Vec<f32>,
}

impl FlatPolicy {
    /// The parameters of `policy`.
    pub fn from_policy(policy: &Policy) -> Self {
        let tensors = export_policy(policy);
        let mut offsets = Vec::with_capacity(tensors.len());
        let mut values = Vec::new();
        let mut spans = Vec::new();
        for t in &tensors {
            offsets.push(values.len());
            spans.push((
                t.name.clone(),
                values.len()..values.len() + t.data.len(),
                t.shape.clone(),
            ));
            values.extend_from_slice(&t.data);
        }
        let main = net_layout("main", &tensors, &offsets).expect("a policy has a main network");
        let up = net_layout("up", &tensors, &offsets);
        let log_std = offsets[tensors
            .iter()
            .position(|t| t.name == "log_std")
            .expect("a policy has log_std")];
        let layout = Layout {
            kind: policy.kind(),
            obs_dim: policy.obs_dim(),
            message_dim: policy.message_dim(),
            num_limbs: policy.num_limbs(),
            main,
            up,
            log_std,
            tensors: spans,
            len: values.len(),
        };
        Self { layout, values }
    }

    /// The torque log-stds.
    pub fn log_std(&self) -> [f32; 3] {
        let s = self.layout.log_std;
        [self.values[s], self.values[s + 1], self.values[s + 2]]
    }

    /// The parameters as named tensors (the checkpoint's names and shapes).
    pub fn named(&self) -> Vec<NamedTensor> {
        self.layout
            .tensors
            .iter()
            .map(|(name, range, shape)| NamedTensor {
                name: name.clone(),
                shape: shape.clone(),
                data: self.values[range.clone()].to_vec(),
            })
            .collect()
    }

    /// A burn [`Policy`] holding these parameters (for checkpoints and the reference path).
    pub fn to_policy(&self, device: &Device) -> Result<Policy, PolicyError> {
        let l = &self.layout;
        let mut policy = Policy::new(
            l.kind,
            &l.config(),
            l.obs_dim,
            l.num_limbs.max(1),
            0,
            device,
        )?;
        import_policy(&mut policy, &self.named(), device)?;
        Ok(policy)
    }

    /// The name of the first tensor holding a NaN or an infinity, if any.
    pub fn first_non_finite(&self) -> Option<&str> {
        self.layout
            .tensors
            .iter()
            .find(|(_, r, _)| self.values[r.clone()].iter().any(|v| !v.is_finite()))
            .map(|(n, _, _)| n.as_str())
    }
}
