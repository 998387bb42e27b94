//! The fused path against burn: the same outputs and the same gradients, for every policy
//! kind, on batches of random assembly forests (chains, branches and lone limbs).

use burn::module::Param;
use burn::prelude::*;
use burn::tensor::Gradients;
use limbs_policy::{PolicyConfig, PolicyKind, Workspace};
use limbs_reference::{cpu, Mlp, Policy, ToDevice};
use limbs_sim::Forest;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const OBS: usize = 11;
const ENVS: usize = 7;
const LIMBS: usize = 6;

/// Batch-wide parents of `ENVS` arenas of `LIMBS` limbs: a random forest per arena
/// (each limb's parent is an earlier limb or none), with arena 0 one straight chain.
fn forests(rng: &mut ChaCha8Rng) -> Vec<i32> {
    let mut parents = Vec::new();
    for e in 0..ENVS {
        for i in 0..LIMBS {
            let base = (e * LIMBS) as i32;
            let p = if e == 0 {
                i as i32 - 1
            } else if i == 0 || rng.random::<f32>() < 0.3 {
                -1
            } else {
                rng.random_range(0..i) as i32
            };
            parents.push(if p < 0 { -1 } else { base + p });
        }
    }
    parents
}

fn grads_of(policy: &Policy, grads: &Gradients) -> Vec<f32> {
    fn push<const D: usize>(p: &Param<Tensor<D>>, g: &Gradients, out: &mut Vec<f32>) {
        let v = p.val();
        let n = v.shape().num_elements();
        match v.grad(g) {
            Some(t) => out.extend(t.into_data().try_to_vec::<f32>().unwrap()),
            None => out.extend(std::iter::repeat_n(0.0, n)),
        }
    }
    fn mlp(m: &Mlp, g: &Gradients, out: &mut Vec<f32>) {
        for l in &m.layers {
            push(&l.weight, g, out);
            push(l.bias.as_ref().unwrap(), g, out);
        }
    }
    fn linear(l: &burn::nn::Linear, g: &Gradients, out: &mut Vec<f32>) {
        push(&l.weight, g, out);
        push(l.bias.as_ref().unwrap(), g, out);
    }
    fn norm(n: &limbs_reference::policy::Norm, g: &Gradients, out: &mut Vec<f32>) {
        push(&n.gain, g, out);
        push(&n.bias, g, out);
    }
    let mut out = Vec::new();
    // The layout's order: the transformer, the action network, the message network.
    if let Some(t) = &policy.attention {
        linear(&t.embed, grads, &mut out);
        for b in &t.blocks {
            norm(&b.norm1, grads, &mut out);
            for l in [&b.query, &b.key, &b.value, &b.out] {
                linear(l, grads, &mut out);
            }
            norm(&b.norm2, grads, &mut out);
            linear(&b.ff1, grads, &mut out);
            linear(&b.ff2, grads, &mut out);
            if let Some(r) = &b.relation_bias {
                push(r, grads, &mut out);
            }
        }
        norm(&t.norm, grads, &mut out);
    }
    mlp(&policy.main, grads, &mut out);
    if let Some(up) = &policy.up {
        mlp(up, grads, &mut out);
    }
    push(&policy.log_std, grads, &mut out);
    out
}

fn assert_close(what: &str, got: &[f32], want: &[f32]) {
    assert_eq!(got.len(), want.len(), "{what}: lengths");
    let scale = want.iter().fold(0.0f32, |a, b| a.max(b.abs())).max(1e-3);
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= 2e-5 * scale + 1e-6,
            "{what}[{i}]: fused {g} vs burn {w} (scale {scale})"
        );
    }
}

fn check(kind: PolicyKind, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let parents = forests(&mut rng);
    let rows = parents.len();
    let obs: Vec<f32> = (0..rows * OBS)
        .map(|_| rng.random_range(-2.0..2.0))
        .collect();
    let cot: Vec<f32> = (0..rows * 6).map(|_| rng.random_range(-1.0..1.0)).collect();
    let cfg = PolicyConfig {
        hidden: 16,
        layers: 3,
        message_dim: 5,
        ..PolicyConfig::default()
    };
    let ad = cpu().autodiff();
    let policy = Policy::new(kind, &cfg, OBS, LIMBS, seed, &ad).unwrap();
    // The forest's plan: its levels and, for the attention kinds, its assemblies.
    let plan = Forest::from_parents(&parents).unwrap().to_device(&ad);
    let x = Tensor::<2>::from_data(TensorData::new(obs.clone(), [rows, OBS]), &ad);
    let out = policy.forward(x, &plan);
    let c = Tensor::<2>::from_data(TensorData::new(cot.clone(), [rows, 6]), &ad);
    let loss = (out.clone() * c).sum();
    let want_out = out.into_data().try_to_vec::<f32>().unwrap();
    let want_grads = grads_of(&policy, &loss.backward());

    let flat = policy.valid().to_flat();
    let mut ws = Workspace::new();
    let forest = Forest::from_parents(&parents).unwrap();
    let got_out = flat.forward(&obs, &forest, &mut ws).to_vec();
    assert_close(&format!("{kind:?} outputs"), &got_out, &want_out);
    let mut grads = vec![0.0; flat.layout.len];
    flat.backward(&mut ws, &cot, &mut grads);
    assert_close(&format!("{kind:?} gradients"), &grads, &want_grads);
    // Converting back gives the same tensors.
    let again = Policy::from_flat(&flat, &cpu());
    assert_eq!(again.named(), policy.valid().named());
    assert_eq!(again.named(), flat.named());
}

#[test]
fn every_kind_matches_burn_in_outputs_and_gradients() {
    for kind in PolicyKind::ALL {
        for seed in 0..3 {
            check(kind, seed);
        }
    }
}
