//! Methods: what the paper compares. A method is a network ([`PolicyKind`]) run on a body
//! ([`Body`]): the self-assembling limbs, or one fixed chain of them.
//!
//! [`Method::ALL`] is the one list of methods, in the column order of the paper's tables;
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
}

impl Method {
    /// Every method, in the column order of the tables.
    pub const ALL: [Method; 7] = [
        Method::Dgn,
        Method::DgnNoMsg,
        Method::DgnTopDown,
        Method::DgnBoth,
        Method::MonolithicDynamic,
        Method::MonolithicFixed,
        Method::DgnStatic,
    ];

    /// The name used in configs, model folders and tables (`monolithic-fixed`).
    pub const fn name(self) -> &'static str {
        match self {
            Method::Dgn => "dgn",
            Method::DgnNoMsg => "dgn-nomsg",
            Method::DgnTopDown => "dgn-topdown",
            Method::DgnBoth => "dgn-both",
            Method::MonolithicDynamic => "monolithic-dynamic",
            Method::MonolithicFixed => "monolithic-fixed",
            Method::DgnStatic => "dgn-static",
        }
    }

    /// The network.
    pub fn kind(self) -> PolicyKind {
        match self {
            Method::Dgn | Method::DgnStatic => PolicyKind::Dgn,
            Method::DgnNoMsg => PolicyKind::DgnNoMsg,
            Method::DgnTopDown => PolicyKind::DgnTopDown,
            Method::DgnBoth => PolicyKind::DgnBoth,
            Method::MonolithicDynamic | Method::MonolithicFixed => PolicyKind::Monolithic,
        }
    }

    /// The body.
    pub fn body(self) -> Body {
        match self {
            Method::MonolithicFixed | Method::DgnStatic => Body::FixedChain,
            _ => Body::Dynamic,
        }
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

#[cfg(test)]
mod tests {
    use super::*;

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
