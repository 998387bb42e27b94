//! Physics tests of the arena: each asserts a measurable physical fact.

use limbs_sim::controllers::{run_episode, Controller, RandomController, UprightController};
use limbs_sim::obs::{self, OBS_DIM};
use limbs_sim::*;

const UPRIGHT: [f32; 4] = [0.0, 0.0, 0.0, 1.0];

/// Quaternion turning local +Z onto world +X (a limb lying along +X, parent end forward).
fn along_x() -> [f32; 4] {
    let h = std::f32::consts::FRAC_1_SQRT_2;
    [0.0, h, 0.0, h]
}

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

#[test]
fn free_fall_matches_half_g_t_squared() {
    let mut env = Env::new(flat(1), 0).unwrap();
    env.place_limb(0, [0.0, 0.0, 20.0], along_x(), [0.0; 3])
        .unwrap();
    let steps = 50; // 1 s
    for _ in 0..steps {
        env.step(&idle(1)).unwrap();
    }
    let t = steps as f32 * 0.02;
    let fallen = 20.0 - env.limb_states()[0].position[2];
    let expected = 0.5 * 9.81 * t * t;
    // Semi-implicit Euler over 4 substeps per 0.02 s step is within g·t·h/2 ≈ 0.025 m.
    assert!(
        (fallen - expected).abs() < 0.03,
        "fell {fallen} m, expected {expected} m"
    );
    let vz = env.limb_states()[0].linear_velocity[2];
    assert!((vz + 9.81 * t).abs() < 0.01, "vz {vz}");
}

#[test]
fn limb_at_rest_on_flat_ground_stays_at_rest() {
    let mut env = Env::new(flat(1), 0).unwrap();
    env.place_limb(0, [0.0, 0.0, 0.1], along_x(), [0.0; 3])
        .unwrap();
    for _ in 0..50 {
        env.step(&idle(1)).unwrap();
    }
    let start = env.limb_states()[0];
    for _ in 0..500 {
        env.step(&idle(1)).unwrap();
    }
    let end = env.limb_states()[0];
    assert!(
        dist(start.position, end.position) < 1e-3,
        "drifted {:?} -> {:?}",
        start.position,
        end.position
    );
    let v = end.linear_velocity;
    assert!((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt() < 1e-2);
    // Resting on its side: the centre sits one radius above the ground, both ends touch it.
    assert!(
        (end.position[2] - 0.1).abs() < 5e-3,
        "z {}",
        end.position[2]
    );
    assert_eq!(env.touches()[0], [Touch::Floor, Touch::Floor]);
    let o = &env.observations()[..OBS_DIM];
    assert_eq!(
        &o[obs::PARENT_TOUCH..obs::PARENT_TOUCH + 3],
        &[1.0, 0.0, 0.0]
    );
}

/// X distance (m) and final X velocity (m/s) of a limb sliding along +X at 2 m/s for 1 s
/// on the pit floor beyond the grid, with the pit floor's friction factor `factor`.
fn slide_on_pit_floor(factor: f32) -> (f32, f32) {
    let mut c = flat(1);
    c.terrain.pit_friction_factor = factor;
    let mut env = Env::new(c, 0).unwrap();
    let t = env.terrain();
    let (x0, z) = (t.x_max() + 5.0, t.pit_floor + 0.1 + 0.002);
    env.place_limb(0, [x0, 0.0, z], along_x(), [2.0, 0.0, 0.0])
        .unwrap();
    for _ in 0..50 {
        env.step(&idle(1)).unwrap();
    }
    let s = env.limb_states()[0];
    (s.position[0] - x0, s.linear_velocity[0])
}

#[test]
fn a_frictionless_pit_floor_keeps_a_sliding_limbs_momentum() {
    // World friction 0.6 stops a 2 m/s slide within 2 / (0.6 g) = 0.34 s, after 0.34 m.
    let (dx, vx) = slide_on_pit_floor(1.0);
    assert!(dx < 0.5 && vx.abs() < 0.05, "dx {dx} m, vx {vx} m/s");
    // On ice nothing slows it: 2 m in 1 s.
    let (dx, vx) = slide_on_pit_floor(0.0);
    assert!(
        (dx - 2.0).abs() < 0.05 && (vx - 2.0).abs() < 0.02,
        "dx {dx} m, vx {vx} m/s"
    );
}

#[test]
fn touch_reports_nothing_in_the_air_and_limb_on_contact() {
    let mut env = Env::new(flat(2), 0).unwrap();
    env.place_limb(0, [0.0, 0.0, 5.0], along_x(), [0.0; 3])
        .unwrap();
    env.place_limb(1, [0.0, 3.0, 0.1], along_x(), [0.0; 3])
        .unwrap();
    assert_eq!(env.touches()[0], [Touch::Nothing, Touch::Nothing]);
    // Limb 0 upright with its child end resting on limb 1's middle.
    env.place_limb(0, [0.0, 3.0, 0.2 + 0.5 + 0.005], UPRIGHT, [0.0; 3])
        .unwrap();
    assert_eq!(env.touches()[0], [Touch::Nothing, Touch::Limb]);
}

/// Two limbs lying along +X on one line; limb 1's child end `gap` metres ahead of limb 0's parent end.
fn pair_with_gap(gap: f32) -> Env {
    let mut env = Env::new(flat(2), 0).unwrap();
    env.place_limb(0, [0.0, 0.0, 0.1], along_x(), [0.0; 3])
        .unwrap();
    env.place_limb(1, [1.0 + gap, 0.0, 0.1], along_x(), [0.0; 3])
        .unwrap();
    env
}

fn link_request(n: usize, who: usize) -> Vec<LimbAction> {
    let mut a = idle(n);
    a[who].link = true;
    a
}

#[test]
fn link_docks_only_within_magnet_range() {
    let mut env = pair_with_gap(1.2);
    // The sensor sees the candidate: the vector from the parent end to the child end.
    let o = &env.observations()[..OBS_DIM];
    assert_eq!(o[obs::LINK_TARGET_FOUND], 1.0);
    assert!(
        (o[obs::LINK_TARGET] - 1.2).abs() < 1e-3,
        "{}",
        o[obs::LINK_TARGET]
    );
    env.step(&link_request(2, 0)).unwrap();
    assert_eq!(env.graph().parent(1), Some(0));
    assert!(env.is_docking(1));

    let mut env = pair_with_gap(1.45);
    assert_eq!(env.observations()[obs::LINK_TARGET_FOUND], 0.0);
    env.step(&link_request(2, 0)).unwrap();
    assert_eq!(
        env.graph().parent(1),
        None,
        "1.45 m is beyond 1.33 limb lengths"
    );
}

/// Limb 0 along +X; limb 1's child end 0.4 m ahead of limb 0's parent end, limb 2's (lying
/// along +Y) 0.5 m beside it: both within the magnet's range.
fn two_candidates(max_children: u32) -> Env {
    let mut c = flat(3);
    c.limb.max_children = max_children;
    let mut env = Env::new(c, 0).unwrap();
    let h = std::f32::consts::FRAC_1_SQRT_2;
    env.place_limb(0, [0.0, 0.0, 0.1], along_x(), [0.0; 3])
        .unwrap();
    env.place_limb(1, [1.4, 0.0, 0.1], along_x(), [0.0; 3])
        .unwrap();
    env.place_limb(2, [0.5, 1.0, 0.1], [-h, 0.0, 0.0, h], [0.0; 3])
        .unwrap();
    env
}

#[test]
fn max_children_caps_what_one_parent_end_holds() {
    // Any number (0, the paper's rule): a second link docks the second candidate.
    let mut env = two_candidates(0);
    env.step(&link_request(3, 0)).unwrap();
    assert_eq!(env.graph().parent(1), Some(0));
    assert_eq!(env.observations()[obs::LINK_TARGET_FOUND], 1.0);
    env.step(&link_request(3, 0)).unwrap();
    assert_eq!(env.graph().parent(2), Some(0));

    // At most one: the sensor goes blank once the parent end is taken and the link is ignored.
    let mut env = two_candidates(1);
    env.step(&link_request(3, 0)).unwrap();
    assert_eq!(env.graph().parent(1), Some(0));
    assert_eq!(env.observations()[obs::LINK_TARGET_FOUND], 0.0);
    env.step(&link_request(3, 0)).unwrap();
    assert_eq!(
        env.graph().parent(2),
        None,
        "limb 0 already holds one child"
    );
    // Released, it may link again.
    let mut a = idle(3);
    a[1].unlink = true;
    env.step(&a).unwrap();
    assert_eq!(env.graph().parent(1), None);
    assert_eq!(env.observations()[obs::LINK_TARGET_FOUND], 1.0);
}

#[test]
fn docking_pulls_the_child_end_in_without_throwing_it() {
    let mut env = pair_with_gap(1.0);
    env.step(&link_request(2, 0)).unwrap();
    let mut top_speed = 0.0f32;
    for _ in 0..60 {
        env.step(&idle(2)).unwrap();
        for s in env.limb_states() {
            let v = s.linear_velocity;
            top_speed = top_speed.max((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt());
        }
    }
    assert!(!env.is_docking(1));
    let s = env.limb_states();
    let gap = dist(s[0].parent_end, s[1].child_end);
    assert!(gap < 0.01, "ends {gap} m apart after docking");
    assert!(top_speed < 5.0, "docking threw a limb at {top_speed} m/s");
}

#[test]
fn link_never_forms_a_cycle() {
    let mut env = pair_with_gap(0.5);
    env.step(&link_request(2, 0)).unwrap();
    assert_eq!(env.graph().parent(1), Some(0));
    for _ in 0..40 {
        env.step(&idle(2)).unwrap();
    }
    // Limb 0's child end is free and near limb 1's parent end? Not necessarily, so put it there.
    // Whatever the geometry, 1 may not adopt 0: they are one assembly.
    for _ in 0..20 {
        env.step(&link_request(2, 1)).unwrap();
        assert_eq!(env.graph().parent(0), None);
        assert_eq!(env.graph().parent(1), Some(0));
    }
    // A random storm of link/unlink requests keeps the graph a forest.
    let mut cfg = flat(12);
    cfg.episode.spawn_spacing = 0.8;
    let mut env = Env::new(cfg, 5).unwrap();
    let mut ctl = RandomController::new(9);
    ctl.p_link = 0.5;
    let mut actions = idle(12);
    let mut max_size = 0;
    for _ in 0..600 {
        ctl.act(&env, &mut actions);
        env.step(&actions).unwrap();
        let g = env.graph();
        for i in 0..12 {
            let mut k = i;
            let mut hops = 0;
            while let Some(p) = g.parent(k) {
                k = p;
                hops += 1;
                assert!(hops <= 12, "cycle through limb {i}");
            }
            assert_eq!(k, g.root(i));
        }
        max_size = max_size.max(g.max_assembly_size());
    }
    assert!(
        max_size >= 3,
        "random linking should build assemblies, got {max_size}"
    );
}

#[test]
fn docked_ends_stay_within_millimetres_under_random_torques() {
    let mut cfg = flat(6);
    cfg.episode.morphology = Morphology::Chain;
    let mut env = Env::new(cfg, 3).unwrap();
    let mut ctl = RandomController::new(4);
    let mut actions = idle(6);
    let (mut sum, mut count, mut worst) = (0.0f64, 0usize, 0.0f32);
    for _ in 0..1500 {
        ctl.act(&env, &mut actions);
        env.step(&actions).unwrap();
        let s = env.limb_states();
        for k in 1..6 {
            assert_eq!(env.graph().parent(k), Some(k - 1), "chain must stay linked");
            let d = dist(s[k - 1].parent_end, s[k].child_end);
            sum += d as f64;
            count += 1;
            worst = worst.max(d);
        }
    }
    let mean = sum / count as f64;
    assert!(mean < 0.005, "mean joint gap {mean} m");
    assert!(worst < 0.1, "worst joint gap {worst} m");
}

#[test]
fn unlink_frees_the_child() {
    let mut env = pair_with_gap(0.3);
    env.step(&link_request(2, 0)).unwrap();
    for _ in 0..40 {
        env.step(&idle(2)).unwrap();
    }
    assert_eq!(env.graph().parent(1), Some(0));
    let mut a = idle(2);
    a[1].unlink = true;
    env.step(&a).unwrap();
    assert_eq!(env.graph().parent(1), None);
    assert_eq!(env.graph().num_assemblies(), 2);
    // Freed, limb 1 can be spun away from limb 0's end by its own torque.
    let mut spin = idle(2);
    spin[1].torque = [1.0, 0.0, 0.0];
    for _ in 0..50 {
        env.step(&spin).unwrap();
    }
    let s = env.limb_states();
    assert!(dist(s[0].parent_end, s[1].child_end) > 0.2);
}

#[test]
fn joint_actuation_needs_a_parent_to_push_against() {
    let spin = |actuation: Actuation| {
        let mut cfg = flat(1);
        cfg.limb.actuation = actuation;
        let mut env = Env::new(cfg, 0).unwrap();
        env.place_limb(0, [0.0, 0.0, 10.0], along_x(), [0.0; 3])
            .unwrap();
        let a = [LimbAction {
            torque: [1.0, 0.0, 0.0],
            ..Default::default()
        }];
        for _ in 0..5 {
            env.step(&a).unwrap();
        }
        let w = env.limb_states()[0].angular_velocity;
        (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt()
    };
    assert!(spin(Actuation::SelfTorque) > 1.0);
    assert!(spin(Actuation::Joint) < 1e-4);
}

#[test]
fn height_grid_matches_the_tile_array() {
    let cfg = scenario::load("locomotion-bimodal").unwrap();
    let spacing = cfg.limb.height_grid_spacing;
    let env = Env::new(cfg, 11).unwrap();
    let t = env.terrain();
    for (i, s) in env.limb_states().iter().enumerate() {
        let grid = &env.observations()[i * OBS_DIM + obs::HEIGHT_GRID..(i + 1) * OBS_DIM];
        for r in 0..9 {
            for c in 0..9 {
                let x = s.position[0] + (c as f32 - 4.0) * spacing;
                let y = s.position[1] + (r as f32 - 4.0) * spacing;
                let (ix, iy) = t.tile_at(x, y).unwrap();
                let tile = t.heights[iy * t.tiles_x + ix].unwrap_or(t.pit_floor);
                assert_eq!(grid[r * 9 + c], tile);
            }
        }
    }
}

#[test]
fn every_scenario_survives_10k_random_steps_with_12_limbs() {
    for name in scenario::names() {
        let mut cfg = scenario::load(name).unwrap();
        cfg.episode.num_limbs = 12;
        let mut env = Env::new(cfg, 42).unwrap();
        let mut ctl = RandomController::new(7);
        let mut actions = idle(12);
        let t = env.terrain().clone();
        for step in 0..10_000 {
            ctl.act(&env, &mut actions);
            let o = env.step(&actions).unwrap();
            assert!(!o.unstable, "{name}: guard rails fired at step {step}");
            assert!(
                env.observations().iter().all(|v| v.is_finite()),
                "{name}: non-finite observation"
            );
            assert!(
                env.rewards().iter().all(|v| v.is_finite()),
                "{name}: non-finite reward"
            );
            for s in env.limb_states() {
                let [x, y, z] = s.position;
                assert!(
                    x > t.x_min - 60.0
                        && x < t.x_max() + 60.0
                        && y.abs() < -t.y_min + 60.0
                        && z > t.pit_floor - 1.0,
                    "{name}: limb left the world at {:?}",
                    s.position
                );
            }
            if o.truncated {
                env.reset(None);
            }
        }
    }
}

fn trajectory(seed: u64, steps: usize) -> Vec<u32> {
    let cfg = scenario::load("standup-wind").unwrap();
    let mut env = Env::new(cfg, seed).unwrap();
    let mut ctl = RandomController::new(seed);
    let mut actions = idle(env.num_limbs());
    let mut bits = Vec::new();
    for _ in 0..steps {
        ctl.act(&env, &mut actions);
        env.step(&actions).unwrap();
        bits.extend(env.observations().iter().map(|v| v.to_bits()));
        bits.extend(env.rewards().iter().map(|v| v.to_bits()));
    }
    bits
}

#[test]
fn same_seed_and_actions_give_bit_identical_trajectories() {
    let a = trajectory(17, 400);
    assert_eq!(a, trajectory(17, 400));
    assert_ne!(a, trajectory(18, 400));
    // reset(Some(seed)) replays an episode exactly, whatever ran before.
    let cfg = scenario::load("locomotion").unwrap();
    let mut env = Env::new(cfg, 1).unwrap();
    let run = |env: &mut Env| {
        env.reset(Some(99));
        let mut ctl = RandomController::new(5);
        let mut actions = idle(6);
        let mut out = Vec::new();
        for _ in 0..200 {
            ctl.act(env, &mut actions);
            env.step(&actions).unwrap();
            out.extend(env.observations().iter().map(|v| v.to_bits()));
        }
        out
    };
    let first = run(&mut env);
    assert_eq!(first, run(&mut env));
}

/// A batch's trajectory does not depend on its thread count, on whether it is stepped from
/// inside its pool (the trainer's loop) or beside it (the caller stepping one share, as from
/// Python or `limbs bench`), on shares of unequal size (5 arenas on 2 or 3 threads), or on
/// lingering threads; short episodes put next-step resets inside the shares.
#[test]
fn vec_env_is_identical_for_any_thread_count_inside_or_beside_its_pool() {
    let mut cfg = scenario::load("standup").unwrap();
    cfg.episode.max_steps = 37;
    let roll = |threads: usize, linger_us: u64, inside: bool| {
        let mut v = VecEnv::new(cfg.clone(), 5, 3, threads)
            .unwrap()
            .with_autoreset(Autoreset::NextStep)
            .with_linger(std::time::Duration::from_micros(linger_us));
        let mut ctl = RandomController::new(1);
        let mut actions = idle(5 * 6);
        let mut out = Vec::new();
        let mut go = |v: &mut VecEnv| {
            for _ in 0..100 {
                for (e, chunk) in actions.chunks_mut(6).enumerate() {
                    ctl.act(&v.envs()[e], chunk);
                }
                v.step(&actions).unwrap();
                out.extend(v.observations().iter().map(|x| x.to_bits()));
                out.extend(v.rewards().iter().map(|x| x.to_bits()));
                out.extend(v.outcomes().iter().map(|o| o.truncated as u32));
            }
        };
        match v.thread_pool().filter(|_| inside) {
            Some(pool) => pool.install(|| go(&mut v)),
            None => go(&mut v),
        }
        out
    };
    let one = roll(1, 0, false);
    for threads in [2, 3] {
        assert_eq!(one, roll(threads, 0, false), "{threads} threads, beside");
        assert_eq!(one, roll(threads, 0, true), "{threads} threads, inside");
    }
    // Threads kept awake between steps (the Python vector env's default) change nothing.
    assert_eq!(one, roll(2, 2000, false));
}

/// `stop_lingering` sends the threads kept spinning after a step back to the pool at once:
/// a job that needs every thread of the pool runs long before their linger would end.
#[test]
fn stop_lingering_frees_the_spinning_threads() {
    let cfg = scenario::load("standup").unwrap();
    let linger = std::time::Duration::from_secs(30);
    let mut v = VecEnv::new(cfg, 2, 0, 2).unwrap().with_linger(linger);
    let pool = v.thread_pool().unwrap();
    let actions = idle(12);
    // Stepped inside its pool (as the trainer does): the other thread lingers after it.
    pool.install(|| v.step(&actions)).unwrap();
    let t = std::time::Instant::now();
    v.stop_lingering();
    // A broadcast runs on every thread of the pool, so it waits for the spinner.
    pool.broadcast(|_| ());
    assert!(
        t.elapsed() < linger / 3,
        "the spinning thread was not freed: {:?}",
        t.elapsed()
    );
}

#[test]
fn vec_env_auto_resets_and_keeps_the_final_observation() {
    let mut cfg = scenario::load("standup").unwrap();
    cfg.episode.max_steps = 10;
    let mut v = VecEnv::new(cfg, 2, 0, 1).unwrap();
    let actions = idle(12);
    for _ in 0..9 {
        v.step(&actions).unwrap();
        assert!(v.outcomes().iter().all(|o| !o.truncated));
    }
    let before_last: Vec<f32> = v.observations().to_vec();
    v.step(&actions).unwrap();
    assert!(v.outcomes().iter().all(|o| o.truncated && !o.terminated));
    let done = v.finished_episodes();
    assert_eq!(done.len(), 2);
    assert!(done.iter().all(|d| d.stats.length == 10));
    // The final observation is the continuation of the episode, not the new first one.
    let fin = v.final_observations();
    let moved = (0..before_last.len()).any(|k| fin[k] != v.observations()[k]);
    assert!(moved, "final and reset observations must differ");
}

/// Gymnasium's next-step mode: the ending step returns the final observation, the next
/// one resets instead of stepping (reward 0, flags false), and the new episode is the one
/// the same-step batch starts.
#[test]
fn vec_env_next_step_autoreset_returns_the_final_observation_then_resets() {
    let mut cfg = scenario::load("standup").unwrap();
    cfg.episode.max_steps = 5;
    let mut same = VecEnv::new(cfg.clone(), 2, 7, 1).unwrap();
    let mut next = VecEnv::new(cfg, 2, 7, 2)
        .unwrap()
        .with_autoreset(Autoreset::NextStep);
    let mut ctl = RandomController::new(4);
    let mut actions = idle(12);
    for _ in 0..5 {
        for (e, chunk) in actions.chunks_mut(6).enumerate() {
            ctl.act(&same.envs()[e], chunk);
        }
        same.step(&actions).unwrap();
        next.step(&actions).unwrap();
    }
    assert!(next.outcomes().iter().all(|o| o.truncated));
    assert_eq!(next.observations(), next.final_observations());
    assert_eq!(next.final_observations(), same.final_observations());
    assert_eq!(next.finished_episodes().len(), 2);
    // The reset step: actions ignored (even wild ones), reward 0, flags false.
    let wild = vec![
        LimbAction {
            torque: [1.0, -1.0, 1.0],
            link: true,
            unlink: false,
        };
        12
    ];
    next.step(&wild).unwrap();
    assert!(next
        .outcomes()
        .iter()
        .all(|o| !o.truncated && !o.terminated));
    assert!(next.rewards().iter().all(|&r| r == 0.0));
    assert_eq!(next.observations(), same.observations());
    assert!(next.finished_episodes().is_empty());
}

#[test]
fn vec_env_masked_and_single_resets() {
    let cfg = scenario::load("standup").unwrap();
    let mut v = VecEnv::new(cfg.clone(), 3, 2, 1).unwrap();
    let start = v.observations().to_vec();
    let stride = 6 * limbs_sim::OBS_DIM;
    let mut ctl = RandomController::new(0);
    let mut actions = idle(18);
    for _ in 0..20 {
        for (e, chunk) in actions.chunks_mut(6).enumerate() {
            ctl.act(&v.envs()[e], chunk);
        }
        v.step(&actions).unwrap();
    }
    let moved = v.observations().to_vec();
    v.reset_masked(&[true, false, false], Some(2)).unwrap();
    assert_eq!(v.observations()[..stride], start[..stride]);
    assert_eq!(v.observations()[stride..], moved[stride..]);
    assert!(v
        .reset_masked(&[true], None)
        .unwrap_err()
        .to_string()
        .contains("num_envs"));
    v.reset_env(2, Some(99)).unwrap();
    let single = Env::new(cfg, 99).unwrap();
    assert_eq!(v.observations()[2 * stride..], *single.observations());
    assert!(v.reset_env(3, None).is_err());
}

/// A non-finite action anywhere in the batch is refused before any arena moves.
#[test]
fn vec_env_checks_every_action_before_stepping() {
    let cfg = scenario::load("standup").unwrap();
    let mut v = VecEnv::new(cfg, 2, 0, 1).unwrap();
    let before = v.observations().to_vec();
    let mut a = idle(12);
    a[9].torque[2] = f32::INFINITY;
    let e = v.step(&a).unwrap_err();
    assert!(
        matches!(
            e,
            SimError::NonFiniteAction {
                limb: 9,
                component: 2,
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(v.observations(), &before[..]);
    assert_eq!(v.envs()[0].episode_stats().length, 0, "no arena stepped");
}

#[test]
fn bad_input_gets_a_clear_error() {
    let mut env = Env::new(flat(6), 0).unwrap();
    let e = env.step(&idle(5)).unwrap_err().to_string();
    assert!(e.contains("expected 6") && e.contains("got 5"), "{e}");
    let mut a = idle(6);
    a[2].torque[1] = f32::NAN;
    let e = env.step(&a).unwrap_err();
    assert!(
        matches!(
            e,
            SimError::NonFiniteAction {
                limb: 2,
                component: 1,
                ..
            }
        ),
        "{e}"
    );
    let e = scenario::load("no-such-scenario").unwrap_err().to_string();
    assert!(
        e.contains("no-such-scenario") && e.contains("standup-more"),
        "{e}"
    );
    let e = Env::new(flat(0), 0).err().unwrap().to_string();
    assert!(e.contains("episode.num_limbs"), "{e}");
    let mut c = flat(6);
    c.limb.radius = -0.1;
    let e = Env::new(c, 0).err().unwrap().to_string();
    assert!(e.contains("limb.radius"), "{e}");
    let mut c = flat(6);
    c.world.dt = 0.0;
    assert!(Env::new(c, 0)
        .err()
        .unwrap()
        .to_string()
        .contains("world.dt"));
}

#[test]
fn standup_reward_is_the_assembly_top_and_locomotion_reward_the_com_shift() {
    let mut env = Env::new(flat(2), 0).unwrap();
    env.place_limb(0, [0.0, 0.0, 0.1], along_x(), [0.0; 3])
        .unwrap();
    env.place_limb(1, [0.0, 3.0, 0.5], UPRIGHT, [0.0; 3])
        .unwrap();
    env.step(&idle(2)).unwrap();
    let r = env.rewards();
    assert!((r[0] - 0.2).abs() < 0.01, "lying limb top {}", r[0]);
    assert!((r[1] - 1.0).abs() < 0.01, "standing limb top {}", r[1]);

    let mut cfg = flat(1);
    cfg.task = Task::Locomotion;
    let mut env = Env::new(cfg, 0).unwrap();
    env.place_limb(0, [0.0, 0.0, 10.0], along_x(), [2.0, 0.0, 0.0])
        .unwrap();
    let mut total = 0.0;
    for _ in 0..10 {
        env.step(&idle(1)).unwrap();
        total += env.rewards()[0];
    }
    let x = env.limb_states()[0].position[0];
    assert!(
        (total - x).abs() < 1e-4 && (x - 0.4).abs() < 1e-3,
        "sum {total}, x {x}"
    );
    assert!((env.episode_stats().score as f32 - x).abs() < 1e-4);
}

#[test]
fn water_slows_a_fall_and_wind_pushes_idle_limbs() {
    let fall = |water: bool| {
        let mut cfg = flat(1);
        cfg.water.enabled = water;
        let mut env = Env::new(cfg, 0).unwrap();
        env.place_limb(0, [0.0, 0.0, 20.0], along_x(), [0.0; 3])
            .unwrap();
        for _ in 0..50 {
            env.step(&idle(1)).unwrap();
        }
        20.0 - env.limb_states()[0].position[2]
    };
    let (air, water) = (fall(false), fall(true));
    assert!(
        water < 0.5 * air,
        "fell {water} m in water vs {air} m in air"
    );

    let drift = |wind: bool| {
        let mut cfg = flat(6);
        cfg.wind.enabled = wind;
        cfg.wind.magnitude_min = 8.0;
        cfg.wind.magnitude_max = 12.0;
        let mut env = Env::new(cfg, 1).unwrap();
        for _ in 0..50 {
            env.step(&idle(6)).unwrap(); // let the spawned limbs settle
        }
        let start: Vec<_> = env.limb_states().iter().map(|s| s.position).collect();
        for _ in 0..500 {
            env.step(&idle(6)).unwrap();
        }
        env.limb_states()
            .iter()
            .zip(&start)
            .map(|(s, p)| dist(s.position, *p))
            .sum::<f32>()
    };
    assert!(
        drift(false) < 0.05 && drift(true) > 0.5,
        "{} {}",
        drift(false),
        drift(true)
    );
}

#[test]
fn scripted_controller_stands_a_six_limb_chain_up() {
    let mut cfg = scenario::load("standup").unwrap();
    cfg.episode.morphology = Morphology::Chain;
    let mut env = Env::new(cfg, 0).unwrap();
    let st = run_episode(&mut env, &mut UprightController::default(), 1200).unwrap();
    let norm = st.normalized_score(Task::Standup, 1.0);
    // Measured 5.69 limb lengths averaged over 1200 steps (6.0 when fully up).
    assert!(norm > 5.0, "scripted stand-up score {norm}");
    let top = env.rewards()[0];
    assert!(top > 5.9, "final top {top} m");
}

/// An episode rebuilt from its start and its actions matches the original bit for bit, also
/// for the second episode of an arena (whose random stream continued from the first).
#[test]
fn replaying_an_episode_rebuilds_the_arena_exactly() {
    let mut cfg = scenario::load("standup-winds").unwrap();
    cfg.episode.max_steps = 40;
    let mut a = Env::new(cfg.clone(), 11).unwrap();
    let mut ctl = RandomController::new(5);
    let mut actions = idle(a.num_limbs());
    let mut since_start = Vec::new();
    for _ in 0..65 {
        ctl.act(&a, &mut actions);
        let o = a.step(&actions).unwrap();
        since_start.extend_from_slice(&actions);
        if o.terminated || o.truncated {
            a.reset(None);
            since_start.clear();
        }
    }
    assert_eq!(
        since_start.len(),
        25 * a.num_limbs(),
        "in the second episode"
    );
    let mut b = Env::new(cfg, 999).unwrap();
    b.replay_episode(&a.episode_start(), &since_start).unwrap();
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(a.observations()), bits(b.observations()));
    assert_eq!(bits(a.rewards()), bits(b.rewards()));
    assert_eq!(a.graph().parents(), b.graph().parents());
    // And they go on identically.
    for _ in 0..10 {
        ctl.act(&a, &mut actions);
        a.step(&actions).unwrap();
        b.step(&actions).unwrap();
    }
    assert_eq!(bits(a.observations()), bits(b.observations()));
}

#[test]
fn an_arena_built_without_a_start_curriculum_refuses_a_config_that_asks_for_one() {
    // The curricula are training's (`limbs_train::curriculum`): the arena alone would not run
    // them, so it says so instead of starting otherwise than its config records.
    let mut cfg = flat(4);
    cfg.episode.start_as_chain = 0.5;
    let err = Env::new(cfg.clone(), 0).err().expect("refused").to_string();
    assert!(
        err.contains("episode.start_as_chain") && err.contains("0.5"),
        "{err}"
    );
    cfg.episode.start_as_chain = 0.0;
    cfg.episode.start_raise_steps = 10;
    let err = VecEnv::new(cfg.clone(), 2, 0, 1)
        .err()
        .expect("refused")
        .to_string();
    assert!(err.contains("episode.start_raise_steps"), "{err}");
    // Out of range values are refused by the config's own ranges first.
    cfg.episode.start_as_chain = 1.5;
    let err = Env::new(cfg, 0).err().expect("rejected").to_string();
    assert!(
        err.contains("episode.start_as_chain") && err.contains("probability"),
        "{err}"
    );
}

#[test]
fn chain_length_puts_several_fixed_chains_in_one_arena() {
    let mut cfg = flat(7);
    cfg.episode.morphology = Morphology::Chain;
    cfg.episode.chain_length = 3;
    let mut env = Env::new(cfg.clone(), 5).unwrap();
    let parents: Vec<Option<usize>> = (0..7).map(|i| env.graph().parent(i)).collect();
    assert_eq!(
        parents,
        [None, Some(0), Some(1), None, Some(3), Some(4), None],
        "chains 0-2 and 3-5, limb 6 alone (the last group shorter)"
    );
    // Each chain lies straight, child ends on parent ends, and the chains do not touch.
    for _ in 0..10 {
        env.step(&idle(7)).unwrap();
    }
    let s = env.limb_states();
    for (child, parent) in [(1, 0), (2, 1), (4, 3), (5, 4)] {
        let gap = dist(s[child].child_end, s[parent].parent_end);
        assert!(
            gap < 0.02,
            "limb {child}'s child end is {gap} m from limb {parent}'s parent end"
        );
    }
    let half = cfg.limb.half_segment();
    let chains = [[0, 1, 2].as_slice(), &[3, 4, 5], &[6]];
    for (a, ca) in chains.iter().enumerate() {
        for cb in &chains[a + 1..] {
            for &i in ca.iter() {
                for &j in cb.iter() {
                    let (pi, qi) = s[i].segment(half);
                    let (pj, qj) = s[j].segment(half);
                    let gap = limbs_sim::limb::segment_segment_distance(pi, qi, pj, qj);
                    assert!(
                        gap > 2.0 * cfg.limb.radius,
                        "limbs {i} and {j} of two chains touch"
                    );
                }
            }
        }
    }
    // Fixed bodies: a link request changes nothing.
    env.step(&link_request(7, 6)).unwrap();
    assert_eq!(env.graph().parent(0), None);
    assert_eq!(env.graph().parent(3), None);

    // 0, the default, is one chain of all limbs; out of range is an error naming the field.
    cfg.episode.chain_length = 0;
    let env = Env::new(cfg.clone(), 5).unwrap();
    assert!((1..7).all(|i| env.graph().parent(i) == Some(i - 1)));
    cfg.episode.chain_length = 300;
    let err = Env::new(cfg, 0).err().expect("rejected").to_string();
    assert!(err.contains("episode.chain_length"), "{err}");
}

#[test]
fn limb_sensor_frame_rotates_the_vector_observations_into_the_limb() {
    let world_cfg = flat(4);
    let mut limb_cfg = world_cfg.clone();
    limb_cfg.limb.sensor_frame = SensorFrame::Limb;
    let mut world = Env::new(world_cfg, 9).unwrap();
    let mut limb = Env::new(limb_cfg, 9).unwrap();
    let mut random = RandomController::new(4);
    let mut actions = idle(4);
    let mut targets_seen = 0;
    for _ in 0..60 {
        random.act(&world, &mut actions);
        world.step(&actions).unwrap();
        limb.step(&actions).unwrap();
        // The observations do not touch the physics: the same states in both arenas.
        assert_eq!(world.limb_states(), limb.limb_states());
        for (i, s) in world.limb_states().iter().enumerate() {
            let (w, l) = (
                &world.observations()[i * OBS_DIM..(i + 1) * OBS_DIM],
                &limb.observations()[i * OBS_DIM..(i + 1) * OBS_DIM],
            );
            // Rᵀ v, with R the rotation matrix of the limb's quaternion (limb to world).
            let [x, y, z, q] = s.orientation;
            let r = [
                [
                    1.0 - 2.0 * (y * y + z * z),
                    2.0 * (x * y - q * z),
                    2.0 * (x * z + q * y),
                ],
                [
                    2.0 * (x * y + q * z),
                    1.0 - 2.0 * (x * x + z * z),
                    2.0 * (y * z - q * x),
                ],
                [
                    2.0 * (x * z - q * y),
                    2.0 * (y * z + q * x),
                    1.0 - 2.0 * (x * x + y * y),
                ],
            ];
            let local = |v: &[f32]| -> [f32; 3] {
                std::array::from_fn(|c| (0..3).map(|j| r[j][c] * v[j]).sum())
            };
            let close = |a: &[f32], b: [f32; 3], what: &str| {
                for k in 0..3 {
                    assert!(
                        (a[k] - b[k]).abs() < 1e-4,
                        "limb {i} {what}: {a:?} vs {b:?}"
                    );
                }
            };
            let at = |o: &[f32], k: usize| o[k..k + 3].to_vec();
            close(
                &at(l, obs::LINEAR_VELOCITY),
                local(&at(w, obs::LINEAR_VELOCITY)),
                "velocity",
            );
            close(
                &at(l, obs::ANGULAR_VELOCITY),
                local(&at(w, obs::ANGULAR_VELOCITY)),
                "angular velocity",
            );
            close(
                &at(l, obs::LINK_TARGET),
                local(&at(w, obs::LINK_TARGET)),
                "link target",
            );
            close(&at(l, obs::ORIENTATION), local(&[0.0, 0.0, 1.0]), "up");
            assert_eq!(l[obs::ORIENTATION + 3], 0.0);
            targets_seen += (w[obs::LINK_TARGET_FOUND] == 1.0) as usize;
            // Position, flags, touches and the height grid are the same in both frames.
            assert_eq!(
                w[obs::POSITION..obs::LINEAR_VELOCITY],
                l[obs::POSITION..obs::LINEAR_VELOCITY]
            );
            assert_eq!(w[obs::LINK_TARGET_FOUND..], l[obs::LINK_TARGET_FOUND..]);
        }
    }
    assert!(targets_seen > 0, "some link target was in range");
}
