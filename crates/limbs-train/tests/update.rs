//! The PPO update over the fused networks: its independence of the thread count, rollouts
//! recycled between updates, and the torque log-std bound.

use limbs_policy::{ActionMode, Agent, FlatPolicy, PolicyConfig, PolicyKind, RunningMeanStd};
use limbs_sim::{scenario, VecEnv, OBS_DIM};
use limbs_train::optim::RmsProp;
use limbs_train::reward_scale::RewardScaler;
use limbs_train::rollout::{Collector, Rollout};
use limbs_train::{ppo, PpoConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A short real rollout of a fresh `kind` policy in 8 standup arenas.
fn rollout(kind: PolicyKind) -> (FlatPolicy, Rollout) {
    let cfg = scenario::load("standup").unwrap();
    let envs = VecEnv::new(cfg, 8, 3, 1).unwrap();
    let policy = FlatPolicy::new(kind, &PolicyConfig::default(), OBS_DIM, 6, 1).unwrap();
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

#[test]
fn a_recycled_rollout_is_refilled_exactly_as_a_fresh_one() {
    let collector = || {
        let envs = VecEnv::new(scenario::load("standup").unwrap(), 4, 9, 1).unwrap();
        let policy =
            FlatPolicy::new(PolicyKind::Dgn, &PolicyConfig::default(), OBS_DIM, 6, 2).unwrap();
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
        ra.transitions.obs.len(),
        12 * 4 * 6 * OBS_DIM,
        "no rows left over from the first"
    );
    assert_eq!(ra.transitions, rb.transitions);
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
