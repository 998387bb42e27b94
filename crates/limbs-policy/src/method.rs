//! Methods: what the paper compares. A method is a network ([`PolicyKind`]) run on a body
//! ([`Body`]): the self-assembling limbs, or one fixed chain of them.
//!
//! [`METHODS`] is the one table of methods (name, network, body, figure colour), in the
//! column order of the paper's tables ([`Method::ALL`]);
//! configs, model folders (`<task>/<method>/seed<k>/`), the evaluation suite and the plots
//! all name methods by [`Method::name`].

use std::fmt;
use std::str::FromStr;

use limbs_sim::{EnvConfig, Morphology};
use serde::{Deserialize, Serialize};

use crate::{PolicyError, PolicyKind};

/// The body a method's limbs have.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Body {
    /// Limbs start apart and link and unlink as they choose (the paper's self-assembly).
    Dynamic,
    /// Limbs start as one straight chain and never relink (the paper's fixed baselines).
    FixedChain,
}

impl Body {
    /// The arena's morphology for this body.
    pub fn morphology(self) -> Morphology {
        match self {
            Body::Dynamic => Morphology::Dynamic,
            Body::FixedChain => Morphology::Chain,
        }
    }
}

/// A method of the paper: a network kind on a body.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum Method {
    /// The paper's method: DGN with bottom-up messages on self-assembling limbs.
    Dgn,
    /// DGN without messages (Algorithm 3), self-assembling.
    DgnNoMsg,
    /// DGN with top-down messages, self-assembling.
    DgnTopDown,
    /// DGN with messages both ways, self-assembling.
    DgnBoth,
    /// Monolithic policy on self-assembling limbs ("monolithic policy, dynamic graph").
    MonolithicDynamic,
    /// Monolithic policy on a fixed chain ("monolithic policy, static graph").
    MonolithicFixed,
    /// DGN on a fixed chain (the appendix's "modular policy, static morphology").
    DgnStatic,
    /// A transformer over each assembly's limbs (no positional encoding), self-assembling.
    Attention,
    /// The transformer with the assembly tree as attention biases, self-assembling.
    AttentionGraph,
}

impl Method {
    /// Every method, in the column order of the tables.
    pub const ALL: [Method; 9] = [
        Method::Dgn,
        Method::DgnNoMsg,
        Method::DgnTopDown,
        Method::DgnBoth,
        Method::MonolithicDynamic,
        Method::MonolithicFixed,
        Method::DgnStatic,
        Method::Attention,
        Method::AttentionGraph,
    ];

    /// This method's row of [`METHODS`].
    pub const fn spec(self) -> &'static MethodSpec {
        &METHODS[self as usize]
    }

    /// The name used in configs, model folders and tables (`monolithic-fixed`).
    pub const fn name(self) -> &'static str {
        self.spec().name
    }

    /// The network.
    pub const fn kind(self) -> PolicyKind {
        self.spec().kind
    }

    /// The body.
    pub const fn body(self) -> Body {
        self.spec().body
    }

    /// The method of a network on a body, if the paper has one (the message variants
    /// exist only on self-assembling limbs).
    pub fn from_parts(kind: PolicyKind, body: Body) -> Option<Self> {
        Self::ALL
            .iter()
            .copied()
            .find(|m| m.kind() == kind && m.body() == body)
    }

    /// Whether one shared per-limb network acts (every DGN variant): such a policy runs on
    /// any limb count, a monolithic one only on the count it was trained on.
    pub fn is_modular(self) -> bool {
        self.kind() != PolicyKind::Monolithic
    }

    /// Gives `cfg` this method's body (its morphology); other settings are untouched.
    pub fn apply_body(self, cfg: &mut EnvConfig) {
        cfg.episode.morphology = self.body().morphology();
    }

    /// The method a config written before methods existed describes: its network kind and
    /// whether its scenario overrides held `episode.morphology=chain`.
    pub fn from_legacy(kind: PolicyKind, chain: bool) -> Result<Self, PolicyError> {
        let body = if chain {
            Body::FixedChain
        } else {
            Body::Dynamic
        };
        Self::from_parts(kind, body).ok_or_else(|| PolicyError::InvalidConfig {
            field: "policy.kind".into(),
            value: kind.name().into(),
            expected: "a network that has a method on a fixed chain (dgn or monolithic); set `method` instead".into(),
        })
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Method {
    type Err = PolicyError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .iter()
            .copied()
            .find(|m| m.name() == s)
            .ok_or_else(|| PolicyError::InvalidConfig {
                field: "method".into(),
                value: format!("{s:?}"),
                expected: format!("one of {}", Self::ALL.map(|m| m.name()).join(", ")),
            })
    }
}

impl TryFrom<String> for Method {
    type Error = PolicyError;

    fn try_from(s: String) -> Result<Self, Self::Error> {
        s.parse()
    }
}

impl From<Method> for String {
    fn from(m: Method) -> String {
        m.name().to_string()
    }
}

/// A method in one row: everything that differs between methods, so that a new method is
/// a variant of [`Method`] and a row of [`METHODS`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MethodSpec {
    /// The method.
    pub method: Method,
    /// The name in configs, model folders and tables.
    pub name: &'static str,
    /// The network.
    pub kind: PolicyKind,
    /// The body its limbs have.
    pub body: Body,
    /// Its colour in every figure (sRGB, 0–255).
    pub colour: [u8; 3],
    /// What it is, in the paper's words where it has them.
    pub summary: &'static str,
}

/// Every method, in the column order of the tables (the order of [`Method`]'s variants).
pub static METHODS: [MethodSpec; 9] = [
    MethodSpec {
        method: Method::Dgn,
        name: "dgn",
        kind: PolicyKind::Dgn,
        body: Body::Dynamic,
        colour: [214, 39, 40],
        summary: "the paper's Dynamic Graph Network: bottom-up messages, self-assembling limbs",
    },
    MethodSpec {
        method: Method::DgnNoMsg,
        name: "dgn-nomsg",
        kind: PolicyKind::DgnNoMsg,
        body: Body::Dynamic,
        colour: [255, 127, 14],
        summary: "DGN without messages (the paper's Algorithm 3), self-assembling",
    },
    MethodSpec {
        method: Method::DgnTopDown,
        name: "dgn-topdown",
        kind: PolicyKind::DgnTopDown,
        body: Body::Dynamic,
        colour: [140, 86, 75],
        summary: "DGN with top-down messages, self-assembling",
    },
    MethodSpec {
        method: Method::DgnBoth,
        name: "dgn-both",
        kind: PolicyKind::DgnBoth,
        body: Body::Dynamic,
        colour: [227, 119, 194],
        summary: "DGN with messages both ways, self-assembling",
    },
    MethodSpec {
        method: Method::MonolithicDynamic,
        name: "monolithic-dynamic",
        kind: PolicyKind::Monolithic,
        body: Body::Dynamic,
        colour: [31, 119, 180],
        summary: "monolithic policy, dynamic graph",
    },
    MethodSpec {
        method: Method::MonolithicFixed,
        name: "monolithic-fixed",
        kind: PolicyKind::Monolithic,
        body: Body::FixedChain,
        colour: [44, 160, 44],
        summary: "monolithic policy, fixed graph (a straight chain of the limbs)",
    },
    MethodSpec {
        method: Method::DgnStatic,
        name: "dgn-static",
        kind: PolicyKind::Dgn,
        body: Body::FixedChain,
        colour: [148, 103, 189],
        summary: "modular DGN policy on the static morphology (a straight chain of the limbs)",
    },
    MethodSpec {
        method: Method::Attention,
        name: "attn",
        kind: PolicyKind::Attention,
        body: Body::Dynamic,
        colour: [23, 190, 207],
        summary: "a transformer over the limbs of each assembly, no positional encoding (as AMORPHEUS), self-assembling",
    },
    MethodSpec {
        method: Method::AttentionGraph,
        name: "attn-graph",
        kind: PolicyKind::AttentionGraph,
        body: Body::Dynamic,
        colour: [188, 189, 34],
        summary: "the transformer with learned attention biases by relation in the assembly tree (as SWAT, Body Transformer), self-assembling",
    },
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_has_one_row_per_method_in_order() {
        assert_eq!(METHODS.len(), Method::ALL.len());
        for (k, (row, m)) in METHODS.iter().zip(Method::ALL).enumerate() {
            assert_eq!((row.method, m as usize), (m, k));
        }
    }

    #[test]
    fn names_round_trip_and_unknown_names_list_the_valid_ones() {
        for m in Method::ALL {
            assert_eq!(m.name().parse::<Method>().unwrap(), m);
            assert_eq!(Method::from_parts(m.kind(), m.body()), Some(m));
        }
        let e = "monolithic".parse::<Method>().unwrap_err().to_string();
        assert!(
            e.contains("`method`") && e.contains("monolithic-fixed"),
            "{e}"
        );
    }

    #[test]
    fn legacy_configs_map_to_their_method() {
        let legacy = |kind, chain| Method::from_legacy(kind, chain).unwrap();
        assert_eq!(
            legacy(PolicyKind::Monolithic, true),
            Method::MonolithicFixed
        );
        assert_eq!(
            legacy(PolicyKind::Monolithic, false),
            Method::MonolithicDynamic
        );
        assert_eq!(legacy(PolicyKind::Dgn, true), Method::DgnStatic);
        assert_eq!(legacy(PolicyKind::Dgn, false), Method::Dgn);
        assert_eq!(legacy(PolicyKind::DgnNoMsg, false), Method::DgnNoMsg);
        let e = Method::from_legacy(PolicyKind::DgnBoth, true)
            .unwrap_err()
            .to_string();
        assert!(e.contains("policy.kind"), "{e}");
    }

    #[test]
    fn the_body_sets_the_morphology() {
        let mut cfg = EnvConfig::default();
        Method::DgnStatic.apply_body(&mut cfg);
        assert_eq!(cfg.episode.morphology, Morphology::Chain);
        Method::Dgn.apply_body(&mut cfg);
        assert_eq!(cfg.episode.morphology, Morphology::Dynamic);
    }
}
