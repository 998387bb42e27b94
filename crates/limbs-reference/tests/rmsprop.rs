//! RMSProp of the fused update (`limbs_train::optim`) against burn's optimiser.

use std::path::Path;

use burn::grad_clipping::GradientClippingConfig;
use burn::optim::{GradientsParams, RmsPropConfig};
use burn::prelude::*;
use limbs_policy::{LevelPlan, PolicyConfig, PolicyKind, Workspace};
use limbs_reference::{cpu, Policy, ToDevice};
use limbs_sim::Forest;
use limbs_train::checkpoint::{restore_optimizer, SavedOptimizer};
use limbs_train::optim::RmsProp;
use limbs_train::PpoConfig;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Two RMSProp steps of burn's optimiser (momentum 0, per-tensor norm clipping) and of ours
/// from the same gradients: the same weights; and the averages round-trip through a
/// checkpoint's tensors.
#[test]
fn rmsprop_is_burns() {
    let cfg = PpoConfig {
        max_grad_norm: 0.05, // small, so that clipping acts
        ..PpoConfig::default()
    };
    let ad = cpu().autodiff();
    let pc = PolicyConfig {
        hidden: 16,
        layers: 3,
        message_dim: 4,
        ..PolicyConfig::default()
    };
    let mut policy = Policy::new(PolicyKind::Dgn, &pc, 9, 1, 2, &ad).unwrap();
    let mut flat = policy.valid().to_flat();
    let mut burn_optim = RmsPropConfig::new()
        .with_alpha(cfg.rmsprop_alpha)
        .with_epsilon(cfg.rmsprop_eps)
        .with_momentum(0.0)
        .with_grad_clipping(Some(GradientClippingConfig::Norm(cfg.max_grad_norm)))
        .init();
    let mut ours = RmsProp::new(&cfg, &flat.layout);
    let parents = [-1, 0, 1, -1, 3, -1];
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let obs: Vec<f32> = (0..6 * 9).map(|_| rng.random_range(-1.0..1.0)).collect();
    let mut ws = Workspace::new();
    for step in 0..2 {
        let cot: Vec<f32> = (0..6 * 6).map(|_| rng.random_range(-1.0..1.0)).collect();
        // burn
        let plan = LevelPlan::from_parents(&parents).to_device(&ad);
        let x = Tensor::<2>::from_data(TensorData::new(obs.clone(), [6, 9]), &ad);
        let c = Tensor::<2>::from_data(TensorData::new(cot.clone(), [6, 6]), &ad);
        let loss = (policy.forward(x, &plan) * c).sum();
        let grads = GradientsParams::from_grads(loss.backward(), &policy);
        policy = burn_optim.step(1e-2, policy, grads);
        // ours
        let mut g = vec![0.0; flat.layout.len];
        flat.forward(&obs, &Forest::from_parents(&parents).unwrap(), &mut ws);
        flat.backward(&mut ws, &cot, &mut g);
        ours.step(1e-2, &mut flat.values, &mut g);
        let want = policy.valid().to_flat().values;
        for (k, (a, b)) in flat.values.iter().zip(&want).enumerate() {
            assert!(
                (a - b).abs() < 1e-5,
                "step {step}, parameter {k}: {a} vs burn {b}"
            );
        }
    }
    // The averages as a checkpoint holds them read back exactly; burn's own record (what
    // checkpoints before the fused update held) is refused by name, not read as zeros.
    let named = |avg: &[f32], cut: usize| -> Vec<limbs_policy::checkpoint::NamedTensor> {
        flat.layout
            .tensors
            .iter()
            .map(
                |(name, range, shape)| limbs_policy::checkpoint::NamedTensor {
                    name: name.clone(),
                    shape: shape.clone(),
                    data: avg[range.start..range.end - cut].to_vec(),
                },
            )
            .collect()
    };
    let mut restored = RmsProp::new(&cfg, &flat.layout);
    restore_optimizer(
        &mut restored,
        &SavedOptimizer::SquareAvg(named(&ours.square_avg, 0)),
        &flat.layout,
        Path::new("test"),
    )
    .unwrap();
    assert_eq!(restored.square_avg, ours.square_avg);
    assert!(restored.square_avg.iter().any(|&v| v > 0.0));
    let bytes = burn_optim.into_bytes().unwrap().to_vec();
    let e = restore_optimizer(
        &mut restored,
        &SavedOptimizer::BurnRecord(bytes),
        &flat.layout,
        Path::new("test"),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("burn optimiser record"), "{e}");
    // Averages of another policy's size are refused with the tensor's name.
    let e = restore_optimizer(
        &mut restored,
        &SavedOptimizer::SquareAvg(named(&ours.square_avg, 1)),
        &flat.layout,
        Path::new("test"),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("main.layers.0.weight"), "{e}");
}
