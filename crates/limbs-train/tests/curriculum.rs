//! The training start curricula on real arenas: chain starts that may come apart, and chain
//! starts at a stage of the scripted raise, replayable from the arena's seed.

use limbs_sim::{Env, EnvConfig, LimbAction};
use limbs_train::curriculum::start_for;

fn flat(n: usize) -> EnvConfig {
    let mut c = EnvConfig::default();
    c.episode.num_limbs = n;
    c
}

fn idle(n: usize) -> Vec<LimbAction> {
    vec![LimbAction::default(); n]
}

fn dist(a: [f32; 3], b: [f32; 3]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// An arena of `cfg` that starts its episodes as `cfg`'s curriculum says.
fn arena(cfg: &EnvConfig, seed: u64) -> limbs_sim::SimResult<Env> {
    Env::with_start(cfg.clone(), seed, start_for(cfg))
}

#[test]
fn start_as_chain_starts_dynamic_episodes_linked_and_lets_them_unlink() {
    let mut cfg = flat(4);
    cfg.episode.start_as_chain = 1.0;
    let mut env = arena(&cfg, 3).unwrap();
    for k in 1..4 {
        assert_eq!(env.graph().parent(k), Some(k - 1), "limb {k} starts docked");
    }
    // The chain holds (locked ball joints: each child end at its parent's parent end) ...
    for _ in 0..20 {
        env.step(&idle(4)).unwrap();
    }
    for k in 1..4 {
        let s = env.limb_states();
        let gap = dist(s[k].child_end, s[k - 1].parent_end);
        assert!(
            gap < 0.02,
            "limb {k}'s child end is {gap} m from its parent's parent end"
        );
    }
    // ... and, the body being dynamic, a limb may leave it.
    let mut a = idle(4);
    a[2].unlink = true;
    env.step(&a).unwrap();
    assert_eq!(env.graph().parent(2), None);
    assert_eq!(env.graph().parent(3), Some(2));

    // A probability of one half: both starts occur, in the same order for the same seed.
    cfg.episode.start_as_chain = 0.5;
    let starts = |seed| {
        let mut env = arena(&cfg, seed).unwrap();
        (0..40)
            .map(|_| {
                env.reset(None);
                env.graph().parent(1).is_some()
            })
            .collect::<Vec<bool>>()
    };
    let first = starts(7);
    assert_eq!(first, starts(7));
    let linked = first.iter().filter(|&&b| b).count();
    assert!(
        (8..=32).contains(&linked),
        "{linked} of 40 episodes started linked"
    );

    // Out of range: an error naming the field.
    cfg.episode.start_as_chain = 1.5;
    let err = arena(&cfg, 0).err().expect("rejected").to_string();
    assert!(err.contains("episode.start_as_chain"), "{err}");
}

#[test]
fn start_raise_steps_starts_chains_at_a_stage_of_the_scripted_raise() {
    // The highest point of the arena (m) and the episode's bookkeeping right after a reset.
    let start = |env: &Env| {
        let top = env
            .limb_states()
            .iter()
            .map(|s| s.position[2] + 0.5 * s.axis()[2].abs())
            .fold(f32::MIN, f32::max);
        (
            top,
            env.episode_stats().length,
            env.rewards().iter().any(|&r| r != 0.0),
        )
    };
    let mut cfg = flat(6);
    cfg.episode.start_as_chain = 1.0;
    // Without it every chain starts lying.
    let mut env = arena(&cfg, 5).unwrap();
    for _ in 0..10 {
        env.reset(None);
        assert!(
            start(&env).0 < 0.3,
            "a lying chain's top is {} m",
            start(&env).0
        );
    }
    // With it the chain starts somewhere between lying and standing, never inside an
    // episode's bookkeeping, and the same seed draws the same stages.
    cfg.episode.start_raise_steps = 300;
    let tops = |cfg: &EnvConfig, seed| {
        let mut env = arena(cfg, seed).unwrap();
        (0..12)
            .map(|_| {
                env.reset(None);
                let (top, length, rewarded) = start(&env);
                assert_eq!(length, 0, "the raise's steps are not the episode's");
                assert!(!rewarded, "no reward before the first step");
                for k in 1..6 {
                    assert_eq!(env.graph().parent(k), Some(k - 1), "limb {k} still docked");
                }
                top
            })
            .collect::<Vec<f32>>()
    };
    let first = tops(&cfg, 5);
    assert_eq!(first, tops(&cfg, 5));
    let lying = first.iter().filter(|&&t| t < 0.5).count();
    let tall = first.iter().filter(|&&t| t > 3.0).count();
    assert!(lying < 12 && tall > 0, "tops after the raise: {first:?}");
    // An episode shorter than the raise does not cut the raise short.
    cfg.episode.max_steps = 10;
    assert_eq!(tops(&cfg, 5), first);
    cfg.episode.max_steps = EnvConfig::default().episode.max_steps;
    // The episode goes on from there as usual.
    let mut env = arena(&cfg, 5).unwrap();
    let out = env.step(&idle(6)).unwrap();
    assert!(!out.terminated && !out.truncated);
    assert_eq!(env.episode_stats().length, 1);

    // Out of range, or with several chains: errors naming the field.
    cfg.episode.start_raise_steps = 6000;
    let err = arena(&cfg, 0).err().expect("rejected").to_string();
    assert!(
        err.contains("episode.start_raise_steps") && err.contains("5000"),
        "{err}"
    );
    cfg.episode.start_raise_steps = 100;
    cfg.episode.chain_length = 2;
    let err = arena(&cfg, 0).err().expect("rejected").to_string();
    assert!(
        err.contains("episode.start_raise_steps") && err.contains("chain_length"),
        "{err}"
    );
}
