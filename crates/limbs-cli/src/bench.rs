//! `limbs bench`: environment steps per second, single-threaded and batched.
//!
//! One step = every limb acting (random torques, random link/unlink), sensors and rewards
//! included, with episode resets when they fall due. The peer is a bare Rapier world of
//! the same scene (same ground boxes, capsules and solver settings) stepped with random
//! torques only: the gap between the two is the cost of this crate's layer.

use std::time::Instant;

use anyhow::Result;
use limbs_sim::controllers::{Controller, RandomController};
use limbs_sim::{physics, scenario, Env, LimbAction, Terrain, VecEnv};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::math::{Rotation, Vector};

/// Options of `limbs bench`.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Scenarios to measure single-threaded.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "standup,locomotion,standup-more"
    )]
    scenarios: Vec<String>,
    /// Measured steps per scenario and repetition.
    #[arg(long, default_value_t = 20_000)]
    steps: usize,
    /// Repetitions; the best and the median are reported.
    #[arg(long, default_value_t = 3)]
    repeats: usize,
    /// Environments in the batch-scaling run.
    #[arg(long, default_value_t = 16)]
    envs: usize,
    /// Thread counts for the batch-scaling run.
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    threads: Vec<usize>,
    /// Skip the bare-Rapier peer.
    #[arg(long)]
    no_peer: bool,
    /// Also time the learning side: DGN inference over a batch and one PPO
    /// forward + backward + RMSProp step over 2048 env steps x 6 limbs.
    #[arg(long)]
    learning: bool,
    /// Config overrides applied to every measured scenario (and its peer), e.g.
    /// `--set world.substeps=4`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
}

/// Highest and median of rates.
fn summarize(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    (v[v.len() - 1], v[v.len() / 2])
}

/// Lowest and median of durations.
fn fastest(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    (v[0], v[v.len() / 2])
}

fn env_steps_per_second(env: &mut Env, steps: usize, seed: u64) -> Result<f64> {
    let mut ctl = RandomController::new(seed);
    let mut actions = vec![LimbAction::default(); env.num_limbs()];
    for _ in 0..500 {
        ctl.act(env, &mut actions);
        if env.step(&actions)?.truncated {
            env.reset(None);
        }
    }
    let t0 = Instant::now();
    for _ in 0..steps {
        ctl.act(env, &mut actions);
        let o = env.step(&actions)?;
        if o.terminated || o.truncated {
            env.reset(None);
        }
    }
    Ok(steps as f64 / t0.elapsed().as_secs_f64())
}

fn bare_rapier_steps_per_second(
    cfg: &limbs_sim::EnvConfig,
    steps: usize,
    seed: u64,
) -> Result<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let terrain = Terrain::generate(&cfg.terrain, &mut rng);
    let mut world = physics::new_world(cfg);
    physics::insert_ground(&mut world, &terrain, cfg.world.friction);
    let n = cfg.episode.num_limbs;
    let side = cfg.episode.spawn_spacing * (n as f32).sqrt();
    let bodies: Vec<_> = (0..n)
        .map(|i| {
            // A grid of horizontal limbs, well apart.
            let (gx, gy) = ((i % 4) as f32, (i / 4) as f32);
            let p = Vector::new(
                gx * side / 2.0,
                gy * 1.0,
                0.15 + terrain.max_height().max(0.0),
            );
            let q = Rotation::from_rotation_arc(Vector::Z, Vector::X);
            physics::insert_limb(&mut world, cfg, i, p, q).0
        })
        .collect();
    let max = cfg.limb.max_torque;
    let mut run = |k: usize| {
        for _ in 0..k {
            for &h in &bodies {
                let b = &mut world.bodies[h];
                let t = Vector::new(
                    rng.random_range(-1.0..=1.0) * max,
                    rng.random_range(-1.0..=1.0) * max,
                    0.0,
                );
                let t = *b.rotation() * t;
                b.reset_torques(false);
                b.add_torque(t, false);
            }
            world.step();
        }
    };
    run(500);
    let t0 = Instant::now();
    run(steps);
    Ok(steps as f64 / t0.elapsed().as_secs_f64())
}

/// Real assembly graphs: 6-limb `standup` arenas after random linking.
fn sample_graphs(envs: usize, seed: u64) -> Result<(Vec<f32>, Vec<i32>)> {
    let cfg = scenario::load("standup")?;
    let mut v = VecEnv::new(cfg, envs, seed, 1)?;
    let mut ctl = RandomController::new(seed);
    ctl.p_link = 0.3;
    let mut actions = vec![LimbAction::default(); envs * 6];
    for _ in 0..60 {
        for (e, chunk) in actions.chunks_mut(6).enumerate() {
            ctl.act(&v.envs()[e], chunk);
        }
        v.step(&actions)?;
    }
    let mut parents = Vec::new();
    for (e, env) in v.envs().iter().enumerate() {
        parents.extend(env.graph().parents().iter().map(|&p| {
            if p < 0 {
                -1
            } else {
                (e * 6) as i32 + p
            }
        }));
    }
    Ok((v.observations().to_vec(), parents))
}

fn learning_bench(repeats: usize) -> Result<()> {
    use burn::optim::GradientsParams;
    use burn::prelude::*;
    use limbs_policy::{cpu, LevelPlan, Policy, PolicyConfig, PolicyKind};
    println!("\nLearning side (burn 0.22.1 on the flex CPU backend), best of {repeats}\n");
    println!("| measurement | rows | ms (best) | ms (median) |");
    println!("|---|---|---|---|");
    for kind in [PolicyKind::Dgn, PolicyKind::Monolithic] {
        let name = kind.name();
        // Inference: 16 arenas x 6 limbs with message passing.
        let (obs, parents) = sample_graphs(16, 1)?;
        let device = cpu();
        let policy = Policy::new(
            kind,
            &PolicyConfig::default(),
            limbs_sim::OBS_DIM,
            6,
            0,
            &device,
        )?;
        let mut times = Vec::new();
        for _ in 0..repeats.max(3) * 20 {
            let t0 = Instant::now();
            let plan = LevelPlan::from_parents(&parents).to_device(&device);
            let x = Tensor::<2>::from_data(
                TensorData::new(obs.clone(), [96, limbs_sim::OBS_DIM]),
                &device,
            );
            let out = policy.forward(x, &plan).into_data();
            std::hint::black_box(out);
            times.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        let (best, med) = fastest(times);
        println!("| {name} inference, 16 arenas x 6 limbs (graph upload included) | 96 | {best:.3} | {med:.3} |");
        // Training step over 2048 env steps x 6 limbs.
        let (obs, parents) = sample_graphs(2048, 2)?;
        let ad = cpu().autodiff();
        let mut policy = Policy::new(
            kind,
            &PolicyConfig::default(),
            limbs_sim::OBS_DIM,
            6,
            0,
            &ad,
        )?;
        let mut optim = limbs_train::ppo::optimizer(&limbs_train::PpoConfig::default());
        let rows = parents.len();
        let plan = LevelPlan::from_parents(&parents).to_device(&ad);
        let mut times = Vec::new();
        for _ in 0..repeats.max(3) {
            let t0 = Instant::now();
            let x = Tensor::<2>::from_data(
                TensorData::new(obs.clone(), [rows, limbs_sim::OBS_DIM]),
                &ad,
            );
            let out = policy.forward(x, &plan);
            let loss = (out.clone() * out).mean();
            let grads = GradientsParams::from_grads(loss.backward(), &policy);
            policy = optim.step(3e-4, policy, grads);
            times.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        let (best, med) = fastest(times);
        println!("| {name} forward + backward + RMSProp step, 2048 env steps x 6 limbs | {rows} | {best:.1} | {med:.1} |");
    }
    Ok(())
}

/// Runs the benchmark and prints a Markdown table.
pub fn run(args: &BenchArgs) -> Result<()> {
    println!(
        "limbs bench: {} measured steps x {} repeats, release build, one thread unless stated\n",
        args.steps, args.repeats
    );
    println!("| scenario | limbs | limbs env steps/s (best) | (median) | bare Rapier steps/s (best) | limbs / bare |");
    println!("|---|---|---|---|---|---|");
    if !args.overrides.is_empty() {
        println!("overrides: {}\n", args.overrides.join(" "));
    }
    for name in &args.scenarios {
        let cfg = scenario::load(name)?.with_overrides(&args.overrides)?;
        let n = cfg.episode.num_limbs;
        let mut ours = Vec::new();
        for r in 0..args.repeats {
            let mut env = Env::new(cfg.clone(), r as u64)?;
            ours.push(env_steps_per_second(&mut env, args.steps, r as u64)?);
        }
        let (best, median) = summarize(ours);
        let (peer, ratio) = if args.no_peer {
            ("-".to_string(), "-".to_string())
        } else {
            let mut bare = Vec::new();
            for r in 0..args.repeats {
                bare.push(bare_rapier_steps_per_second(&cfg, args.steps, r as u64)?);
            }
            let (pb, _) = summarize(bare);
            (format!("{pb:.0}"), format!("{:.2}", best / pb))
        };
        println!("| {name} | {n} | {best:.0} | {median:.0} | {peer} | {ratio} |");
    }
    println!(
        "\nBatch scaling: {} x `standup` environments in one VecEnv, env steps/s summed over the batch\n",
        args.envs
    );
    println!("| threads | env steps/s (best) | speed-up |");
    println!("|---|---|---|");
    let cfg = scenario::load("standup")?.with_overrides(&args.overrides)?;
    let mut base = None;
    for &t in &args.threads {
        let mut results = Vec::new();
        for r in 0..args.repeats {
            let mut v = VecEnv::new(cfg.clone(), args.envs, r as u64, t)?;
            let mut ctl = RandomController::new(r as u64);
            let n = v.num_limbs();
            let mut actions = vec![LimbAction::default(); args.envs * n];
            let batch_steps = (args.steps / args.envs).max(50);
            let mut go = |v: &mut VecEnv, k: usize| -> Result<()> {
                for _ in 0..k {
                    for (e, chunk) in actions.chunks_mut(n).enumerate() {
                        ctl.act(&v.envs()[e], chunk);
                    }
                    v.step(&actions)?;
                }
                Ok(())
            };
            go(&mut v, 50)?;
            let t0 = Instant::now();
            go(&mut v, batch_steps)?;
            results.push((batch_steps * args.envs) as f64 / t0.elapsed().as_secs_f64());
        }
        let (best, _) = summarize(results);
        let b = *base.get_or_insert(best);
        println!("| {t} | {best:.0} | {:.2}x |", best / b);
    }
    if args.learning {
        learning_bench(args.repeats)?;
    }
    Ok(())
}
