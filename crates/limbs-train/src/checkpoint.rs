//! Checkpoints: one safetensors file holding the policy's tensors (`policy.*`, f32), the
//! observation normaliser (`obs_rms.mean`, `obs_rms.var`, f64), the RMSProp state
//! (`optimizer`, the bytes of burn's optimiser record) and, in the header metadata under
//! `limbs`, a JSON document with the config, counters and the remaining state. Written to a
//! temporary file and renamed, so a checkpoint on disk is always whole.

use std::collections::HashMap;
use std::path::Path;

use burn::optim::ModuleOptimizer;
use burn::prelude::*;
use limbs_policy::checkpoint::{export_policy, import_policy, NamedTensor};
use limbs_policy::{ActionMode, Agent, Policy, RunningMeanStd};
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};

use crate::config::TrainConfig;
use crate::reward_scale::RewardScaler;
use crate::rollout::CollectorState;
use crate::{io_err, TrainError};
use limbs_sim::{LimbAction, RngState};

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
    /// Random streams and episode starts for an exact resume (periodic checkpoints only;
    /// the actions are the `resume.torque` and `resume.flags` tensors).
    #[serde(default)]
    pub resume: Option<ResumeMeta>,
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

/// Writes a checkpoint atomically.
pub fn save(
    path: &Path,
    policy: &Policy,
    optim: Option<&ModuleOptimizer>,
    obs_rms: &RunningMeanStd,
    meta: &CheckpointMeta,
    resume: Option<&ResumeState>,
) -> Result<(), TrainError> {
    let mut meta = meta.clone();
    let tensors = export_policy(policy);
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
        let bytes = o.into_bytes().map_err(|e| TrainError::Checkpoint {
            path: path.display().to_string(),
            message: format!("optimiser state: {e:?}"),
        })?;
        let bytes = bytes.to_vec();
        owned.push(("optimizer".into(), Dtype::U8, vec![bytes.len()], bytes));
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
    let mut info = HashMap::new();
    info.insert(
        "limbs".to_string(),
        serde_json::to_string(&meta).expect("serialisable"),
    );
    let bytes = safetensors::serialize(views, Some(info)).map_err(|e| TrainError::Checkpoint {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    let tmp = path.with_extension("safetensors.tmp");
    std::fs::write(&tmp, bytes).map_err(|e| io_err(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| io_err(path, e))?;
    Ok(())
}

/// A loaded checkpoint.
pub struct Loaded {
    /// The policy, on the requested device.
    pub policy: Policy,
    /// Observation statistics.
    pub obs_rms: RunningMeanStd,
    /// Optimiser state bytes, if saved.
    pub optimizer: Option<Vec<u8>>,
    /// The rest.
    pub meta: CheckpointMeta,
    /// The state for an exact resume, when the checkpoint holds one.
    pub resume: Option<ResumeState>,
}

impl Loaded {
    /// The scenario `name` (shipped name or TOML path) as this model is tested on: the
    /// run's own scenario overrides (`env.overrides`), its method's body (the fixed chain of
    /// `monolithic-fixed` and `dgn-static`), then `extra` (`KEY=VALUE`), which can change
    /// either. Used by `limbs eval`, `limbs record` and the suite alike.
    pub fn test_scenario(
        &self,
        name: &str,
        extra: &[String],
    ) -> Result<limbs_sim::EnvConfig, TrainError> {
        Ok(self
            .meta
            .config
            .scenario_config(name)?
            .with_overrides(extra)?)
    }

    /// The model as an acting agent (its sampling stream set by `Controller::reset`).
    pub fn into_agent(self, mode: ActionMode) -> Agent {
        Agent::new(self.policy, self.obs_rms, mode)
    }
}

/// Reads a checkpoint written by [`save`]; `num_limbs` is needed for monolithic policies.
pub fn load(path: &Path, device: &Device) -> Result<Loaded, TrainError> {
    let err = |m: String| TrainError::Checkpoint {
        path: path.display().to_string(),
        message: m,
    };
    let bytes = std::fs::read(path).map_err(|e| io_err(path, e))?;
    let (_, header) = SafeTensors::read_metadata(&bytes).map_err(|e| err(e.to_string()))?;
    let meta_json = header
        .metadata()
        .as_ref()
        .and_then(|m| m.get("limbs"))
        .ok_or_else(|| err("no `limbs` metadata: not a limbs checkpoint".into()))?;
    let meta: CheckpointMeta = serde_json::from_str(meta_json).map_err(|e| err(e.to_string()))?;
    let st = SafeTensors::deserialize(&bytes).map_err(|e| err(e.to_string()))?;
    let mut named = Vec::new();
    for name in st.names() {
        if let Some(short) = name.strip_prefix("policy.") {
            let t = st.tensor(name).map_err(|e| err(e.to_string()))?;
            let data = t
                .data()
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
                .collect();
            named.push(NamedTensor {
                name: short.to_string(),
                shape: t.shape().to_vec(),
                data,
            });
        }
    }
    let f64s = |name: &str| -> Result<Vec<f64>, TrainError> {
        let t = st.tensor(name).map_err(|e| err(e.to_string()))?;
        Ok(t.data()
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect())
    };
    let obs_rms = RunningMeanStd {
        mean: f64s("obs_rms.mean")?,
        var: f64s("obs_rms.var")?,
        count: meta.obs_count,
    };
    let num_limbs = meta.config.env_config()?.episode.num_limbs;
    let mut policy = Policy::new(
        meta.config.method.kind(),
        &meta.config.policy,
        limbs_sim::OBS_DIM,
        num_limbs,
        meta.config.seed,
        device,
    )?;
    import_policy(&mut policy, &named, device)?;
    let optimizer = st.tensor("optimizer").ok().map(|t| t.data().to_vec());
    let resume = match &meta.resume {
        None => None,
        Some(r) => {
            let torque = st.tensor("resume.torque").map_err(|e| err(e.to_string()))?;
            let flags = st.tensor("resume.flags").map_err(|e| err(e.to_string()))?;
            let torque: Vec<f32> = torque
                .data()
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
                .collect();
            let total: usize = r.episode_actions.iter().sum();
            if flags.data().len() != total || torque.len() != 3 * total {
                return Err(err(format!(
                    "resume tensors hold {} actions, the metadata {total}",
                    flags.data().len()
                )));
            }
            let mut all = flags
                .data()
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
    load(&file, &limbs_policy::cpu())
}

/// Restores optimiser state saved by [`save`].
pub fn restore_optimizer(
    optim: ModuleOptimizer,
    bytes: Vec<u8>,
    path: &Path,
) -> Result<ModuleOptimizer, TrainError> {
    optim
        .from_bytes(burn::tensor::Bytes::from_bytes_vec(bytes))
        .map_err(|e| TrainError::Checkpoint {
            path: path.display().to_string(),
            message: format!("optimiser state: {e:?}"),
        })
}
