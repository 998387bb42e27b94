//! What a policy network is: its kind ([`PolicyKind`]), its size and initialisation
//! ([`PolicyConfig`]), and the layout of its output rows.
//!
//! Every kind maps a batch of limb rows (observations, normalised) to one output row per
//! limb: `[torque mean x3, link logit, unlink logit, value]` ([`OUT_DIM`] = 6).

use serde::{Deserialize, Serialize};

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
    /// A transformer over the limbs of each assembly: self-attention restricted to limbs of
    /// the same assembly, no positional encoding (permutation-equivariant, as AMORPHEUS),
    /// per-limb action and value heads. A lone limb is an assembly of one.
    #[serde(rename = "attn")]
    Attention,
    /// [`PolicyKind::Attention`] with the assembly tree in the attention: a learned bias
    /// per head by the pair's relation (self, parent, child, tree distance 2..=7, farther),
    /// as SWAT and Body Transformer bring structure back.
    #[serde(rename = "attn-graph")]
    AttentionGraph,
}

impl PolicyKind {
    /// Every kind.
    pub const ALL: [PolicyKind; 7] = [
        PolicyKind::Dgn,
        PolicyKind::DgnNoMsg,
        PolicyKind::DgnTopDown,
        PolicyKind::DgnBoth,
        PolicyKind::Monolithic,
        PolicyKind::Attention,
        PolicyKind::AttentionGraph,
    ];

    /// The config name of this kind.
    pub fn name(self) -> &'static str {
        match self {
            PolicyKind::Dgn => "dgn",
            PolicyKind::DgnNoMsg => "dgn-nomsg",
            PolicyKind::DgnTopDown => "dgn-topdown",
            PolicyKind::DgnBoth => "dgn-both",
            PolicyKind::Monolithic => "monolithic",
            PolicyKind::Attention => "attn",
            PolicyKind::AttentionGraph => "attn-graph",
        }
    }

    /// Whether this kind is a transformer over each assembly's limbs (`attn`, `attn-graph`).
    pub fn is_attention(self) -> bool {
        matches!(self, PolicyKind::Attention | PolicyKind::AttentionGraph)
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
    /// Width of the hidden layers (of an attention kind: the width of every limb's token).
    /// Default 64.
    pub hidden: usize,
    /// Fully connected layers (the paper: 4; at least 2); of an attention kind, transformer
    /// blocks (at least 1). Default 4.
    pub layers: usize,
    /// Attention heads of an attention kind (`hidden` divides into them; ignored by the
    /// others). Default 2.
    #[serde(skip_serializing_if = "is_default_heads")]
    pub heads: usize,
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
            heads: 2,
            message_dim: 32,
            init_log_std: -0.5,
            init_link_logit: 0.0,
            init_unlink_logit: -3.0,
        }
    }
}

fn is_default_heads(h: &usize) -> bool {
    *h == PolicyConfig::default().heads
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
        if !(1..=16).contains(&self.layers) {
            return bad(
                "policy.layers",
                self.layers.to_string(),
                "1..=16 (at least 2 for a fully connected network)",
            );
        }
        if !(1..=16).contains(&self.heads) || !self.hidden.is_multiple_of(self.heads) {
            return bad(
                "policy.heads",
                self.heads.to_string(),
                &format!("1..=16, dividing policy.hidden ({})", self.hidden),
            );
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
