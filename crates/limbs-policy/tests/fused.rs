//! The fused networks on their own: initialisation, checkpoint tensors and buffer reuse
//! (their outputs and gradients against burn's autodiff: `limbs-reference`'s tests).

use limbs_policy::checkpoint::NamedTensor;
use limbs_policy::{FlatPolicy, PolicyConfig, PolicyKind, Workspace};
use limbs_sim::Forest;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const OBS: usize = 11;
const ENVS: usize = 7;
const LIMBS: usize = 6;

/// Batch-wide parents of `ENVS` arenas of `LIMBS` limbs: a random forest per arena.
fn forests(rng: &mut ChaCha8Rng) -> Vec<i32> {
    let mut parents = Vec::new();
    for e in 0..ENVS {
        for i in 0..LIMBS {
            let base = (e * LIMBS) as i32;
            let p = if i == 0 || rng.random::<f32>() < 0.3 {
                -1
            } else {
                rng.random_range(0..i) as i32
            };
            parents.push(if p < 0 { -1 } else { base + p });
        }
    }
    parents
}

const KINDS: [PolicyKind; 5] = [
    PolicyKind::Dgn,
    PolicyKind::DgnNoMsg,
    PolicyKind::DgnTopDown,
    PolicyKind::DgnBoth,
    PolicyKind::Monolithic,
];

/// A fresh policy: every tensor in the checkpoint's order and shape, PyTorch's
/// U(±1/√fan_in) draws (10x smaller in the action and value columns of the last layer),
/// the configured output biases and log-stds; the same seed gives the same bits, another
/// seed other weights.
#[test]
fn a_fresh_policy_has_the_checkpoint_layout_and_the_configured_initialisation() {
    let cfg = PolicyConfig {
        hidden: 16,
        layers: 3,
        message_dim: 5,
        ..PolicyConfig::default()
    };
    for kind in KINDS {
        let p = FlatPolicy::new(kind, &cfg, OBS, LIMBS, 3).unwrap();
        let names: Vec<&str> = p
            .layout
            .tensors
            .iter()
            .map(|(n, _, _)| n.as_str())
            .collect();
        let mut want = Vec::new();
        for net in ["main", "up"] {
            if net == "up" && kind != PolicyKind::DgnBoth {
                continue;
            }
            for k in 0..3 {
                want.push(format!("{net}.layers.{k}.weight"));
                want.push(format!("{net}.layers.{k}.bias"));
            }
        }
        want.push("log_std".into());
        assert_eq!(names, want, "{kind:?}");
        let first = &p.layout.main.layers[0];
        let bound = 1.0 / (first.fan_in as f32).sqrt();
        let w = &p.values[first.weight..first.weight + first.fan_in * first.fan_out];
        assert!(w.iter().all(|v| v.abs() < bound) && w.iter().any(|v| v.abs() > bound / 2.0));
        let last = p.layout.main.layers.last().unwrap();
        let rows = if kind == PolicyKind::Monolithic {
            LIMBS
        } else {
            1
        };
        let b = &p.values[last.bias..last.bias + last.fan_out];
        for r in 0..rows {
            assert_eq!(
                b[r * 6..r * 6 + 6],
                [0.0, 0.0, 0.0, 0.0, -3.0, 0.0],
                "{kind:?}"
            );
        }
        let head = 1.0 / (last.fan_in as f32).sqrt() * 0.1;
        let lw = &p.values[last.weight..last.weight + last.fan_in * last.fan_out];
        assert!(lw
            .chunks(last.fan_out)
            .all(|row| row[..6 * rows].iter().all(|v| v.abs() < head)));
        assert_eq!(p.log_std(), [-0.5; 3]);
        assert_eq!(p, FlatPolicy::new(kind, &cfg, OBS, LIMBS, 3).unwrap());
        assert_ne!(
            p.values,
            FlatPolicy::new(kind, &cfg, OBS, LIMBS, 4).unwrap().values
        );
    }
    let e = FlatPolicy::new(PolicyKind::Monolithic, &cfg, OBS, 0, 0).unwrap_err();
    assert!(e.to_string().contains("num_limbs"), "{e}");
}

/// A policy's named tensors load back into the same bits; a missing tensor, a wrong shape
/// or a non-finite value is an error naming the tensor.
#[test]
fn named_tensors_round_trip_and_bad_ones_are_named() {
    let cfg = PolicyConfig::default();
    for kind in KINDS {
        let p = FlatPolicy::new(kind, &cfg, OBS, LIMBS, 1).unwrap();
        let named = p.named();
        let back = FlatPolicy::from_named(kind, &cfg, OBS, LIMBS, &named).unwrap();
        assert_eq!(back, p);
        let without: Vec<NamedTensor> = named[1..].to_vec();
        let e = FlatPolicy::from_named(kind, &cfg, OBS, LIMBS, &without).unwrap_err();
        assert!(
            e.to_string()
                .contains("missing tensor `main.layers.0.weight`"),
            "{e}"
        );
        let mut bent = named.clone();
        bent[1].shape = vec![bent[1].data.len() - 1];
        bent[1].data.pop();
        let e = FlatPolicy::from_named(kind, &cfg, OBS, LIMBS, &bent).unwrap_err();
        assert!(
            e.to_string().contains("`main.layers.0.bias` has shape"),
            "{e}"
        );
        let mut nan = named.clone();
        nan.last_mut().unwrap().data[0] = f32::NAN;
        let e = FlatPolicy::from_named(kind, &cfg, OBS, LIMBS, &nan).unwrap_err();
        assert!(e.to_string().contains("`log_std` holds NaN"), "{e}");
    }
}

#[test]
fn a_workspace_is_reused_across_batches_of_different_shapes() {
    let cfg = PolicyConfig::default();
    let flat = FlatPolicy::new(PolicyKind::Dgn, &cfg, OBS, 1, 0).unwrap();
    let mut ws = Workspace::new();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let big = forests(&mut rng);
    let obs: Vec<f32> = (0..big.len() * OBS).map(|_| rng.random()).collect();
    let big = Forest::from_parents(&big).unwrap();
    let first = flat.forward(&obs, &big, &mut ws).to_vec();
    // A smaller batch in between, then the first again: the same outputs bit for bit.
    let chain = Forest::from_parents(&[-1, 0, 1]).unwrap();
    flat.forward(&obs[..3 * OBS], &chain, &mut ws);
    assert_eq!(flat.forward(&obs, &big, &mut ws), &first[..]);
    assert_eq!(flat.forward(&[], &Forest::new(), &mut ws), &[] as &[f32]);
}
