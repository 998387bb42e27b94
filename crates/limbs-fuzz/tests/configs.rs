//! Fuzzes the TOML parsers: scenarios (`EnvConfig`), training configs (`TrainConfig`) and
//! `KEY=VALUE` overrides (`--set`). An accepted scenario is built into an arena and
//! stepped; an accepted training config builds its arena config and its policy, and every
//! value a run uses later (its evaluations, its threads) has passed its range check; an
//! accepted override changes its own key and nothing else.

use std::path::Path;
use std::sync::OnceLock;

use limbs_fuzz::{apply_text, fuzz, text_edits, Outcome, EXTREMES};
use limbs_sim::{Env, EnvConfig, LimbAction};
use limbs_train::run_folder::toml_leaves;
use limbs_train::TrainConfig;
use proptest::prelude::*;

fn root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

/// Every `.toml` under `dir` (recursively).
fn tomls(dir: &Path, out: &mut Vec<String>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            tomls(&p, out);
        } else if p.extension().is_some_and(|e| e == "toml") {
            out.push(std::fs::read_to_string(&p).unwrap());
        }
    }
}

/// The shipped scenario files and their resolved forms (every field written out).
fn scenarios() -> &'static [String] {
    static S: OnceLock<Vec<String>> = OnceLock::new();
    S.get_or_init(|| {
        let mut out = Vec::new();
        tomls(&root().join("scenarios"), &mut out);
        for name in limbs_sim::scenario::names() {
            out.push(limbs_sim::scenario::load(name).unwrap().to_toml_string());
        }
        out
    })
}

/// The shipped training configs and their resolved forms.
fn train_configs() -> &'static [String] {
    static S: OnceLock<Vec<String>> = OnceLock::new();
    S.get_or_init(|| {
        let mut out = Vec::new();
        tomls(&root().join("configs"), &mut out);
        let resolved: Vec<String> = out
            .iter()
            .map(|t| {
                TrainConfig::from_toml_str(t, "seed")
                    .unwrap()
                    .to_toml_string()
            })
            .collect();
        out.extend(resolved);
        out
    })
}

/// Every dotted key of a resolved scenario.
fn scenario_keys() -> &'static [String] {
    static S: OnceLock<Vec<String>> = OnceLock::new();
    S.get_or_init(|| {
        let mut out = Vec::new();
        for name in [
            "standup",
            "locomotion-valley",
            "locomotion-gaps",
            "standup-winds",
            "standup-water-more",
            "locomotion-stairs",
            "locomotion-bimodal",
        ] {
            let cfg = limbs_sim::scenario::load(name).unwrap();
            out.extend(
                toml_leaves(&toml::Value::try_from(&cfg).unwrap())
                    .into_iter()
                    .map(|(k, _)| k),
            );
        }
        out.extend(
            [
                "terrain.generator.max_height",
                "nope",
                "limb",
                "limb.length.x",
            ]
            .map(String::from),
        );
        out.sort();
        out.dedup();
        out
    })
}

/// What runs on an accepted scenario: the arena, a few steps of full torque with linking.
/// Arenas are kept small (at most 4,096 tiles and 24 limbs) so that 10^5 inputs run in
/// minutes; the limits themselves are enforced by validation.
fn exercise(cfg: EnvConfig, seed: u64) {
    let t = &cfg.terrain;
    if t.tiles_x * t.tiles_y > 4096 || cfg.episode.num_limbs > 24 {
        return;
    }
    let Ok(mut env) = Env::new(cfg, seed) else {
        return;
    };
    let n = env.num_limbs();
    for step in 0..4 {
        let actions: Vec<LimbAction> = (0..n)
            .map(|i| LimbAction {
                torque: [1.0, -1.0, if (i + step) % 2 == 0 { 1.0 } else { -1.0 }],
                link: true,
                unlink: step == 3,
            })
            .collect();
        if env.step(&actions).is_err() {
            return;
        }
    }
}

#[test]
fn scenario_files_never_panic() {
    let strategy = (any::<u16>(), text_edits(), any::<u64>());
    fuzz("scenario files", strategy, |(pick, edits, seed)| {
        let seeds = scenarios();
        let bytes = apply_text(seeds[pick as usize % seeds.len()].as_bytes(), &edits);
        // Files are read as UTF-8 (`read_to_string`): other bytes are an I/O error first.
        let Ok(text) = String::from_utf8(bytes) else {
            return Outcome::Rejected;
        };
        match EnvConfig::from_toml_str(&text, "fuzz.toml") {
            Ok(cfg) => {
                exercise(cfg, seed);
                Outcome::Accepted
            }
            Err(_) => Outcome::Rejected,
        }
    });
}

#[test]
fn scenario_overrides_never_panic() {
    let strategy = (
        prop::collection::vec((any::<u16>(), 0..EXTREMES.len()), 1..=3),
        any::<u64>(),
    );
    fuzz("scenario overrides", strategy, |(keys, seed)| {
        let all = scenario_keys();
        let overrides: Vec<String> = keys
            .iter()
            .map(|&(k, v)| format!("{}={}", all[k as usize % all.len()], EXTREMES[v]))
            .collect();
        match limbs_sim::scenario::load("standup")
            .unwrap()
            .with_overrides(&overrides)
        {
            Ok(cfg) => {
                exercise(cfg, seed);
                Outcome::Accepted
            }
            Err(_) => Outcome::Rejected,
        }
    });
}

#[test]
fn training_configs_never_panic() {
    fuzz(
        "training configs",
        (any::<u16>(), text_edits()),
        |(pick, edits)| {
            let seeds = train_configs();
            let bytes = apply_text(seeds[pick as usize % seeds.len()].as_bytes(), &edits);
            let Ok(text) = String::from_utf8(bytes) else {
                return Outcome::Rejected;
            };
            let Ok(cfg) = TrainConfig::from_toml_str(&text, "fuzz.toml") else {
                return Outcome::Rejected;
            };
            let Ok(env) = cfg.env_config() else {
                return Outcome::Rejected;
            };
            // What a run uses after it claims its folder was checked with the config.
            let spec = limbs_sim::EvalSpec {
                episodes: cfg.eval.episodes,
                steps: cfg.eval.steps,
                seed: 0,
            };
            assert!(
                spec.validate().is_ok(),
                "accepted eval settings a run refuses later: {spec:?}"
            );
            assert!((1..=limbs_sim::vec_env::MAX_THREADS).contains(&cfg.env.threads));
            let p = &cfg.policy;
            if p.hidden * p.hidden * p.layers <= 1 << 20 {
                let _ = limbs_policy::FlatPolicy::new(
                    cfg.method.kind(),
                    p,
                    limbs_sim::OBS_DIM,
                    env.episode.num_limbs,
                    cfg.seed,
                );
            }
            Outcome::Accepted
        },
    );
}

/// Every dotted key of the resolved default training config, and a few that are not.
fn train_keys() -> &'static [String] {
    static S: OnceLock<Vec<String>> = OnceLock::new();
    S.get_or_init(|| {
        let doc = toml::Value::try_from(TrainConfig::default()).unwrap();
        let mut out: Vec<String> = toml_leaves(&doc).into_iter().map(|(k, _)| k).collect();
        out.extend(["ppo", "ppo.", ".lr", "", "ppo.lr.x"].map(String::from));
        out.sort();
        out
    })
}

/// Every leaf of a TOML document as (dotted key, value).
fn leaves(v: &toml::Value) -> std::collections::BTreeMap<String, String> {
    toml_leaves(v).into_iter().collect()
}

/// What stands between a key and its value, or after the value: the separators users type
/// and the ones that smuggle a second setting in.
const JOINERS: &[&str] = &[
    "=", " = ", "==", "", "\n", "\r\n", "\0", ";", " ", "\t", "=\n",
];

#[test]
fn set_overrides_never_panic_and_change_only_their_key() {
    let strategy = (
        any::<u16>(),
        0..JOINERS.len(),
        0..EXTREMES.len(),
        proptest::option::of((0..JOINERS.len(), any::<u16>(), 0..EXTREMES.len())),
    );
    let base = TrainConfig::default();
    let before = leaves(&toml::Value::try_from(&base).unwrap());
    fuzz("--set overrides", strategy, |(k, j, v, tail)| {
        let keys = train_keys();
        let key = &keys[k as usize % keys.len()];
        let mut item = format!("{key}{}{}", JOINERS[j], EXTREMES[v]);
        if let Some((sep, k2, v2)) = tail {
            item.push_str(&format!(
                "{}{}={}",
                JOINERS[sep],
                keys[k2 as usize % keys.len()],
                EXTREMES[v2]
            ));
        }
        let result = base.with_overrides(std::slice::from_ref(&item));
        let control = item.chars().any(|c| c.is_control());
        match result {
            Ok(cfg) => {
                assert!(
                    !control,
                    "an override holding a control character was accepted: {item:?}"
                );
                let after = leaves(&toml::Value::try_from(&cfg).unwrap());
                let set = item
                    .split_once('=')
                    .map(|(k, _)| k.trim())
                    .unwrap_or_default();
                for (leaf, value) in &after {
                    if before.get(leaf) != Some(value) {
                        assert!(
                            leaf == set || leaf.starts_with(&format!("{set}.")),
                            "override {item:?} changed `{leaf}` too"
                        );
                    }
                }
                Outcome::Accepted
            }
            Err(_) => Outcome::Rejected,
        }
    });
}

/// The reproducer: a second setting after a line break is an error, not dropped.
#[test]
fn a_second_setting_after_a_line_break_is_refused() {
    for item in [
        "ppo.lr=1e-4\nppo.clip=3",
        "ppo.lr=1e-4\r\nppo.clip=3",
        "ppo.lr=1e-4\0",
    ] {
        let e = TrainConfig::default()
            .with_overrides(&[item.to_string()])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("one line") && e.contains("ppo.lr"),
            "{item:?}: {e}"
        );
        let e = EnvConfig::default()
            .with_overrides(&[item.replace("ppo.lr", "limb.mass")])
            .unwrap_err()
            .to_string();
        assert!(e.contains("one line"), "{item:?}: {e}");
    }
}
