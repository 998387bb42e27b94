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
}

fn summarize(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    (v[v.len() - 1], v[v.len() / 2])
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

fn bare_rapier_steps_per_second(name: &str, steps: usize, seed: u64) -> Result<f64> {
    let cfg = scenario::load(name)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let terrain = Terrain::generate(&cfg.terrain, &mut rng);
    let mut world = physics::new_world(&cfg);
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
            physics::insert_limb(&mut world, &cfg, i, p, q)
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

/// Runs the benchmark and prints a Markdown table.
pub fn run(args: &BenchArgs) -> Result<()> {
    println!(
        "limbs bench: {} measured steps x {} repeats, release build, one thread unless stated\n",
        args.steps, args.repeats
    );
    println!("| scenario | limbs | limbs env steps/s (best) | (median) | bare Rapier steps/s (best) | limbs / bare |");
    println!("|---|---|---|---|---|---|");
    for name in &args.scenarios {
        let cfg = scenario::load(name)?;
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
                bare.push(bare_rapier_steps_per_second(name, args.steps, r as u64)?);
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
    let cfg = scenario::load("standup")?;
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
    Ok(())
}
