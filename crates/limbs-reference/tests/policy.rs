//! Tests of the reference networks: message flow, gradients against finite differences,
//! log-probabilities, named tensors.

use burn::prelude::*;
use limbs_policy::dist::sample;
use limbs_policy::*;
use limbs_reference::dist::log_prob;
use limbs_reference::{cpu, Policy, ToDevice};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const OBS: usize = 8;

fn policy(kind: PolicyKind, device: &Device) -> Policy {
    let cfg = PolicyConfig {
        hidden: 16,
        message_dim: 4,
        ..PolicyConfig::default()
    };
    Policy::new(kind, &cfg, OBS, 5, 7, device).unwrap()
}

fn random_obs(rows: usize, seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..rows * OBS)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect()
}

fn run(p: &Policy, obs: &[f32], parents: &[i32], device: &Device) -> Vec<f32> {
    let plan = LevelPlan::from_parents(parents).to_device(device);
    let x = Tensor::<2>::from_data(TensorData::new(obs.to_vec(), [parents.len(), OBS]), device);
    p.forward(x, &plan).into_data().try_to_vec::<f32>().unwrap()
}

// A chain 0 <- 1 <- 2 (0 is the root), a lone limb 3, and 4 under 0.
const TREE: [i32; 5] = [-1, 0, 1, -1, 0];

#[test]
fn messages_flow_from_descendants_and_not_without_messages() {
    let device = cpu();
    for kind in [
        PolicyKind::Dgn,
        PolicyKind::DgnNoMsg,
        PolicyKind::DgnTopDown,
        PolicyKind::DgnBoth,
    ] {
        let p = policy(kind, &device);
        let obs = random_obs(5, 1);
        let base = run(&p, &obs, &TREE, &device);
        // Perturb the leaf 2's observation: does the root's action change?
        let mut moved = obs.clone();
        for k in 0..OBS {
            moved[2 * OBS + k] += 0.5;
        }
        let after = run(&p, &moved, &TREE, &device);
        let root_change: f32 = (0..OUT_DIM).map(|c| (after[c] - base[c]).abs()).sum();
        let lone_change: f32 = (0..OUT_DIM)
            .map(|c| (after[3 * OUT_DIM + c] - base[3 * OUT_DIM + c]).abs())
            .sum();
        assert_eq!(
            lone_change, 0.0,
            "{kind:?}: another assembly must not hear the leaf"
        );
        match kind {
            PolicyKind::Dgn | PolicyKind::DgnBoth => assert!(
                root_change > 1e-8,
                "{kind:?}: root deaf to its leaf ({root_change})"
            ),
            PolicyKind::DgnNoMsg | PolicyKind::DgnTopDown => {
                assert_eq!(root_change, 0.0, "{kind:?}: root heard its leaf")
            }
            PolicyKind::Monolithic | PolicyKind::Attention | PolicyKind::AttentionGraph => {
                unreachable!("not among the kinds this test runs")
            }
        }
        // Top-down: the leaf hears the root.
        let mut root_moved = obs.clone();
        root_moved[0] += 0.5;
        let after = run(&p, &root_moved, &TREE, &device);
        let leaf_change: f32 = (0..OUT_DIM)
            .map(|c| (after[2 * OUT_DIM + c] - base[2 * OUT_DIM + c]).abs())
            .sum();
        match kind {
            PolicyKind::DgnTopDown | PolicyKind::DgnBoth => assert!(leaf_change > 1e-8, "{kind:?}"),
            _ => assert_eq!(leaf_change, 0.0, "{kind:?}"),
        }
    }
}

/// The same policy with every weight scaled by `k`, so that signals crossing several limbs
/// are large enough for finite differences in f32.
fn amplified(kind: PolicyKind, k: f32, device: &Device) -> Policy {
    let mut p = policy(kind, device);
    let mut t = p.named();
    for x in &mut t {
        if x.name != "log_std" {
            x.data.iter_mut().for_each(|v| *v *= k);
        }
    }
    p.load_named(&t).unwrap();
    p
}

#[test]
fn message_passing_gradients_match_finite_differences() {
    let device = cpu().autodiff();
    for kind in [PolicyKind::Dgn, PolicyKind::DgnTopDown, PolicyKind::DgnBoth] {
        let p = amplified(kind, 2.5, &device);
        let obs = random_obs(5, 2);
        let plan = LevelPlan::from_parents(&TREE).to_device(&device);
        // Loss on the root's outputs only (kind = dgn: leaf inputs reach it through messages)
        // or on the leaf's outputs only (top-down: root inputs reach it through messages).
        let target = if kind == PolicyKind::DgnTopDown { 2 } else { 0 };
        let source = if kind == PolicyKind::DgnTopDown { 0 } else { 2 };
        let weights: Vec<f32> = (0..5 * OUT_DIM)
            .map(|k| {
                if k / OUT_DIM == target {
                    ((k * 7 % 11) as f32 - 5.0) / 5.0
                } else {
                    0.0
                }
            })
            .collect();
        let w = Tensor::<2>::from_data(TensorData::new(weights.clone(), [5, OUT_DIM]), &device);
        let valid = p.valid();
        let loss_of = |o: &[f32]| -> f64 {
            let out = run(&valid, o, &TREE, &cpu());
            out.iter()
                .zip(&weights)
                .map(|(a, b)| (*a as f64) * (*b as f64))
                .sum()
        };
        let x =
            Tensor::<2>::from_data(TensorData::new(obs.clone(), [5, OBS]), &device).require_grad();
        let loss = (p.forward(x.clone(), &plan) * w).sum();
        let grads = loss.backward();
        let g = x
            .grad(&grads)
            .unwrap()
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        let cross = &g[source * OBS..(source + 1) * OBS];
        let scale = cross.iter().fold(0.0f32, |a, b| a.max(b.abs()));
        assert!(
            scale > 1e-3,
            "{kind:?}: no gradient reaches limb {source} ({scale})"
        );
        assert!(
            g[3 * OBS..4 * OBS].iter().all(|&v| v == 0.0),
            "{kind:?}: gradient leaked into another assembly"
        );
        for idx in (source * OBS..(source + 1) * OBS).chain(OBS..2 * OBS) {
            let fd_at = |h: f32| {
                let mut a = obs.clone();
                a[idx] += h;
                let mut b = obs.clone();
                b[idx] -= h;
                (loss_of(&a) - loss_of(&b)) / (2.0 * h as f64)
            };
            // Small enough to stay clear of ReLU kinks (1e-2 crosses some), large enough for f32.
            let fd = fd_at(3e-3);
            let err = (fd - g[idx] as f64).abs();
            assert!(
                err < 0.02 * scale as f64 + 0.05 * fd.abs(),
                "{kind:?} d/dobs[{idx}]: autodiff {} vs finite difference {fd}",
                g[idx]
            );
        }
    }
}

#[test]
fn log_probs_re_evaluated_on_the_stored_graph_equal_sampling_time() {
    let device = cpu();
    let p = policy(PolicyKind::Dgn, &device);
    let obs = random_obs(5, 3);
    let out = run(&p, &obs, &TREE, &device);
    let log_std: [f32; 3] = p
        .log_std
        .val()
        .into_data()
        .try_to_vec::<f32>()
        .unwrap()
        .try_into()
        .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut samples = Vec::new();
    sample(&out, &log_std, false, &mut rng, &mut samples);
    let torque: Vec<f32> = samples.iter().flat_map(|s| s.torque).collect();
    let link: Vec<f32> = samples.iter().map(|s| s.link as u8 as f32).collect();
    let unlink: Vec<f32> = samples.iter().map(|s| s.unlink as u8 as f32).collect();
    let plan = LevelPlan::from_parents(&TREE).to_device(&device);
    let x = Tensor::<2>::from_data(TensorData::new(obs, [5, OBS]), &device);
    let lp = log_prob(
        p.forward(x, &plan),
        p.log_std.val(),
        Tensor::from_data(TensorData::new(torque, [5, 3]), &device),
        Tensor::from_data(TensorData::new(link, [5, 1]), &device),
        Tensor::from_data(TensorData::new(unlink, [5, 1]), &device),
    )
    .into_data()
    .try_to_vec::<f32>()
    .unwrap();
    for (s, l) in samples.iter().zip(&lp) {
        assert!(
            (s.log_prob - l).abs() < 1e-4,
            "sampled {} re-evaluated {l}",
            s.log_prob
        );
    }
}

#[test]
fn save_then_load_gives_identical_outputs() {
    let device = cpu();
    for kind in [PolicyKind::Dgn, PolicyKind::DgnBoth, PolicyKind::Monolithic] {
        let p = policy(kind, &device);
        let tensors = p.named();
        let cfg = PolicyConfig {
            hidden: 16,
            message_dim: 4,
            ..PolicyConfig::default()
        };
        let mut q = Policy::new(kind, &cfg, OBS, 5, 999, &device).unwrap();
        let obs = random_obs(5, 5);
        let parents = if kind == PolicyKind::Monolithic {
            [-1; 5]
        } else {
            TREE
        };
        assert_ne!(
            run(&p, &obs, &parents, &device),
            run(&q, &obs, &parents, &device)
        );
        q.load_named(&tensors).unwrap();
        assert_eq!(
            run(&p, &obs, &parents, &device),
            run(&q, &obs, &parents, &device)
        );
    }
}

#[test]
fn monolithic_emits_one_row_per_limb_and_mixes_all_limbs() {
    let device = cpu();
    let p = policy(PolicyKind::Monolithic, &device);
    let obs = random_obs(10, 6);
    let parents = [-1; 10];
    let base = run(&p, &obs, &parents, &device);
    assert_eq!(base.len(), 10 * OUT_DIM);
    let mut moved = obs.clone();
    moved[4 * OBS] += 0.5; // limb 4 of the first step
    let after = run(&p, &moved, &parents, &device);
    assert!(
        (0..OUT_DIM)
            .map(|c| (after[c] - base[c]).abs())
            .sum::<f32>()
            > 1e-5,
        "limb 0 must see limb 4"
    );
    assert_eq!(
        &after[5 * OUT_DIM..],
        &base[5 * OUT_DIM..],
        "the second step is another sample"
    );
}
