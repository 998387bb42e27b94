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
use limbs_policy::Policy;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};

use crate::config::TrainConfig;
use crate::normalize::{RewardScaler, RunningMeanStd};
use crate::{io_err, TrainError};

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
}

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
) -> Result<(), TrainError> {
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
        serde_json::to_string(meta).expect("serialisable"),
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
    let num_limbs = limbs_sim::scenario::load(&meta.config.env.scenario)?
        .with_overrides(&meta.config.env.overrides)?
        .episode
        .num_limbs;
    let mut policy = Policy::new(
        &meta.config.policy,
        limbs_sim::OBS_DIM,
        num_limbs,
        meta.config.seed,
        device,
    )?;
    import_policy(&mut policy, &named, device)?;
    let optimizer = st.tensor("optimizer").ok().map(|t| t.data().to_vec());
    Ok(Loaded {
        policy,
        obs_rms,
        optimizer,
        meta,
    })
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
