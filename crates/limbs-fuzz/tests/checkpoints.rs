//! Fuzzes the checkpoint reader: a trained run's `checkpoint.safetensors` (optimiser and
//! resume state included) and `final.safetensors`, edited in their JSON header (the tensor
//! table and the `limbs` metadata, with or without its checksum) or in their bytes. An
//! accepted checkpoint restores its optimiser state and acts a few steps in its arena.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use limbs_fuzz::{
    apply_json, apply_text, fuzz, json_edits, text_edits, JsonEdit, Outcome, TextEdit,
};
use limbs_policy::ActionMode;
use limbs_sim::{evaluate, EvalSpec};
use limbs_train::checkpoint::{from_bytes, restore_optimizer};
use limbs_train::trainer::{train, RunOptions};
use limbs_train::TrainConfig;
use proptest::prelude::*;
use serde_json::Value;

/// A two-update run of three limbs (DGN) and one of a monolithic policy, trained once.
fn seeds() -> &'static [Vec<u8>] {
    static S: OnceLock<Vec<Vec<u8>>> = OnceLock::new();
    S.get_or_init(|| {
        let runs = std::env::temp_dir().join(format!("limbs-fuzz-ckpt-{}", std::process::id()));
        std::fs::remove_dir_all(&runs).ok();
        let mut out = Vec::new();
        for method in ["dgn", "monolithic-dynamic"] {
            let cfg = TrainConfig::default()
                .with_overrides(&[
                    format!("name={method}"),
                    format!("method={method}"),
                    "env.overrides=[\"episode.num_limbs=3\", \"episode.max_steps=50\"]".into(),
                    "env.num_envs=2".into(),
                    "ppo.steps_per_update=64".into(),
                    "ppo.minibatches=2".into(),
                    "ppo.epochs=1".into(),
                    "total_steps=128".into(),
                    "eval.episodes=1".into(),
                    "eval.steps=5".into(),
                    "policy.hidden=16".into(),
                ])
                .unwrap();
            let opts = RunOptions {
                runs_dir: runs.clone(),
                command_line: "fuzz".into(),
                overwrite: false,
                progress: false,
                stop_after_updates: None,
            };
            train(cfg, &opts).unwrap();
            for f in ["checkpoint.safetensors", "final.safetensors"] {
                out.push(std::fs::read(runs.join(method).join(f)).unwrap());
            }
        }
        std::fs::remove_dir_all(&runs).ok();
        out
    })
}

/// A safetensors file as (header JSON, data bytes); `None` if the length prefix is bad.
fn split(bytes: &[u8]) -> Option<(Value, &[u8])> {
    let n = u64::from_le_bytes(bytes.get(..8)?.try_into().ok()?) as usize;
    let header = serde_json::from_slice(bytes.get(8..8 + n)?).ok()?;
    Some((header, &bytes[8 + n..]))
}

fn join(header: &Value, data: &[u8]) -> Vec<u8> {
    let h = serde_json::to_vec(header).unwrap();
    let mut out = (h.len() as u64).to_le_bytes().to_vec();
    out.extend(h);
    out.extend(data);
    out
}

/// Where an input's edits apply.
#[derive(Debug, Clone)]
enum Target {
    /// The tensor table (names, dtypes, shapes, offsets).
    Table(Vec<JsonEdit>),
    /// The `limbs` metadata; `keep_checksum: false` removes the checksum first, so that
    /// edits of the tensors reach the checks behind it.
    Meta {
        edits: Vec<JsonEdit>,
        keep_checksum: bool,
    },
    /// The data bytes, the checksum removed or kept.
    Data {
        edits: Vec<TextEdit>,
        keep_checksum: bool,
    },
    /// The whole file as bytes.
    Whole(Vec<TextEdit>),
}

fn target() -> impl Strategy<Value = Target> {
    prop_oneof![
        json_edits().prop_map(Target::Table),
        (json_edits(), any::<bool>()).prop_map(|(edits, keep_checksum)| Target::Meta {
            edits,
            keep_checksum
        }),
        (text_edits(), any::<bool>()).prop_map(|(edits, keep_checksum)| Target::Data {
            edits,
            keep_checksum
        }),
        text_edits().prop_map(Target::Whole),
    ]
}

fn edit_meta(header: &mut Value, keep_checksum: bool, edits: &[JsonEdit]) {
    let Some(text) = header["__metadata__"]["limbs"].as_str() else {
        return;
    };
    let mut meta: Value = serde_json::from_str(text).unwrap();
    if !keep_checksum {
        meta.as_object_mut().unwrap().remove("checksum");
    }
    apply_json(&mut meta, edits);
    header["__metadata__"]["limbs"] = Value::from(meta.to_string());
}

fn mutate(seed: &[u8], t: &Target) -> Vec<u8> {
    let (mut header, data) = split(seed).expect("seeds are whole");
    match t {
        Target::Table(edits) => {
            let meta = header.as_object_mut().unwrap().remove("__metadata__");
            apply_json(&mut header, edits);
            if let (Some(m), Some(o)) = (meta, header.as_object_mut()) {
                o.insert("__metadata__".into(), m);
            }
            join(&header, data)
        }
        Target::Meta {
            edits,
            keep_checksum,
        } => {
            edit_meta(&mut header, *keep_checksum, edits);
            join(&header, data)
        }
        Target::Data {
            edits,
            keep_checksum,
        } => {
            edit_meta(&mut header, *keep_checksum, &[]);
            join(&header, &apply_text(data, edits))
        }
        Target::Whole(edits) => apply_text(seed, edits),
    }
}

/// What runs on an accepted checkpoint: its optimiser state restored, and a few steps acted
/// in its training arena.
fn exercise(loaded: limbs_train::Loaded, path: &Path) {
    let cfg = loaded.meta.config.clone();
    if let Some(saved) = &loaded.optimizer {
        let layout = limbs_policy::FlatPolicy::from_policy(&loaded.policy).layout;
        let mut optim = limbs_train::optim::RmsProp::new(&cfg.ppo, &layout);
        let _ = restore_optimizer(&mut optim, saved, &loaded.policy, path);
    }
    let Ok(env) = loaded.training_scenario() else {
        return;
    };
    let t = &env.terrain;
    if t.tiles_x * t.tiles_y > 4096 || env.episode.num_limbs > 24 {
        return;
    }
    let mut agent = loaded.into_agent(ActionMode::Sampled);
    let spec = EvalSpec {
        episodes: 1,
        steps: 3,
        seed: 0,
    };
    let _ = evaluate(&mut agent, &env, spec);
}

#[test]
fn checkpoints_never_panic() {
    fuzz("checkpoints", (any::<u8>(), target()), |(pick, t)| {
        let seeds = seeds();
        let bytes = mutate(&seeds[pick as usize % seeds.len()], &t);
        let path = PathBuf::from("fuzz.safetensors");
        match from_bytes(&bytes, &path, &limbs_policy::cpu()) {
            Ok(loaded) => {
                exercise(loaded, &path);
                Outcome::Accepted
            }
            Err(_) => Outcome::Rejected,
        }
    });
}

/// The seeds themselves load (the fuzzer starts from valid files), and an edit that keeps
/// the checksum but changes the data is always refused.
#[test]
fn seeds_load_and_changed_data_fails_the_checksum() {
    for s in seeds() {
        from_bytes(s, Path::new("seed"), &limbs_policy::cpu()).unwrap();
        let bad = mutate(
            s,
            &Target::Data {
                edits: vec![TextEdit::Replace {
                    at: 30000,
                    byte: 0x7f,
                }],
                keep_checksum: true,
            },
        );
        let e = from_bytes(&bad, Path::new("bad"), &limbs_policy::cpu())
            .err()
            .expect("refused");
        assert!(e.to_string().contains("checksum"), "{e}");
    }
}
