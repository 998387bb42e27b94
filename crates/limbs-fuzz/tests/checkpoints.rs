//! Fuzzes the checkpoint reader and the resume that reads it: a trained run's
//! `checkpoint.safetensors` (optimiser and resume state included) and `final.safetensors`,
//! edited in their JSON header (the tensor table and the `limbs` metadata) or in their
//! bytes. An edited file either keeps its stored checksum, and then any change at all must
//! be refused, or is sealed again ([`seal`]), so that the edits reach the checks behind the
//! checksum. An accepted checkpoint restores its optimiser state and acts a few steps in
//! its arena; the resume fuzzer resumes a run folder from it.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use limbs_fuzz::{
    apply_json, apply_text, fuzz, json_edits, text_edits, JsonEdit, Outcome, TextEdit,
};
use limbs_policy::ActionMode;
use limbs_sim::{evaluate, EvalSpec};
use limbs_train::checkpoint::{checksum_placeholder, from_bytes, restore_optimizer, seal};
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
                ..RunOptions::default()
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
    /// The `limbs` metadata; `reseal: true` seals the edited file again, so that the edits
    /// reach the checks behind the checksum.
    Meta { edits: Vec<JsonEdit>, reseal: bool },
    /// The data bytes, the file sealed again or not.
    Data { edits: Vec<TextEdit>, reseal: bool },
    /// The whole file as bytes.
    Whole(Vec<TextEdit>),
}

fn target() -> impl Strategy<Value = Target> {
    prop_oneof![
        json_edits().prop_map(Target::Table),
        (json_edits(), any::<bool>()).prop_map(|(edits, reseal)| Target::Meta { edits, reseal }),
        (text_edits(), any::<bool>()).prop_map(|(edits, reseal)| Target::Data { edits, reseal }),
        text_edits().prop_map(Target::Whole),
    ]
}

/// Edits the `limbs` metadata; with `reseal`, its checksum becomes the placeholder that
/// [`seal`] fills in after the file is joined again.
fn edit_meta(header: &mut Value, reseal: bool, edits: &[JsonEdit]) {
    let Some(text) = header["__metadata__"]["limbs"].as_str() else {
        return;
    };
    let mut meta: Value = serde_json::from_str(text).unwrap();
    apply_json(&mut meta, edits);
    if reseal {
        if let Some(m) = meta.as_object_mut() {
            m.insert("checksum".into(), Value::from(checksum_placeholder()));
        }
    }
    header["__metadata__"]["limbs"] = Value::from(meta.to_string());
}

/// The file after its edits; `true` when it was sealed again (its checksum describes it).
fn mutate(seed: &[u8], t: &Target) -> (Vec<u8>, bool) {
    let (bytes, reseal) = edited(seed, t);
    if !reseal {
        return (bytes, false);
    }
    let mut bytes = bytes;
    // An edit may have removed the placeholder (the metadata replaced whole): then the file
    // stays as edited, with no valid checksum.
    let sealed = seal(&mut bytes).is_ok();
    (bytes, sealed)
}

fn edited(seed: &[u8], t: &Target) -> (Vec<u8>, bool) {
    let (mut header, data) = split(seed).expect("seeds are whole");
    match t {
        Target::Table(edits) => {
            let meta = header.as_object_mut().unwrap().remove("__metadata__");
            apply_json(&mut header, edits);
            if let (Some(m), Some(o)) = (meta, header.as_object_mut()) {
                o.insert("__metadata__".into(), m);
            }
            (join(&header, data), false)
        }
        Target::Meta { edits, reseal } => {
            edit_meta(&mut header, *reseal, edits);
            (join(&header, data), *reseal)
        }
        Target::Data { edits, reseal } => {
            edit_meta(&mut header, *reseal, &[]);
            (join(&header, &apply_text(data, edits)), *reseal)
        }
        Target::Whole(edits) => (apply_text(seed, edits), false),
    }
}

/// What runs on an accepted checkpoint: its optimiser state restored, and a few steps acted
/// in its training arena.
fn exercise(loaded: limbs_train::Loaded, path: &Path) {
    let cfg = loaded.meta.config.clone();
    if let Some(saved) = &loaded.optimizer {
        let layout = loaded.policy.layout.clone();
        let mut optim = limbs_train::optim::RmsProp::new(&cfg.ppo, &layout);
        let _ = restore_optimizer(&mut optim, saved, &layout, path);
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

/// Whether `a` and `b` hold the same checkpoint: the same bytes, or the same safetensors
/// document written again (an edit that re-serialised the header without changing it).
fn same_file(a: &[u8], b: &[u8]) -> bool {
    a == b
        || matches!((split(a), split(b)), (Some((ha, da)), Some((hb, db))) if ha == hb && da == db)
}

#[test]
fn checkpoints_never_panic_and_any_unsealed_change_is_refused() {
    fuzz("checkpoints", (any::<u8>(), target()), |(pick, t)| {
        let seeds = seeds();
        let seed = &seeds[pick as usize % seeds.len()];
        let (bytes, sealed) = mutate(seed, &t);
        let path = PathBuf::from("fuzz.safetensors");
        match from_bytes(&bytes, &path) {
            Ok(loaded) => {
                assert!(
                    sealed || same_file(seed, &bytes),
                    "a changed checkpoint that kept its old checksum was accepted ({t:?})"
                );
                exercise(loaded, &path);
                Outcome::Accepted
            }
            Err(_) => Outcome::Rejected,
        }
    });
}

/// Resumes a run folder holding `bytes` as its checkpoint, without training: the run stops
/// at the update the checkpoint records, after building its arenas, agent and optimiser
/// from it and replaying its episodes.
fn resume_from(bytes: &[u8], update: usize, scratch: &Path) -> Result<(), limbs_train::TrainError> {
    std::fs::remove_dir_all(scratch).ok();
    std::fs::create_dir_all(scratch).unwrap();
    std::fs::write(scratch.join("checkpoint.safetensors"), bytes).unwrap();
    let opts = RunOptions {
        runs_dir: scratch.parent().unwrap().to_path_buf(),
        command_line: "fuzz".into(),
        overwrite: false,
        progress: false,
        stop_after_updates: Some(update.max(1)),
        ..RunOptions::default()
    };
    limbs_train::trainer::resume(scratch, &opts).map(|_| ())
}

#[test]
fn resumes_never_panic() {
    let scratch = std::env::temp_dir().join(format!("limbs-fuzz-resume-{}", std::process::id()));
    let resumable = |b: &Vec<u8>| {
        split(b).is_some_and(|(h, _)| {
            h["__metadata__"]["limbs"]
                .as_str()
                .is_some_and(|m| m.contains("\"resume\":{"))
        })
    };
    fuzz("resumes", (any::<u8>(), json_edits()), |(pick, edits)| {
        let seeds: Vec<&Vec<u8>> = seeds().iter().filter(|b| resumable(b)).collect();
        let seed = seeds[pick as usize % seeds.len()];
        let (bytes, _) = mutate(
            seed,
            &Target::Meta {
                edits,
                reseal: true,
            },
        );
        let Ok(loaded) = from_bytes(&bytes, Path::new("fuzz")) else {
            return Outcome::Rejected;
        };
        let env = loaded.training_scenario().unwrap();
        let t = &env.terrain;
        let cfg = &loaded.meta.config;
        if t.tiles_x * t.tiles_y > 4096
            || env.episode.num_limbs > 24
            || cfg.env.num_envs > 8
            || cfg.env.threads > 2
        {
            return Outcome::Rejected;
        }
        match resume_from(&bytes, loaded.meta.update, &scratch) {
            Ok(()) => Outcome::Accepted,
            Err(_) => Outcome::Rejected,
        }
    });
    std::fs::remove_dir_all(&scratch).ok();
}

/// A header that says 8 limbs, or 4, beside state for the run's 3 is refused, sealed or
/// not, before anything is built from it; so is one whose checksum field is gone.
#[test]
fn a_header_that_disagrees_with_the_run_state_is_refused() {
    let seed = &seeds()[0];
    for limbs in [4, 8] {
        let edit = |meta: &mut Value| {
            let n = &mut meta["scenario"]["episode"]["num_limbs"];
            assert_eq!(n.as_u64(), Some(3));
            *n = Value::from(limbs);
        };
        for reseal in [false, true] {
            let (mut header, data) = split(seed).unwrap();
            let mut meta: Value =
                serde_json::from_str(header["__metadata__"]["limbs"].as_str().unwrap()).unwrap();
            edit(&mut meta);
            if reseal {
                meta["checksum"] = Value::from(checksum_placeholder());
            }
            header["__metadata__"]["limbs"] = Value::from(meta.to_string());
            let mut bytes = join(&header, data);
            if reseal {
                seal(&mut bytes).unwrap();
            }
            let e = from_bytes(&bytes, Path::new("edited"))
                .err()
                .expect("refused")
                .to_string();
            let why = if reseal {
                "reward scaler"
            } else {
                "checksum mismatch"
            };
            assert!(e.contains(why), "{limbs} limbs, resealed {reseal}: {e}");
        }
    }
    let (mut header, data) = split(seed).unwrap();
    let mut meta: Value =
        serde_json::from_str(header["__metadata__"]["limbs"].as_str().unwrap()).unwrap();
    meta.as_object_mut().unwrap().remove("checksum");
    header["__metadata__"]["limbs"] = Value::from(meta.to_string());
    let e = from_bytes(&join(&header, data), Path::new("edited"))
        .err()
        .expect("refused")
        .to_string();
    assert!(e.contains("no checksum"), "{e}");
}

/// Every single byte of a checkpoint's header, changed, makes the file refused.
#[test]
fn every_changed_header_byte_is_refused() {
    let seed = &seeds()[1];
    let n = u64::from_le_bytes(seed[..8].try_into().unwrap()) as usize;
    for at in 0..8 + n {
        for flip in [0x01u8, 0x20] {
            let mut bytes = seed.clone();
            bytes[at] ^= flip;
            assert!(
                from_bytes(&bytes, Path::new("flipped")).is_err(),
                "byte {at} of {} xor {flip:#x} was accepted",
                8 + n
            );
        }
    }
}

/// The seeds themselves load (the fuzzer starts from valid files), and an edit that keeps
/// the checksum but changes the data is always refused.
#[test]
fn seeds_load_and_changed_data_fails_the_checksum() {
    for s in seeds() {
        from_bytes(s, Path::new("seed")).unwrap();
        let (bad, _) = mutate(
            s,
            &Target::Data {
                edits: vec![TextEdit::Replace {
                    at: 30000,
                    byte: 0x7f,
                }],
                reseal: false,
            },
        );
        let e = from_bytes(&bad, Path::new("bad")).err().expect("refused");
        assert!(e.to_string().contains("checksum"), "{e}");
    }
}
