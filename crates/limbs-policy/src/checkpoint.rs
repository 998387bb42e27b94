//! Named tensors of a [`Policy`], for safetensors checkpoints.
//!
//! Names follow the module tree: `main.layers.{k}.weight` (`[in, out]`),
//! `main.layers.{k}.bias`, `up.layers.{k}.*` (for `dgn-both`) and `log_std` (`[3]`).

use burn::module::Param;
use burn::nn::Linear;
use burn::prelude::*;

use crate::model::{Mlp, Policy};
use crate::PolicyError;

/// A tensor by name: shape and row-major f32 data.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedTensor {
    /// Dotted name.
    pub name: String,
    /// Shape.
    pub shape: Vec<usize>,
    /// Row-major values.
    pub data: Vec<f32>,
}

fn export<const D: usize>(name: String, p: &Param<Tensor<D>>, out: &mut Vec<NamedTensor>) {
    let t = p.val();
    let shape = t.dims().to_vec();
    let data = t.into_data().try_to_vec::<f32>().expect("f32 tensor");
    out.push(NamedTensor { name, shape, data });
}

fn export_mlp(prefix: &str, mlp: &Mlp, out: &mut Vec<NamedTensor>) {
    for (k, l) in mlp.layers.iter().enumerate() {
        export(format!("{prefix}.layers.{k}.weight"), &l.weight, out);
        if let Some(b) = &l.bias {
            export(format!("{prefix}.layers.{k}.bias"), b, out);
        }
    }
}

/// Every parameter of `policy` as named tensors.
pub fn export_policy(policy: &Policy) -> Vec<NamedTensor> {
    let mut out = Vec::new();
    export_mlp("main", &policy.main, &mut out);
    if let Some(up) = &policy.up {
        export_mlp("up", up, &mut out);
    }
    export("log_std".into(), &policy.log_std, &mut out);
    out
}

/// The name of the first parameter of `policy` holding a NaN or an infinity, if any: a
/// diverged update.
pub fn first_non_finite(policy: &Policy) -> Option<String> {
    export_policy(policy)
        .into_iter()
        .find(|t| t.data.iter().any(|v| !v.is_finite()))
        .map(|t| t.name)
}

fn replace<const D: usize>(
    p: &mut Param<Tensor<D>>,
    name: &str,
    tensors: &[NamedTensor],
    device: &Device,
) -> Result<(), PolicyError> {
    let t = tensors
        .iter()
        .find(|t| t.name == name)
        .ok_or_else(|| PolicyError::Checkpoint(format!("missing tensor `{name}`")))?;
    let expected = p.val().dims().to_vec();
    if t.shape != expected {
        return Err(PolicyError::Checkpoint(format!(
            "`{name}` has shape {:?}, the policy needs {expected:?}",
            t.shape
        )));
    }
    if let Some(v) = t.data.iter().find(|v| !v.is_finite()) {
        return Err(PolicyError::Checkpoint(format!(
            "`{name}` holds {v}: the weights are not finite (a diverged run)"
        )));
    }
    let shape: [usize; D] = t.shape.clone().try_into().expect("rank checked");
    let id = p.id;
    let mut fresh = Param::from_tensor(Tensor::from_data(
        TensorData::new(t.data.clone(), shape),
        device,
    ));
    fresh.id = id;
    *p = fresh;
    Ok(())
}

fn import_mlp(
    prefix: &str,
    mlp: &mut Mlp,
    tensors: &[NamedTensor],
    device: &Device,
) -> Result<(), PolicyError> {
    for (k, l) in mlp.layers.iter_mut().enumerate() {
        let Linear { weight, bias } = l;
        replace(
            weight,
            &format!("{prefix}.layers.{k}.weight"),
            tensors,
            device,
        )?;
        if let Some(b) = bias {
            replace(b, &format!("{prefix}.layers.{k}.bias"), tensors, device)?;
        }
    }
    Ok(())
}

/// Loads named tensors into `policy` (built with the same config), keeping parameter ids.
pub fn import_policy(
    policy: &mut Policy,
    tensors: &[NamedTensor],
    device: &Device,
) -> Result<(), PolicyError> {
    import_mlp("main", &mut policy.main, tensors, device)?;
    if let Some(up) = policy.up.as_mut() {
        import_mlp("up", up, tensors, device)?;
    }
    replace(&mut policy.log_std, "log_std", tensors, device)
}
