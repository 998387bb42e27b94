//! The parameters of a policy as one flat `f32` vector, where each tensor lies in it, and
//! how a fresh policy is initialised.
//!
//! The order is the checkpoint's: `main.layers.{k}.weight` (`[in, out]`, row-major),
//! `main.layers.{k}.bias`, then `up.layers.*` for `dgn-both`, then `log_std` (`[3]`).
//! Gradients and optimiser state use the same layout.

use std::ops::Range;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::checkpoint::NamedTensor;
use crate::config::OUT_DIM;
use crate::{PolicyConfig, PolicyError, PolicyKind};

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

/// A layer normalisation's parameters: `y = (x − μ)/σ · gain + bias` over a row's columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NormSpan {
    /// Offset of the gains (`width`).
    pub gain: usize,
    /// Offset of the biases (`width`).
    pub bias: usize,
}

/// One pre-norm transformer block over the tokens of an assembly:
/// `x += out(attend(norm1(x)))`, then `x += ff2(relu(ff1(norm2(x))))`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AttentionBlock {
    /// The norm before the attention.
    pub norm1: NormSpan,
    /// Query, key and value projections (`width × width`).
    pub query: LayerSpan,
    /// Keys.
    pub key: LayerSpan,
    /// Values.
    pub value: LayerSpan,
    /// The heads' concatenation back to the token (`width × width`).
    pub out: LayerSpan,
    /// The norm before the feed-forward layers.
    pub norm2: NormSpan,
    /// Feed-forward, `width × width` then ReLU.
    pub ff1: LayerSpan,
    /// Feed-forward back to the token, `width × width`.
    pub ff2: LayerSpan,
    /// `attn-graph`: the offset of the `heads × RELATIONS` learned attention biases by the
    /// pair's relation in the assembly tree.
    pub relation_bias: Option<usize>,
}

/// The tensors of an attention kind before its output head (the head is [`Layout::main`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AttentionLayout {
    /// Token width.
    pub width: usize,
    /// Heads (`width / heads` columns each).
    pub heads: usize,
    /// A limb's observation to its token (`obs_dim × width`, then ReLU).
    pub embed: LayerSpan,
    /// The blocks, in order.
    pub blocks: Vec<AttentionBlock>,
    /// The norm after the last block, before the head.
    pub norm: NormSpan,
}

/// Relations a pair of limbs of one assembly may have for `attn-graph`'s bias: the same
/// limb, the key its query's parent, the key its query's child, tree distance 2..=7, and
/// farther.
pub const RELATIONS: usize = 9;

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
    /// The transformer of an attention kind (its head is `main`).
    pub attention: Option<AttentionLayout>,
    /// Offset of the 3 torque log-stds.
    pub log_std: usize,
    /// Every tensor by checkpoint name, in order, with its range and shape.
    pub tensors: Vec<(String, Range<usize>, Vec<usize>)>,
    /// Total number of parameters.
    pub len: usize,
}

/// The tensors of a layout as they are laid out, one after the other.
#[derive(Default)]
struct Tensors {
    tensors: Vec<(String, Range<usize>, Vec<usize>)>,
    len: usize,
}

impl Tensors {
    /// Appends a tensor; returns its offset.
    fn push(&mut self, name: String, shape: Vec<usize>) -> usize {
        let start = self.len;
        self.len += shape.iter().product::<usize>();
        self.tensors.push((name, start..self.len, shape));
        start
    }

    /// Appends `{name}.weight` (`fan_in × fan_out`) and `{name}.bias`.
    fn layer(&mut self, name: &str, fan_in: usize, fan_out: usize) -> LayerSpan {
        LayerSpan {
            weight: self.push(format!("{name}.weight"), vec![fan_in, fan_out]),
            bias: self.push(format!("{name}.bias"), vec![fan_out]),
            fan_in,
            fan_out,
        }
    }

    /// Appends `{name}.gain` and `{name}.bias` (`width` each).
    fn norm(&mut self, name: &str, width: usize) -> NormSpan {
        NormSpan {
            gain: self.push(format!("{name}.gain"), vec![width]),
            bias: self.push(format!("{name}.bias"), vec![width]),
        }
    }
}

impl Layout {
    /// The layout of a `kind` network of size `cfg` for limbs with `obs_dim` observations;
    /// `num_limbs` is the fixed limb count of a monolithic policy (ignored by the DGN kinds).
    pub fn new(
        kind: PolicyKind,
        cfg: &PolicyConfig,
        obs_dim: usize,
        num_limbs: usize,
    ) -> Result<Self, PolicyError> {
        cfg.validate()?;
        if !kind.is_attention() && cfg.layers < 2 {
            return Err(PolicyError::InvalidConfig {
                field: "policy.layers".into(),
                value: cfg.layers.to_string(),
                expected: format!("2..=16 for a fully connected network ({})", kind.name()),
            });
        }
        let unit = super::network::unit(kind);
        // A kind that acts for a fixed limb count (monolithic).
        let per_step = unit.fixed_limbs();
        if per_step && num_limbs == 0 {
            return Err(PolicyError::InvalidConfig {
                field: "num_limbs".into(),
                value: "0".into(),
                expected: "at least 1 for a monolithic policy".into(),
            });
        }
        let m = cfg.message_dim;
        let (main, up) = unit.widths(cfg, obs_dim, num_limbs);
        let mut at = Tensors::default();
        let attention = kind.is_attention().then(|| {
            let width = cfg.hidden;
            let embed = at.layer("attn.embed", obs_dim, width);
            let blocks = (0..cfg.layers)
                .map(|b| {
                    let name = |part: &str| format!("attn.blocks.{b}.{part}");
                    AttentionBlock {
                        norm1: at.norm(&name("norm1"), width),
                        query: at.layer(&name("query"), width, width),
                        key: at.layer(&name("key"), width, width),
                        value: at.layer(&name("value"), width, width),
                        out: at.layer(&name("out"), width, width),
                        norm2: at.norm(&name("norm2"), width),
                        ff1: at.layer(&name("ff1"), width, width),
                        ff2: at.layer(&name("ff2"), width, width),
                        relation_bias: (kind == PolicyKind::AttentionGraph)
                            .then(|| at.push(name("relation_bias"), vec![cfg.heads, RELATIONS])),
                    }
                })
                .collect();
            AttentionLayout {
                width,
                heads: cfg.heads,
                embed,
                blocks,
                norm: at.norm("attn.norm", width),
            }
        });
        let mut net = |prefix: &str, dims: &[usize]| NetLayout {
            layers: dims
                .windows(2)
                .enumerate()
                .map(|(k, w)| at.layer(&format!("{prefix}.layers.{k}"), w[0], w[1]))
                .collect(),
        };
        let main = net("main", &main);
        let up = up.map(|dims| net("up", &dims));
        let log_std = at.push("log_std".into(), vec![3]);
        let Tensors { tensors, len } = at;
        Ok(Self {
            kind,
            obs_dim,
            message_dim: m,
            num_limbs: if per_step { num_limbs } else { 0 },
            main,
            up,
            attention,
            log_std,
            tensors,
            len,
        })
    }

    /// The architecture, as a [`PolicyConfig`] (initialisation fields at their defaults).
    pub fn config(&self) -> PolicyConfig {
        if let Some(a) = &self.attention {
            return PolicyConfig {
                hidden: a.width,
                layers: a.blocks.len(),
                heads: a.heads,
                message_dim: self.message_dim,
                ..PolicyConfig::default()
            };
        }
        PolicyConfig {
            hidden: self.main.layers[0].fan_out,
            layers: self.main.layers.len(),
            message_dim: self.message_dim,
            ..PolicyConfig::default()
        }
    }
}

/// A policy's parameters, flat, with their layout.
#[derive(Debug, Clone, PartialEq)]
pub struct FlatPolicy {
    /// Where each tensor lies.
    pub layout: Layout,
    /// The values.
    pub values: Vec<f32>,
}

/// Draws one fully connected layer's initial values into `values`: PyTorch's default
/// `nn.Linear` initialisation, U(±1/√fan_in), weights (row-major `[in, out]`) then biases,
/// times `gain(column)`; `bias` (when given) then replaces the drawn biases.
fn init_layer(
    rng: &mut ChaCha8Rng,
    span: &LayerSpan,
    gain: &dyn Fn(usize) -> f32,
    bias: Option<&[f32]>,
    values: &mut [f32],
) {
    let k = 1.0 / (span.fan_in as f32).sqrt();
    let w = &mut values[span.weight..span.weight + span.fan_in * span.fan_out];
    for (i, v) in w.iter_mut().enumerate() {
        *v = rng.random_range(-k..k) * gain(i % span.fan_out);
    }
    let b = &mut values[span.bias..span.bias + span.fan_out];
    for (c, v) in b.iter_mut().enumerate() {
        *v = rng.random_range(-k..k) * gain(c);
    }
    if let Some(fixed) = bias {
        for (dst, src) in b.iter_mut().zip(fixed) {
            *dst = *src;
        }
    }
}

/// Draws an MLP's initial values: the last layer's first `head_cols` columns (actions and
/// values) start 10x smaller, so that the initial policy is near its biases (`out_bias`);
/// message columns keep gain 1.
fn init_net(
    rng: &mut ChaCha8Rng,
    net: &NetLayout,
    head_cols: usize,
    out_bias: Option<&[f32]>,
    values: &mut [f32],
) {
    let last = net.layers.len() - 1;
    let head = move |c: usize| if c < head_cols { 0.1 } else { 1.0 };
    let one = |_: usize| 1.0;
    for (k, span) in net.layers.iter().enumerate() {
        if k == last {
            init_layer(rng, span, &head, out_bias, values);
        } else {
            init_layer(rng, span, &one, None, values);
        }
    }
}

/// Draws a transformer's initial values in layout order: every linear layer as
/// [`init_layer`] does (gain 1), every norm at gain 1 and bias 0, `attn-graph`'s relation
/// biases at 0 (plain attention at the start).
fn init_attention(rng: &mut ChaCha8Rng, a: &AttentionLayout, values: &mut [f32]) {
    let one = |_: usize| 1.0;
    let norm = |n: &NormSpan, values: &mut [f32]| {
        values[n.gain..n.gain + a.width].fill(1.0);
        values[n.bias..n.bias + a.width].fill(0.0);
    };
    init_layer(rng, &a.embed, &one, None, values);
    for b in &a.blocks {
        norm(&b.norm1, values);
        for l in [&b.query, &b.key, &b.value, &b.out] {
            init_layer(rng, l, &one, None, values);
        }
        norm(&b.norm2, values);
        for l in [&b.ff1, &b.ff2] {
            init_layer(rng, l, &one, None, values);
        }
        if let Some(r) = b.relation_bias {
            values[r..r + a.heads * RELATIONS].fill(0.0);
        }
    }
    norm(&a.norm, values);
}

impl FlatPolicy {
    /// A freshly initialised `kind` network of size `cfg` for limbs with `obs_dim`
    /// observations (`num_limbs`: the limb count of a monolithic policy), its random draws
    /// from `ChaCha8Rng::seed_from_u64(seed)`: the message network of `dgn-both` first,
    /// then the action network, layer by layer (weights, then biases). The output biases
    /// start at the config's link and unlink logits, the torque log-stds at
    /// `cfg.init_log_std`.
    pub fn new(
        kind: PolicyKind,
        cfg: &PolicyConfig,
        obs_dim: usize,
        num_limbs: usize,
        seed: u64,
    ) -> Result<Self, PolicyError> {
        let layout = Layout::new(kind, cfg, obs_dim, num_limbs)?;
        let mut values = vec![0.0f32; layout.len];
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        // The action network's output: one row per limb it acts for (a DGN's one limb, a
        // monolithic policy's `num_limbs`), then message columns (zero biases).
        let rows = layout.num_limbs.max(1);
        let head_cols = OUT_DIM * rows;
        let mut bias = Vec::with_capacity(layout.main.output());
        for _ in 0..rows {
            bias.extend([
                0.0,
                0.0,
                0.0,
                cfg.init_link_logit,
                cfg.init_unlink_logit,
                0.0,
            ]);
        }
        bias.resize(layout.main.output(), 0.0);
        if let Some(up) = &layout.up {
            init_net(&mut rng, up, 0, None, &mut values);
        }
        if let Some(a) = &layout.attention {
            init_attention(&mut rng, a, &mut values);
        }
        init_net(&mut rng, &layout.main, head_cols, Some(&bias), &mut values);
        values[layout.log_std..layout.log_std + 3].fill(cfg.init_log_std);
        Ok(Self { layout, values })
    }

    /// A `kind` network of size `cfg` (for `obs_dim` observations, `num_limbs` limbs of a
    /// monolithic policy) holding `tensors` (a checkpoint's, by name). Every tensor of the
    /// layout must be there with its shape and finite values; the error names the tensor.
    pub fn from_named(
        kind: PolicyKind,
        cfg: &PolicyConfig,
        obs_dim: usize,
        num_limbs: usize,
        tensors: &[NamedTensor],
    ) -> Result<Self, PolicyError> {
        let layout = Layout::new(kind, cfg, obs_dim, num_limbs)?;
        let mut values = vec![0.0f32; layout.len];
        for (name, range, shape) in &layout.tensors {
            let t = tensors
                .iter()
                .find(|t| &t.name == name)
                .ok_or_else(|| PolicyError::Checkpoint(format!("missing tensor `{name}`")))?;
            if &t.shape != shape || t.data.len() != range.len() {
                return Err(PolicyError::Checkpoint(format!(
                    "`{name}` has shape {:?}, the policy needs {shape:?}",
                    t.shape
                )));
            }
            if let Some(v) = t.data.iter().find(|v| !v.is_finite()) {
                return Err(PolicyError::Checkpoint(format!(
                    "`{name}` holds {v}: the weights are not finite (a diverged run)"
                )));
            }
            values[range.clone()].copy_from_slice(&t.data);
        }
        Ok(Self { layout, values })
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

    /// The name of the first tensor holding a NaN or an infinity, if any.
    pub fn first_non_finite(&self) -> Option<&str> {
        self.layout
            .tensors
            .iter()
            .find(|(_, r, _)| self.values[r.clone()].iter().any(|v| !v.is_finite()))
            .map(|(n, _, _)| n.as_str())
    }
}
