//! `limbs bench`: environment steps per second, single-threaded and batched.
//!
//! One step = every limb acting (random torques, random link/unlink), sensors and rewards
//! included, with episode resets when they fall due. The peer is a bare Rapier world of
//! the same ground, capsules and solver settings stepped with random torques only (limbs
//! lying apart, no docks, no joints). "Rapier's share" is the time our step spends inside
//! Rapier's own step (`Env::physics_time`): the rest is this crate's layer (docking,
//! sensors, rewards, observations). The peer's gap is mostly Rapier's own extra work on the
//! arena's scene (joints, pulling docks, limb-limb contacts), not our layer.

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
    #[arg(long, default_value_t = 20_000, value_parser = crate::count_in(1, 1_000_000_000))]
    steps: usize,
    /// Repetitions; the best and the median are reported.
    #[arg(long, default_value_t = 3, value_parser = crate::count_in(1, 1000))]
    repeats: usize,
    /// Environments in the batch-scaling run.
    #[arg(long, default_value_t = 16, value_parser = crate::count_in(1, crate::MAX_EPISODES))]
    envs: usize,
    /// Thread counts for the batch-scaling run.
    #[arg(long, value_delimiter = ',', default_value = "1,2",
          value_parser = crate::count_in(1, limbs_sim::vec_env::MAX_THREADS))]
    threads: Vec<usize>,
    /// Skip the bare-Rapier peer.
    #[arg(long)]
    no_peer: bool,
    /// Also time the learning side: the full PPO update at each thread count and kernel
    /// (the fused networks against burn's autodiff: `cargo bench -p limbs-reference`).
    #[arg(long)]
    learning: bool,
    /// With --learning: also write the full update's rollout (raw little-endian arrays and
    /// `meta.json`) to this folder, for the PyTorch reference (`bench/pytorch/dgn_update.py`).
    #[arg(long, value_name = "DIR")]
    dump_rollout: Option<std::path::PathBuf>,
    /// Also write each measured scenario's scene (ground boxes, limbs, spawn poses, solver
    /// settings) as `<DIR>/<scenario>.json`, for the MuJoCo reference
    /// (`bench/mujoco/arena.py`).
    #[arg(long, value_name = "DIR")]
    dump_scenes: Option<std::path::PathBuf>,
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

/// Env steps per second over `steps` random-action steps, and the share of that time spent
/// inside Rapier's own step.
fn env_steps_per_second(env: &mut Env, steps: usize, seed: u64) -> Result<(f64, f64)> {
    let mut ctl = RandomController::new(seed);
    let mut actions = vec![LimbAction::default(); env.num_limbs()];
    for _ in 0..500 {
        ctl.act(env, &mut actions);
        if env.step(&actions)?.truncated {
            env.reset(None);
        }
    }
    let physics0 = env.physics_time();
    let t0 = Instant::now();
    for _ in 0..steps {
        ctl.act(env, &mut actions);
        let o = env.step(&actions)?;
        if o.terminated || o.truncated {
            env.reset(None);
        }
    }
    let wall = t0.elapsed().as_secs_f64();
    let physics = (env.physics_time() - physics0).as_secs_f64();
    Ok((steps as f64 / wall, physics / wall))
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

/// A real rollout for the learning benchmarks: `steps_per_env` steps of a fresh DGN agent
/// in 16 `standup` arenas (2048 env steps × 6 limbs at 128).
fn sample_rollout(
    kind: limbs_policy::PolicyKind,
    steps_per_env: usize,
) -> Result<(limbs_policy::FlatPolicy, limbs_train::rollout::Rollout)> {
    use limbs_policy::{ActionMode, Agent, FlatPolicy, PolicyConfig, RunningMeanStd};
    use limbs_train::reward_scale::RewardScaler;
    let cfg = scenario::load("standup")?;
    let envs = VecEnv::new(cfg, 16, 7, 1)?;
    let policy = FlatPolicy::new(kind, &PolicyConfig::default(), limbs_sim::OBS_DIM, 6, 0)?;
    let agent = Agent::new(
        policy.clone(),
        RunningMeanStd::new(limbs_sim::OBS_DIM),
        ActionMode::Sampled,
    );
    let mut c =
        limbs_train::rollout::Collector::new(envs, agent, RewardScaler::new(96, 0.99), true, 0.99);
    // Warm the normaliser and let assemblies form before the measured rollout.
    c.collect(64)?;
    Ok((policy, c.collect(steps_per_env)?))
}

fn learning_bench(repeats: usize, threads: &[usize], dump: Option<&std::path::Path>) -> Result<()> {
    use limbs_policy::PolicyKind;
    use limbs_train::optim::RmsProp;
    // The full PPO update of the default config (4 epochs x 32 minibatches over a rollout
    // of 2048 env steps x 6 limbs), as training runs it.
    println!("\nFull PPO update (`ppo::update`, default config: 4 epochs x 32 minibatches of 64 env steps, {} shards each), DGN on a real 2048-step standup rollout; speed-up against the gemm crate on 1 thread\n", limbs_train::ppo::SHARDS);
    println!("| kernel | threads | ms (best) | ms (median) | speed-up |");
    println!("|---|---|---|---|---|");
    let (policy, ro) = sample_rollout(PolicyKind::Dgn, 128)?;
    let cfg = limbs_train::PpoConfig::default();
    if let Some(dir) = dump {
        dump_rollout(dir, &ro, &cfg)?;
    }
    use limbs_policy::fused::linalg::{kernel, set_kernel, Kernel};
    let chosen = kernel();
    let kernels = Kernel::all_supported();
    let mut base = None;
    let mut rows = Vec::new();
    for &t in threads {
        let pool = match t {
            1 => None,
            t => Some(rayon::ThreadPoolBuilder::new().num_threads(t).build()?),
        };
        let mut times = vec![Vec::new(); kernels.len()];
        // The kernels alternate within each repetition, so that both see the same machine.
        for r in 0..repeats.max(3) {
            for (kk, &kern) in kernels.iter().enumerate() {
                set_kernel(kern);
                let mut p = policy.clone();
                let mut optim = RmsProp::new(&cfg, &p.layout);
                let mut rng =
                    <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(r as u64);
                let t0 = Instant::now();
                std::hint::black_box(limbs_train::ppo::update(
                    &mut p,
                    &mut optim,
                    &ro,
                    &cfg,
                    3e-4,
                    &mut rng,
                    pool.as_ref(),
                ));
                times[kk].push(t0.elapsed().as_secs_f64() * 1e3);
            }
        }
        for (kk, &kern) in kernels.iter().enumerate() {
            let (best, med) = fastest(times[kk].clone());
            let b = *base.get_or_insert(best);
            rows.push(format!(
                "| {kern:?} | {t} | {best:.1} | {med:.1} | {:.2}x |",
                b / best
            ));
        }
    }
    set_kernel(chosen);
    for r in rows {
        println!("{r}");
    }
    Ok(())
}

/// Writes `ro` for the PyTorch reference: one raw little-endian file per array (row-major,
/// `[t][env][limb]`), the GAE advantages and returns, and `meta.json` with the shapes and
/// the update's settings.
fn dump_rollout(
    dir: &std::path::Path,
    ro: &limbs_train::rollout::Rollout,
    cfg: &limbs_train::PpoConfig,
) -> Result<()> {
    use anyhow::Context;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let adv = limbs_train::ppo::per_limb_advantages(ro, cfg);
    let f32s = |name: &str, v: &[f32]| -> Result<()> {
        let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
        std::fs::write(dir.join(name), bytes).with_context(|| format!("writing {name}"))
    };
    f32s("obs.f32", &ro.transitions.obs)?;
    f32s("torque.f32", &ro.transitions.torque)?;
    f32s("link.f32", &ro.transitions.link)?;
    f32s("unlink.f32", &ro.transitions.unlink)?;
    f32s("log_prob.f32", &ro.transitions.log_prob)?;
    f32s("value.f32", &ro.transitions.value)?;
    f32s("advantages.f32", &adv.advantages)?;
    f32s("returns.f32", &adv.returns)?;
    // Each row's parent within its arena's block of `limbs` rows (−1: a root).
    let n = ro.limbs;
    let parents: Vec<u8> = (0..ro.transitions.graph.len() / n)
        .flat_map(|b| ro.transitions.graph.local_parents(b * n..(b + 1) * n))
        .flat_map(|x| x.to_le_bytes())
        .collect();
    std::fs::write(dir.join("parents.i32"), parents)?;
    let p = limbs_policy::PolicyConfig::default();
    let meta = serde_json::json!({
        "steps": ro.steps, "envs": ro.envs, "limbs": ro.limbs, "obs_dim": limbs_sim::OBS_DIM,
        "hidden": p.hidden, "layers": p.layers, "message_dim": p.message_dim,
        "epochs": cfg.epochs, "minibatches": cfg.minibatches, "clip": cfg.clip,
        "vf_coef": cfg.vf_coef, "ent_coef": cfg.ent_coef, "lr": cfg.lr,
        "rmsprop_alpha": cfg.rmsprop_alpha, "rmsprop_eps": cfg.rmsprop_eps,
        "max_grad_norm": cfg.max_grad_norm, "normalize_advantages": cfg.normalize_advantages,
    });
    std::fs::write(dir.join("meta.json"), serde_json::to_string_pretty(&meta)?)?;
    Ok(())
}

/// Writes the first episode's scene of `cfg` (seed 0) as JSON: what the MuJoCo reference
/// builds its model from.
fn dump_scene(dir: &std::path::Path, name: &str, cfg: &limbs_sim::EnvConfig) -> Result<()> {
    use anyhow::Context;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let env = Env::new(cfg.clone(), 0)?;
    let boxes: Vec<_> = env
        .terrain()
        .boxes()
        .iter()
        .map(|b| serde_json::json!({"min": b.min, "max": b.max, "friction": cfg.world.friction * b.friction_factor}))
        .collect();
    let spawn: Vec<_> = env
        .limb_states()
        .iter()
        .map(|s| serde_json::json!({"position": s.position, "orientation_xyzw": s.orientation}))
        .collect();
    let l = &cfg.limb;
    let scene = serde_json::json!({
        "scenario": name,
        "dt": cfg.world.dt, "solver_iterations": cfg.world.substeps, "gravity": cfg.world.gravity,
        "friction": cfg.world.friction,
        "limb": {"length": l.length, "radius": l.radius, "mass": l.mass, "max_torque": l.max_torque,
                 "max_angular_speed": l.max_angular_speed, "magnet_range": l.magnet_range * l.length},
        "morphology": format!("{:?}", cfg.episode.morphology),
        "max_steps": cfg.episode.max_steps,
        "boxes": boxes,
        "limbs": spawn,
    });
    let path = dir.join(format!("{name}.json"));
    std::fs::write(&path, serde_json::to_string_pretty(&scene)?)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

impl BenchArgs {
    /// Checks the numbers before anything is measured: at least one step, repetition,
    /// environment and thread count, each thread count in 1..=256.
    pub fn validate(&self) -> Result<()> {
        let max = limbs_sim::vec_env::MAX_THREADS;
        anyhow::ensure!(self.steps >= 1, "--steps must be at least 1");
        anyhow::ensure!(self.repeats >= 1, "--repeats must be at least 1");
        anyhow::ensure!(self.envs >= 1, "--envs must be at least 1");
        anyhow::ensure!(
            !self.threads.is_empty() && self.threads.iter().all(|t| (1..=max).contains(t)),
            "--threads takes thread counts in 1..={max}"
        );
        Ok(())
    }
}

/// Runs the benchmark and prints a Markdown table.
pub fn run(args: &BenchArgs) -> Result<()> {
    args.validate()?;
    println!(
        "limbs bench: {} measured steps x {} repeats, release build, one thread unless stated\n",
        args.steps, args.repeats
    );
    println!("| scenario | limbs | limbs env steps/s (best) | (median) | Rapier's share of our step | bare Rapier steps/s (best) | limbs / bare |");
    println!("|---|---|---|---|---|---|---|");
    if !args.overrides.is_empty() {
        println!("overrides: {}\n", args.overrides.join(" "));
    }
    for name in &args.scenarios {
        let cfg = scenario::load(name)?.with_overrides(&args.overrides)?;
        let n = cfg.episode.num_limbs;
        let mut ours = Vec::new();
        let mut shares = Vec::new();
        for r in 0..args.repeats {
            let mut env = Env::new(cfg.clone(), r as u64)?;
            let (rate, share) = env_steps_per_second(&mut env, args.steps, r as u64)?;
            ours.push(rate);
            shares.push(share);
        }
        let (best, median) = summarize(ours);
        let (_, share) = summarize(shares);
        if let Some(dir) = &args.dump_scenes {
            dump_scene(dir, name, &cfg)?;
        }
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
        println!(
            "| {name} | {n} | {best:.0} | {median:.0} | {:.0} % | {peer} | {ratio} |",
            share * 100.0
        );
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
        learning_bench(args.repeats, &args.threads, args.dump_rollout.as_deref())?;
    }
    Ok(())
}
