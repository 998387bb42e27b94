//! Checkpoints: one safetensors file holding the policy's tensors (`policy.*`, f32), the
//! observation normaliser (`obs_rms.mean`, `obs_rms.var`, f64), the RMSProp state
//! (`optimizer.square_avg.<tensor>`, f32, one per policy tensor; checkpoints written before
//! the fused update hold `optimizer`, the bytes of burn's optimiser record: their weights
//! load, their optimiser state is not read) and, in the header metadata under
//! `limbs`, a JSON document with the config, the resolved scenario, counters, the remaining
//! state and a checksum: SHA-256 of the whole file, header included, read with the
//! checksum's own 64 hex digits as zeros ([`FILE_CHECKSUM`]). It is checked on load, so a
//! file with any byte changed (a tensor, the limb count, the method, the checksum itself)
//! is an error, not a model; a checkpoint without a checksum is refused. Checkpoints
//! written before the whole-file checksum carry [`TENSOR_CHECKSUM`], which covers the
//! tensors only; they still load. Written to a temporary file and renamed, so a checkpoint
//! on disk is always whole; a policy or normaliser holding a NaN is never written.

use std::collections::HashMap;
use std::path::Path;

use limbs_policy::checkpoint::NamedTensor;
use limbs_policy::fused::Layout;
use limbs_policy::{ActionMode, Agent, FlatPolicy, RunningMeanStd};
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};

use crate::config::TrainConfig;
use crate::optim::RmsProp;
use crate::reward_scale::RewardScaler;
use crate::rollout::CollectorState;
use crate::{io_err, TrainError};
use limbs_sim::{EnvConfig, LimbAction, RngState, Task};
use sha2::{Digest, Sha256};

/// Everything in a checkpoint except tensors.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CheckpointMeta {
    /// Format tag, `limbs-checkpoint`.
    pub format: String,
    /// The run's resolved config.
    pub config: TrainConfig,
    /// Updates done.
    pub update: usize,
    /// Env steps done.
    pub global_step: usize,
    /// Wall-clock seconds of training so far.
    pub elapsed_s: f64,
    /// Number of samples behind the observation statistics.
    pub obs_count: f64,
    /// Reward scaler state.
    pub reward_scaler: RewardScaler,
    /// The arena the run trains in, resolved (scenario, overrides and body), so that the
    /// model stays loadable and testable as trained when a scenario file it named moves or
    /// changes. Absent in checkpoints written before it existed.
    #[serde(default)]
    pub scenario: Option<EnvConfig>,
    /// `sha256-file:<hex>`, SHA-256 of the whole file with these hex digits read as zeros
    /// ([`FILE_CHECKSUM`]; [`seal`] writes it). Older checkpoints: `sha256:<hex>` of the
    /// tensors ([`TENSOR_CHECKSUM`], [`tensor_digest`]). A checkpoint without one is refused.
    #[serde(default)]
    pub checksum: Option<String>,
    /// Random streams and episode starts for an exact resume (periodic checkpoints only;
    /// the actions are the `resume.torque` and `resume.flags` tensors).
    #[serde(default)]
    pub resume: Option<ResumeMeta>,
}

impl CheckpointMeta {
    /// The arena the run trains in, resolved: the stored one, or (checkpoints written before
    /// it was stored) the config's scenario built again.
    pub fn training_scenario(&self) -> Result<EnvConfig, TrainError> {
        match &self.scenario {
            Some(s) => Ok(s.clone()),
            None => self.config.env_config(),
        }
    }
}

/// The small part of the resume state (the actions are stored as tensors).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResumeMeta {
    /// The action-sampling stream.
    pub sampling_rng: RngState,
    /// The minibatch-shuffling stream.
    pub shuffle_rng: RngState,
    /// Per environment: where its random stream stood when its current episode began.
    pub episode_starts: Vec<RngState>,
    /// Per environment: limb actions stored for its current episode (steps so far × limbs).
    pub episode_actions: Vec<usize>,
}

/// Everything needed to continue a run exactly, besides the policy, optimiser and normalisers.
#[derive(Debug, Clone, PartialEq)]
pub struct ResumeState {
    /// The collector's streams and arenas.
    pub collector: CollectorState,
    /// The minibatch-shuffling stream.
    pub shuffle_rng: RngState,
}

/// Bit of `resume.flags` for `link`.
const FLAG_LINK: u8 = 1;
/// Bit of `resume.flags` for `unlink`.
const FLAG_UNLINK: u8 = 2;

fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn f64_bytes(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// Prefix of the whole-file checksum that every checkpoint is written with: SHA-256 over
/// the file's bytes with the 64 hex digits after this prefix taken as `0`s.
pub const FILE_CHECKSUM: &str = "sha256-file:";

/// Prefix of the checksum of checkpoints written before [`FILE_CHECKSUM`]: SHA-256 over
/// the tensors only ([`tensor_digest`]); their header is not covered.
pub const TENSOR_CHECKSUM: &str = "sha256:";

/// The checksum a checkpoint is serialised with before [`seal`] fills in its digits.
pub fn checksum_placeholder() -> String {
    format!("{FILE_CHECKSUM}{}", "0".repeat(64))
}

/// The byte range of the 64 hex digits of checksum `stored` in the header of the
/// safetensors file `bytes`: `stored` must occur exactly once there.
fn checksum_digits(bytes: &[u8], stored: &str) -> Result<std::ops::Range<usize>, String> {
    let n = bytes
        .get(..8)
        .and_then(|b| <[u8; 8]>::try_from(b).ok())
        .map(u64::from_le_bytes)
        .ok_or("shorter than a safetensors header")?;
    let header = usize::try_from(n)
        .ok()
        .and_then(|n| bytes.get(8..8usize.checked_add(n)?))
        .ok_or("the header length runs past the end of the file")?;
    let needle = stored.as_bytes();
    let mut found = header
        .windows(needle.len().max(1))
        .enumerate()
        .filter(|(_, w)| *w == needle)
        .map(|(k, _)| k);
    let at = match (found.next(), found.next()) {
        (Some(at), None) => at,
        _ => return Err("the checksum does not occur exactly once in the header".into()),
    };
    let start = 8 + at + FILE_CHECKSUM.len();
    Ok(start..start + 64)
}

/// SHA-256 of `bytes` with `digits` read as ASCII `0`s, as lower-case hex.
fn file_digest(bytes: &[u8], digits: std::ops::Range<usize>) -> String {
    let mut h = Sha256::new();
    h.update(&bytes[..digits.start]);
    h.update([b'0'; 64]);
    h.update(&bytes[digits.end..]);
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// Fills in the whole-file checksum of a serialised checkpoint whose metadata holds
/// [`checksum_placeholder`] (as [`save`] serialises it), in place: the file's length and
/// layout do not change. An error if the placeholder is not in the header exactly once.
pub fn seal(bytes: &mut [u8]) -> Result<(), String> {
    let digits = checksum_digits(bytes, &checksum_placeholder())?;
    let hex = file_digest(bytes, digits.clone());
    bytes[digits].copy_from_slice(hex.as_bytes());
    Ok(())
}

/// A checkpoint's bytes written again with the whole-file checksum: the same tensors and
/// metadata (the `limbs` document edited only in its `checksum` field), so that its header
/// is covered too. The input must load as it is (its own checksum, of either kind, holds).
/// For checkpoints written before [`FILE_CHECKSUM`]; one that has it comes back sealed anew.
pub fn reseal(bytes: &[u8], path: &Path) -> Result<Vec<u8>, TrainError> {
    let err = |m: String| TrainError::Checkpoint {
        path: path.display().to_string(),
        message: m,
    };
    from_bytes(bytes, path)?;
    let (_, header) = SafeTensors::read_metadata(bytes).map_err(|e| err(e.to_string()))?;
    let mut info = header.metadata().clone().unwrap_or_default();
    let meta = info
        .get_mut("limbs")
        .ok_or_else(|| err("no `limbs` metadata".into()))?;
    let mut doc: serde_json::Value = serde_json::from_str(meta).map_err(|e| err(e.to_string()))?;
    doc["checksum"] = serde_json::Value::from(checksum_placeholder());
    *meta = doc.to_string();
    let st = SafeTensors::deserialize(bytes).map_err(|e| err(e.to_string()))?;
    let mut sealed =
        safetensors::serialize(st.tensors(), Some(info)).map_err(|e| err(e.to_string()))?;
    seal(&mut sealed).map_err(err)?;
    Ok(sealed)
}

/// Checks the stored checksum of a checkpoint's bytes; the error says what is wrong.
fn verify_checksum(bytes: &[u8], stored: Option<&str>) -> Result<(), String> {
    let Some(stored) = stored else {
        return Err(
            "no checksum in its header: a checkpoint without one cannot be told from a damaged one"
                .into(),
        );
    };
    if let Some(hex) = stored.strip_prefix(FILE_CHECKSUM) {
        if hex.len() != 64
            || !hex
                .bytes()
                .all(|b| b.is_ascii_hexdigit() && !b.is_ascii_uppercase())
        {
            return Err(format!(
                "checksum `{stored}` is not {FILE_CHECKSUM} and 64 hex digits"
            ));
        }
        let digits = checksum_digits(bytes, stored)?;
        let found = file_digest(bytes, digits);
        if found != hex {
            return Err(format!(
                "checksum mismatch (stored {stored}, the file hashes to {FILE_CHECKSUM}{found}): the file is corrupt or was edited"
            ));
        }
        return Ok(());
    }
    if stored.starts_with(TENSOR_CHECKSUM) {
        let st = SafeTensors::deserialize(bytes).map_err(|e| e.to_string())?;
        let found = tensor_digest(st.tensors().iter().map(|(n, t)| (n.as_str(), t.clone())));
        if found != stored {
            return Err(format!(
                "checksum mismatch (stored {stored}, the tensors hash to {found}): the file is corrupt"
            ));
        }
        return Ok(());
    }
    Err(format!(
        "checksum `{stored}` is of no known kind (expected {FILE_CHECKSUM}<hex>, or {TENSOR_CHECKSUM}<hex> in older checkpoints)"
    ))
}

/// `sha256:<hex>` over the tensors of a safetensors file, in name order: each tensor's
/// name, dtype, shape and data bytes (the checksum of checkpoints written before
/// [`FILE_CHECKSUM`]).
pub fn tensor_digest<'a>(tensors: impl IntoIterator<Item = (&'a str, TensorView<'a>)>) -> String {
    let mut all: Vec<(&str, TensorView)> = tensors.into_iter().collect();
    all.sort_by(|a, b| a.0.cmp(b.0));
    let mut h = Sha256::new();
    for (name, t) in all {
        h.update((name.len() as u64).to_le_bytes());
        h.update(name.as_bytes());
        h.update(format!("{:?}", t.dtype()).as_bytes());
        for d in t.shape() {
            h.update((*d as u64).to_le_bytes());
        }
        h.update((t.data().len() as u64).to_le_bytes());
        h.update(t.data());
    }
    let hex: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    format!("sha256:{hex}")
}

/// Writes a checkpoint atomically (a temporary file renamed over `path`; the temporary is
/// removed if writing fails). Refuses a policy or normaliser holding a non-finite value, so
/// that a diverged run never replaces its last good checkpoint.
pub fn save(
    path: &Path,
    policy: &FlatPolicy,
    optim: Option<&RmsProp>,
    obs_rms: &RunningMeanStd,
    meta: &CheckpointMeta,
    resume: Option<&ResumeState>,
) -> Result<(), TrainError> {
    let mut meta = meta.clone();
    let refuse = |m: String| TrainError::Checkpoint {
        path: path.display().to_string(),
        message: format!("not written: {m}"),
    };
    let tensors = policy.named();
    if let Some(t) = tensors
        .iter()
        .find(|t| t.data.iter().any(|v| !v.is_finite()))
    {
        return Err(refuse(format!(
            "policy tensor `{}` holds a NaN or an infinity",
            t.name
        )));
    }
    obs_rms
        .check(obs_rms.mean.len())
        .map_err(|e| refuse(e.to_string()))?;
    let mut owned: Vec<(String, Dtype, Vec<usize>, Vec<u8>)> = tensors
        .iter()
        .map(|t| {
            (
                format!("policy.{}", t.name),
                Dtype::F32,
                t.shape.clone(),
                f32_bytes(&t.data),
            )
        })
        .collect();
    owned.push((
        "obs_rms.mean".into(),
        Dtype::F64,
        vec![obs_rms.mean.len()],
        f64_bytes(&obs_rms.mean),
    ));
    owned.push((
        "obs_rms.var".into(),
        Dtype::F64,
        vec![obs_rms.var.len()],
        f64_bytes(&obs_rms.var),
    ));
    if let Some(o) = optim {
        for (name, range, shape) in &policy.layout.tensors {
            owned.push((
                format!("{SQUARE_AVG}{name}"),
                Dtype::F32,
                shape.clone(),
                f32_bytes(&o.square_avg[range.clone()]),
            ));
        }
    }
    if let Some(r) = resume {
        let c = &r.collector;
        meta.resume = Some(ResumeMeta {
            sampling_rng: c.rng,
            shuffle_rng: r.shuffle_rng,
            episode_starts: c.episode_starts.clone(),
            episode_actions: c.actions.iter().map(|a| a.len()).collect(),
        });
        let all: Vec<&LimbAction> = c.actions.iter().flatten().collect();
        let torque: Vec<f32> = all.iter().flat_map(|a| a.torque).collect();
        let flags: Vec<u8> = all
            .iter()
            .map(|a| (a.link as u8 * FLAG_LINK) | (a.unlink as u8 * FLAG_UNLINK))
            .collect();
        owned.push((
            "resume.torque".into(),
            Dtype::F32,
            vec![all.len(), 3],
            f32_bytes(&torque),
        ));
        owned.push(("resume.flags".into(), Dtype::U8, vec![all.len()], flags));
    }
    let views: Vec<(String, TensorView)> = owned
        .iter()
        .map(|(n, d, s, b)| {
            (
                n.clone(),
                TensorView::new(*d, s.clone(), b).expect("consistent view"),
            )
        })
        .collect();
    meta.checksum = Some(checksum_placeholder());
    let mut info = HashMap::new();
    info.insert(
        "limbs".to_string(),
        serde_json::to_string(&meta).expect("serialisable"),
    );
    let mut bytes =
        safetensors::serialize(views, Some(info)).map_err(|e| TrainError::Checkpoint {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
    seal(&mut bytes).map_err(refuse)?;
    limbs_sim::files::write_bytes_atomic(path, &bytes).map_err(|e| io_err(path, e))
}

/// Prefix of the RMSProp averages' tensors (`optimizer.square_avg.main.layers.0.weight`).
const SQUARE_AVG: &str = "optimizer.square_avg.";

/// The optimiser state a checkpoint holds.
#[derive(Debug, Clone, PartialEq)]
pub enum SavedOptimizer {
    /// RMSProp's running mean of squared gradients, per policy tensor (by its name).
    SquareAvg(Vec<NamedTensor>),
    /// A checkpoint written before the fused update: the bytes of burn's optimiser record
    /// (its tensors keyed by burn parameter ids). Kept so that resuming such a run is a
    /// clear error, not a fresh optimiser.
    BurnRecord(Vec<u8>),
}

/// A loaded checkpoint.
pub struct Loaded {
    /// The policy's parameters.
    pub policy: FlatPolicy,
    /// Observation statistics.
    pub obs_rms: RunningMeanStd,
    /// Optimiser state, if saved.
    pub optimizer: Option<SavedOptimizer>,
    /// The rest.
    pub meta: CheckpointMeta,
    /// The state for an exact resume, when the checkpoint holds one.
    pub resume: Option<ResumeState>,
}

impl Loaded {
    /// The scenario `name` (shipped name or TOML path) as this model is tested on: the
    /// run's own scenario overrides (`env.overrides`) and its method's body (the fixed chain
    /// of `monolithic-fixed` and `dgn-static`), with the episode start of the test scenario
    /// itself ([`test_start`]: a start curriculum of training — episodes that begin as a
    /// chain, or after steps of the scripted raise — is never tested unless asked), then the
    /// arena its periodic evaluations used (`eval.overrides`), then `extra` (`KEY=VALUE`),
    /// which can change any of them. Used by `limbs eval`, `limbs record` and the suite alike.
    pub fn test_scenario(
        &self,
        name: &str,
        extra: &[String],
    ) -> Result<limbs_sim::EnvConfig, TrainError> {
        let cfg = &self.meta.config;
        // The training scenario itself: as resolved when training began (its file may have
        // moved or changed since).
        let mut base = match &self.meta.scenario {
            Some(s) if name == cfg.env.scenario => s.clone(),
            _ => cfg.scenario_config(name)?,
        };
        test_start(&mut base, name);
        Ok(base
            .with_overrides(&cfg.eval.overrides)?
            .with_overrides(extra)?)
    }

    /// The arena the model was trained in, resolved: the stored one, or (checkpoints written
    /// before it was stored) the config's scenario built again.
    pub fn training_scenario(&self) -> Result<EnvConfig, TrainError> {
        self.meta.training_scenario()
    }

    /// The task the model was trained for.
    pub fn task(&self) -> Result<Task, TrainError> {
        Ok(self.training_scenario()?.task)
    }

    /// The model as an acting agent (its sampling stream set by `Controller::reset`).
    pub fn into_agent(self, mode: ActionMode) -> Agent {
        Agent::new(self.policy, self.obs_rms, mode)
    }
}

/// Sets the episode start of `env` (a model's arena for scenario `name`) to the test
/// scenario's own: `episode.start_as_chain`, `episode.chain_length` and
/// `episode.start_raise_steps` as the scenario file says (the paper's start in every shipped
/// one: limbs apart, or the fixed chain lying on the ground, no scripted step), whatever the
/// training overrides made of them. A scenario that no longer loads (a moved file) gets the
/// paper's start.
pub fn test_start(env: &mut EnvConfig, name: &str) {
    let own = limbs_sim::scenario::load(name)
        .map(|s| s.episode)
        .unwrap_or_default();
    env.episode.start_as_chain = own.start_as_chain;
    env.episode.chain_length = own.chain_length;
    env.episode.start_raise_steps = own.start_raise_steps;
}

/// The values of tensor `t` as `T` (read little-endian), after checking its dtype and that
/// its bytes fill its shape.
fn values<T, const N: usize>(
    name: &str,
    t: &TensorView,
    dtype: Dtype,
    from: fn([u8; N]) -> T,
) -> Result<Vec<T>, String> {
    if t.dtype() != dtype {
        return Err(format!(
            "tensor `{name}` is {:?}; checkpoints store it as {dtype:?}",
            t.dtype()
        ));
    }
    let elems = t
        .shape()
        .iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .ok_or_else(|| format!("tensor `{name}` has an impossible shape {:?}", t.shape()))?;
    if elems.checked_mul(N) != Some(t.data().len()) {
        return Err(format!(
            "tensor `{name}` has {} bytes for shape {:?}",
            t.data().len(),
            t.shape()
        ));
    }
    Ok(t.data()
        .chunks_exact(N)
        .map(|c| from(c.try_into().expect("chunks of N")))
        .collect())
}

/// [`values`] of the tensor `name` of `st`.
fn read<T, const N: usize>(
    st: &SafeTensors,
    name: &str,
    dtype: Dtype,
    from: fn([u8; N]) -> T,
) -> Result<Vec<T>, String> {
    let t = st.tensor(name).map_err(|e| format!("`{name}`: {e}"))?;
    values(name, &t, dtype, from)
}

/// Every f32 tensor whose name starts with `prefix`, named without it.
fn f32_tensors_under(st: &SafeTensors, prefix: &str) -> Result<Vec<NamedTensor>, String> {
    let mut out = Vec::new();
    for (name, t) in st.tensors() {
        if let Some(short) = name.strip_prefix(prefix) {
            out.push(NamedTensor {
                name: short.to_string(),
                shape: t.shape().to_vec(),
                data: values(&name, &t, Dtype::F32, f32::from_le_bytes)?,
            });
        }
    }
    Ok(out)
}

/// Reads a checkpoint written by [`save`] (within
/// [`limbs_sim::files::MAX_CHECKPOINT_BYTES`]): checks its checksum (a checkpoint without
/// one is refused), every tensor's dtype and shape, the normaliser and the run state.
pub fn load(path: &Path) -> Result<Loaded, TrainError> {
    let bytes =
        limbs_sim::files::read_limited(path, limbs_sim::files::MAX_CHECKPOINT_BYTES, "checkpoints")
            .map_err(|e| io_err(path, e))?;
    from_bytes(&bytes, path)
}

/// [`load`] of a checkpoint's bytes (`path` names it in errors).
pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Loaded, TrainError> {
    let err = |m: String| TrainError::Checkpoint {
        path: path.display().to_string(),
        message: m,
    };
    let (_, header) = SafeTensors::read_metadata(bytes).map_err(|e| err(e.to_string()))?;
    let meta_json = header
        .metadata()
        .as_ref()
        .and_then(|m| m.get("limbs"))
        .ok_or_else(|| err("no `limbs` metadata: not a limbs checkpoint".into()))?;
    let meta: CheckpointMeta = serde_json::from_str(meta_json).map_err(|e| err(e.to_string()))?;
    if meta.format != "limbs-checkpoint" {
        return Err(err(format!(
            "format `{}`; expected `limbs-checkpoint`",
            meta.format
        )));
    }
    verify_checksum(bytes, meta.checksum.as_deref()).map_err(&err)?;
    meta.config.validate().map_err(|e| err(e.to_string()))?;
    if let Some(scenario) = &meta.scenario {
        scenario.validate().map_err(|e| err(e.to_string()))?;
    }
    let st = SafeTensors::deserialize(bytes).map_err(|e| err(e.to_string()))?;
    let named = f32_tensors_under(&st, "policy.").map_err(err)?;
    let f64s = |name: &str| read(&st, name, Dtype::F64, f64::from_le_bytes).map_err(err);
    let obs_rms = RunningMeanStd {
        mean: f64s("obs_rms.mean")?,
        var: f64s("obs_rms.var")?,
        count: meta.obs_count,
    };
    obs_rms
        .check(limbs_sim::OBS_DIM)
        .map_err(|e| err(e.to_string()))?;
    // The stored config must describe the stored tensors before a policy of its size is
    // built (a header edited to `hidden = 4096` must not allocate a gigabyte first).
    let p = &meta.config.policy;
    let main_weights: Vec<&NamedTensor> = (0..p.layers)
        .filter_map(|k| {
            named
                .iter()
                .find(|t| t.name == format!("main.layers.{k}.weight"))
        })
        .collect();
    let widths_match = main_weights.len() == p.layers
        && main_weights[..p.layers - 1]
            .iter()
            .all(|t| t.shape.len() == 2 && t.shape[1] == p.hidden);
    if !widths_match {
        return Err(err(format!(
            "the policy tensors do not match the stored config ({} layers of width {})",
            p.layers, p.hidden
        )));
    }
    let training = meta.training_scenario()?;
    let num_limbs = training.episode.num_limbs;
    check_run_state(&meta, &training).map_err(&err)?;
    let policy = FlatPolicy::from_named(
        meta.config.method.kind(),
        &meta.config.policy,
        limbs_sim::OBS_DIM,
        num_limbs,
        &named,
    )
    .map_err(|e| err(e.to_string()))?;
    let square_avg = f32_tensors_under(&st, SQUARE_AVG).map_err(err)?;
    let optimizer = match st.tensor("optimizer") {
        Ok(_) => Some(SavedOptimizer::BurnRecord(
            read(&st, "optimizer", Dtype::U8, u8::from_le_bytes).map_err(err)?,
        )),
        Err(_) if !square_avg.is_empty() => Some(SavedOptimizer::SquareAvg(square_avg)),
        Err(_) => None,
    };
    let resume = match &meta.resume {
        None => None,
        Some(r) => {
            let torque = read(&st, "resume.torque", Dtype::F32, f32::from_le_bytes).map_err(err)?;
            let flags = read(&st, "resume.flags", Dtype::U8, u8::from_le_bytes).map_err(err)?;
            let total = r
                .episode_actions
                .iter()
                .try_fold(0usize, |a, &k| a.checked_add(k))
                .ok_or_else(|| err("resume metadata counts overflow".into()))?;
            if flags.len() != total || torque.len() != 3 * total {
                return Err(err(format!(
                    "resume tensors hold {} actions, the metadata {total}",
                    flags.len()
                )));
            }
            if r.episode_starts.len() != r.episode_actions.len() {
                return Err(err(format!(
                    "resume metadata: {} episode starts for {} arenas",
                    r.episode_starts.len(),
                    r.episode_actions.len()
                )));
            }
            let mut all = flags
                .iter()
                .zip(torque.chunks_exact(3))
                .map(|(&f, t)| LimbAction {
                    torque: [t[0], t[1], t[2]],
                    link: f & FLAG_LINK != 0,
                    unlink: f & FLAG_UNLINK != 0,
                });
            let actions = r
                .episode_actions
                .iter()
                .map(|&len| all.by_ref().take(len).collect())
                .collect();
            Some(ResumeState {
                collector: CollectorState {
                    rng: r.sampling_rng,
                    episode_starts: r.episode_starts.clone(),
                    actions,
                },
                shuffle_rng: r.shuffle_rng,
            })
        }
    };
    Ok(Loaded {
        policy,
        obs_rms,
        optimizer,
        meta,
        resume,
    })
}

/// Checks that the counters and the state a checkpoint records fit its run: the reward
/// scaler has one stream per limb of every arena, the update count and the env steps
/// agree, the resume state has one episode per arena of whole steps. (A header that says
/// 8 limbs beside state for 6 must be an error before anything is built from it.)
fn check_run_state(meta: &CheckpointMeta, training: &EnvConfig) -> Result<(), String> {
    let cfg = &meta.config;
    let n = training.episode.num_limbs;
    let envs = cfg.env.num_envs;
    let rows = envs * n;
    let rs = &meta.reward_scaler;
    if rs.ret.len() != rows {
        return Err(format!(
            "the reward scaler holds {} return streams; {envs} arenas of {n} limbs have {rows}",
            rs.ret.len()
        ));
    }
    if rs.ret.iter().any(|r| !r.is_finite())
        || !(rs.gamma.is_finite() && (0.0..=1.0).contains(&rs.gamma))
    {
        return Err(
            "the reward scaler's returns or discount are not finite (discount in [0, 1])".into(),
        );
    }
    rs.rms.check(1).map_err(|e| format!("reward scaler: {e}"))?;
    let per_update = (cfg.ppo.steps_per_update / envs) * envs;
    if meta.update.checked_mul(per_update) != Some(meta.global_step) {
        return Err(format!(
            "update {} and global_step {} disagree (each update is {per_update} env steps)",
            meta.update, meta.global_step
        ));
    }
    if !(meta.elapsed_s.is_finite() && meta.elapsed_s >= 0.0) {
        return Err(format!(
            "elapsed_s = {}; expected a finite number >= 0",
            meta.elapsed_s
        ));
    }
    if let Some(r) = &meta.resume {
        if r.episode_starts.len() != envs || r.episode_actions.len() != envs {
            return Err(format!(
                "resume state for {} arenas ({} action counts); the run has {envs}",
                r.episode_starts.len(),
                r.episode_actions.len()
            ));
        }
        let max = training.episode.max_steps;
        if let Some(&a) = r
            .episode_actions
            .iter()
            .find(|&&a| a % n != 0 || a / n > max)
        {
            return Err(format!(
                "resume state holds an episode of {a} limb actions; episodes of {n} limbs hold a multiple of {n}, at most {max} steps"
            ));
        }
    }
    Ok(())
}

/// Loads a model for evaluation: a run folder (its `final.safetensors`, else its latest
/// `checkpoint.safetensors`) or a checkpoint file.
pub fn load_model(path: &Path) -> Result<Loaded, TrainError> {
    let file = if path.is_dir() {
        let f = path.join("final.safetensors");
        if f.exists() {
            f
        } else {
            path.join("checkpoint.safetensors")
        }
    } else {
        path.to_path_buf()
    };
    load(&file)
}

/// Restores the optimiser state of a checkpoint into `optim`, built for a policy of
/// `layout` (the checkpoint's own). A burn record (a checkpoint written before the fused
/// update) is refused: its averages are keyed by burn's parameter ids, which this build
/// does not read.
pub fn restore_optimizer(
    optim: &mut RmsProp,
    saved: &SavedOptimizer,
    layout: &Layout,
    path: &Path,
) -> Result<(), TrainError> {
    let err = |m: String| TrainError::Checkpoint {
        path: path.display().to_string(),
        message: format!("optimiser state: {m}"),
    };
    let tensors = match saved {
        SavedOptimizer::SquareAvg(tensors) => tensors,
        SavedOptimizer::BurnRecord(_) => {
            return Err(err(
                "a burn optimiser record (a checkpoint written before the fused update); its weights load for `limbs eval`, but a run cannot resume from it: start a new run".into(),
            ))
        }
    };
    let mut state = vec![0.0f32; layout.len];
    for (name, range, _) in &layout.tensors {
        let Some(t) = tensors.iter().find(|t| &t.name == name) else {
            return Err(err(format!("no average for `{name}`")));
        };
        let data = &t.data;
        if data.len() != range.len() {
            return Err(err(format!(
                "`{name}` has {} averages, the policy {} parameters",
                data.len(),
                range.len()
            )));
        }
        if let Some(v) = data.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
            return Err(err(format!(
                "`{name}` holds {v}; a mean of squares is finite and >= 0"
            )));
        }
        state[range.clone()].copy_from_slice(data);
    }
    optim.square_avg = state;
    Ok(())
}
