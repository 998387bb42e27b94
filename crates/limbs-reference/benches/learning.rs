//! The fast path against its reference: the fused networks (`limbs_policy::fused`) and
//! burn 0.22 on its flex CPU backend, in the same run, on real assembly graphs of 6-limb
//! `standup` arenas after random linking. `cargo bench -p limbs-reference` prints one
//! Markdown table (BENCHMARKS.md keeps it).

use std::time::Instant;

use burn::optim::GradientsParams;
use burn::prelude::*;
use limbs_policy::{FlatPolicy, LevelPlan, PolicyConfig, PolicyKind, Workspace};
use limbs_reference::{cpu, Policy, ToDevice};
use limbs_sim::controllers::{Controller, RandomController};
use limbs_sim::{scenario, Forest, LimbAction, VecEnv};
use limbs_train::optim::RmsProp;

/// Best and median of a list of times.
fn fastest(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    (v[0], v[v.len() / 2])
}

/// Observations and the assembly graph of `envs` 6-limb `standup` arenas after 60 steps of
/// random actions that link often.
fn sample_graphs(envs: usize, seed: u64) -> (Vec<f32>, Forest) {
    let cfg = scenario::load("standup").expect("shipped scenario");
    let mut v = VecEnv::new(cfg, envs, seed, 1).expect("valid arenas");
    let mut ctl = RandomController::new(seed);
    ctl.p_link = 0.3;
    let mut actions = vec![LimbAction::default(); envs * 6];
    for _ in 0..60 {
        for (e, chunk) in actions.chunks_mut(6).enumerate() {
            ctl.act(&v.envs()[e], chunk);
        }
        v.step(&actions).expect("a step");
    }
    (v.observations().to_vec(), v.forest().clone())
}

fn main() {
    let repeats: usize = std::env::var("LIMBS_BENCH_REPEATS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(5);
    let obs_dim = limbs_sim::OBS_DIM;
    println!("The fused path (limbs_policy::fused) against burn 0.22.1 on its flex CPU backend, best of {repeats}\n");
    println!("| measurement | rows | burn ms (best) | fused ms (best) | fused ms (median) | burn / fused |");
    println!("|---|---|---|---|---|---|");
    for kind in [PolicyKind::Dgn, PolicyKind::Monolithic] {
        let name = kind.name();
        let flat = FlatPolicy::new(kind, &PolicyConfig::default(), obs_dim, 6, 0).unwrap();
        // Inference: 16 arenas x 6 limbs with message passing.
        let (obs, forest) = sample_graphs(16, 1);
        let device = cpu();
        let policy = Policy::from_flat(&flat, &device);
        let (mut burn_times, mut fused_times) = (Vec::new(), Vec::new());
        let mut ws = Workspace::new();
        for _ in 0..repeats.max(3) * 20 {
            let t0 = Instant::now();
            let plan = LevelPlan::of(&forest).to_device(&device);
            let x = Tensor::<2>::from_data(TensorData::new(obs.clone(), [96, obs_dim]), &device);
            std::hint::black_box(policy.forward(x, &plan).into_data());
            burn_times.push(t0.elapsed().as_secs_f64() * 1e3);
            let t0 = Instant::now();
            std::hint::black_box(flat.forward(&obs, &forest, &mut ws));
            fused_times.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        let (b, _) = fastest(burn_times);
        let (f, fm) = fastest(fused_times);
        println!(
            "| {name} inference, 16 arenas x 6 limbs | 96 | {b:.3} | {f:.4} | {fm:.4} | {:.1}x |",
            b / f
        );
        // One forward + backward + RMSProp step over a whole 2048-step rollout as one batch.
        let (obs, forest) = sample_graphs(2048, 2);
        let rows = forest.len();
        let ad = cpu().autodiff();
        let mut policy = Policy::from_flat(&flat, &ad);
        let mut optim = burn::optim::RmsPropConfig::new()
            .with_momentum(0.0)
            .with_grad_clipping(Some(burn::grad_clipping::GradientClippingConfig::Norm(0.5)))
            .init();
        let plan = LevelPlan::of(&forest).to_device(&ad);
        let mut burn_times = Vec::new();
        for _ in 0..repeats.max(3) {
            let t0 = Instant::now();
            let x = Tensor::<2>::from_data(TensorData::new(obs.clone(), [rows, obs_dim]), &ad);
            let out = policy.forward(x, &plan);
            let loss = (out.clone() * out).mean();
            let grads = GradientsParams::from_grads(loss.backward(), &policy);
            policy = optim.step(3e-4, policy, grads);
            burn_times.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        let mut flat = flat.clone();
        let mut rms = RmsProp::new(&limbs_train::PpoConfig::default(), &flat.layout);
        let mut grads = vec![0.0; flat.layout.len];
        let mut fused_times = Vec::new();
        for _ in 0..repeats.max(3) {
            let t0 = Instant::now();
            let out = flat.forward(&obs, &forest, &mut ws);
            let d_out: Vec<f32> = out.iter().map(|&o| 2.0 * o / out.len() as f32).collect();
            grads.fill(0.0);
            flat.backward(&mut ws, &d_out, &mut grads);
            rms.step(3e-4, &mut flat.values, &mut grads);
            fused_times.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        let (b, _) = fastest(burn_times);
        let (f, fm) = fastest(fused_times);
        println!("| {name} forward + backward + RMSProp step, 2048 env steps x 6 limbs in one batch | {rows} | {b:.1} | {f:.2} | {fm:.2} | {:.1}x |", b / f);
    }
}
