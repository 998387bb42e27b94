//! The fused update against burn's optimiser, and its independence of the thread count.

use std::path::Path;

use burn::grad_clipping::GradientClippingConfig;
use burn::optim::{GradientsParams, RmsPropConfig};
use burn::prelude::*;
use limbs_policy::checkpoint::export_policy;
use limbs_policy::{
    cpu, ActionMode, Agent, FlatPolicy, LevelPlan, Policy, PolicyConfig, PolicyKind,
    RunningMeanStd, Workspace,
};
use limbs_sim::{scenario, VecEnv, OBS_DIM};
use limbs_train::checkpoint::{restore_optimizer, SavedOptimizer};
use limbs_train::optim::RmsProp;
use limbs_train::reward_scale::RewardScaler;
use limbs_train::rollout::{Collector, Rollout};
use limbs_train::{ppo, PpoConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A short real rollout of a fresh `kind` policy in 8 standup arenas.
fn rollout(kind: PolicyKind) -> (FlatPolicy, Rollout) {
    let cfg = scenario::load("standup").unwrap();
    let envs = VecEnv::new(cfg, 8, 3, 1).unwrap();
    let policy = FlatPolicy::from_policy(
        &Policy::new(kind, &PolicyConfig::default(), OBS_DIM, 6, 1, &cpu()).unwrap(),
    );
    let agent = Agent::new(
        policy.clone(),
        RunningMeanStd::new(OBS_DIM),
        ActionMode::Sampled,
    );
    let mut c = Collector::new(envs, agent, RewardScaler::new(48, 0.99), true, 0.99);
    c.collect(20).unwrap();
    (policy, c.collect(24).unwrap())
}

/// One `ppo::update` (learning rate `lr`, shuffle seed 5) of a copy of `policy` on `ro` from a
/// fresh optimiser: the updated policy, the optimiser and the update's stats.
fn updated(
    policy: &FlatPolicy,
    ro: &Rollout,
    cfg: &PpoConfig,
    lr: f64,
    pool: Option<&rayon::ThreadPool>,
) -> (FlatPolicy, RmsProp, ppo::UpdateStats) {
    let mut p = policy.clone();
    let mut optim = RmsProp::new(cfg, &p.layout);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let stats = ppo::update(&mut p, &mut optim, ro, cfg, lr, &mut rng, pool);
    (p, optim, stats)
}

#[test]
fn the_update_is_the_same_bit_for_bit_on_one_thread_and_on_two() {
    for kind in [PolicyKind::Dgn, PolicyKind::DgnBoth, PolicyKind::Monolithic] {
        let (policy, ro) = rollout(kind);
        let cfg = PpoConfig {
            minibatches: 4,
            epochs: 2,
            ..PpoConfig::default()
        };
        let run = |pool: Option<&rayon::ThreadPool>| {
            let (p, optim, stats) = updated(&policy, &ro, &cfg, 3e-4, pool);
            (p.values, optim.square_avg, format!("{stats:?}"))
        };
        let one = run(None);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let two = run(Some(&pool));
        assert_eq!(one, two, "{kind:?}");
        assert_ne!(
            one.0, policy.values,
            "{kind:?}: the update changed the weights"
        );
    }
}

/// Two RMSProp steps of burn's optimiser (momentum 0, per-tensor norm clipping) and of ours
/// from the same gradients: the same weights; and burn's saved record reads back as ours.
#[test]
fn rmsprop_is_burns_and_reads_burns_record() {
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
    let mut flat = FlatPolicy::from_policy(&policy);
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
        flat.forward(&obs, &parents, &mut ws);
        flat.backward(&mut ws, &cot, &mut g);
        ours.step(1e-2, &mut flat.values, &mut g);
        let want = FlatPolicy::from_policy(&policy.valid()).values;
        for (k, (a, b)) in flat.values.iter().zip(&want).enumerate() {
            assert!(
                (a - b).abs() < 1e-5,
                "step {step}, parameter {k}: {a} vs burn {b}"
            );
        }
    }
    let bytes = burn_optim.into_bytes().unwrap().to_vec();
    let mut restored = RmsProp::new(&cfg, &flat.layout);
    restore_optimizer(
        &mut restored,
        &SavedOptimizer::BurnRecord(bytes),
        &policy.valid(),
        Path::new("test"),
    )
    .unwrap();
    for (a, b) in restored.square_avg.iter().zip(&ours.square_avg) {
        assert!((a - b).abs() <= 1e-4 * b.abs() + 1e-9, "{a} vs {b}");
    }
    assert!(restored.square_avg.iter().any(|&v| v > 0.0));
    // A record of another policy's size is refused with the tensor's name.
    let small = RmsProp::new(&cfg, &flat.layout);
    let mut tensors = Vec::new();
    for (name, range, shape) in &flat.layout.tensors {
        tensors.push(limbs_policy::checkpoint::NamedTensor {
            name: name.clone(),
            shape: shape.clone(),
            data: small.square_avg[range.start..range.end - 1].to_vec(),
        });
    }
    let e = restore_optimizer(
        &mut restored,
        &SavedOptimizer::SquareAvg(tensors),
        &policy.valid(),
        Path::new("test"),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("main.layers.0.weight"), "{e}");
    let _ = export_policy(&policy.valid());
}

#[test]
fn a_recycled_rollout_is_refilled_exactly_as_a_fresh_one() {
    let collector = || {
        let envs = VecEnv::new(scenario::load("standup").unwrap(), 4, 9, 1).unwrap();
        let policy = FlatPolicy::from_policy(
            &Policy::new(
                PolicyKind::Dgn,
                &PolicyConfig::default(),
                OBS_DIM,
                6,
                2,
                &cpu(),
            )
            .unwrap(),
        );
        let agent = Agent::new(policy, RunningMeanStd::new(OBS_DIM), ActionMode::Sampled);
        Collector::new(envs, agent, RewardScaler::new(24, 0.99), true, 0.99)
    };
    let (mut a, mut b) = (collector(), collector());
    // `a` hands its first (longer) rollout back; `b` drops its own.
    let first = a.collect(30).unwrap();
    a.recycle(first);
    drop(b.collect(30).unwrap());
    let (ra, rb) = (a.collect(12).unwrap(), b.collect(12).unwrap());
    assert_eq!((ra.steps, ra.envs, ra.limbs), (12, 4, 6));
    assert_eq!(
        ra.obs.len(),
        12 * 4 * 6 * OBS_DIM,
        "no rows left over from the first"
    );
    assert_eq!(ra.obs, rb.obs);
    assert_eq!(ra.parents, rb.parents);
    assert_eq!(ra.torque, rb.torque);
    assert_eq!((&ra.link, &ra.unlink), (&rb.link, &rb.unlink));
    assert_eq!((&ra.log_prob, &ra.value), (&rb.log_prob, &rb.value));
    assert_eq!((&ra.reward, &ra.reset), (&rb.reward, &rb.reset));
    assert_eq!(ra.last_value, rb.last_value);
    assert_eq!(ra.finished.len(), rb.finished.len());
}

/// `ppo.max_log_std` holds the torque log-stds at the bound however hard the entropy bonus
/// pushes; without it they rise past it.
#[test]
fn max_log_std_bounds_the_torque_log_std_after_every_step() {
    let (policy, ro) = rollout(PolicyKind::Dgn);
    let s = policy.layout.log_std;
    let run = |max_log_std: f32| {
        // An entropy bonus far above the default, so that the log-stds rise at once.
        let cfg = PpoConfig {
            minibatches: 4,
            epochs: 2,
            ent_coef: 10.0,
            max_log_std,
            ..PpoConfig::default()
        };
        updated(&policy, &ro, &cfg, 3e-3, None).0.values
    };
    let init = policy.values[s..s + 3].to_vec();
    assert!(
        init.iter().all(|&v| v == -0.5),
        "default init_log_std: {init:?}"
    );
    let free = run(f32::INFINITY);
    assert!(
        free[s..s + 3].iter().all(|&v| v > -0.45),
        "unbounded, the log-stds rise past the bound: {:?}",
        &free[s..s + 3]
    );
    let bounded = run(-0.45);
    assert_eq!(bounded[s..s + 3], [-0.45; 3], "held at the bound");
    // The rest of the first step is the same; later steps see a narrower policy, so only
    // the log-stds are compared exactly and the other weights must simply have moved.
    assert_ne!(bounded[..s], policy.values[..s]);
}
