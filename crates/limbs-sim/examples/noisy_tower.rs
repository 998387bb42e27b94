//! How much action noise a tower tolerates: the scripted raise (`UprightController`) on the
//! stand-up arena's six-limb chain with Gaussian noise of std σ (in torque limits) added to
//! every torque component at every step, clamped to [−1, 1] as a sampled policy's actions
//! are. Prints, per σ, the normalised stand-up score (mean top height per step, limb
//! lengths) over `EPISODES` episodes of 1200 steps (docs/calibration.md, experiment 38).
//! With `GAIN=g` in the environment the law's torques are first multiplied by g (a mean
//! that saturates, as a policy whose std has grown learns to output), then noised.
//!
//! ```sh
//! cargo run --release -p limbs-sim --example noisy_tower [σ ...]
//! GAIN=30 cargo run --release -p limbs-sim --example noisy_tower 0 10 30
//! ```

use limbs_sim::controllers::{Controller, UprightController};
use limbs_sim::{scenario, Env, LimbAction, Morphology};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const EPISODES: u64 = 10;
const STEPS: usize = 1200;

fn standard_normal(rng: &mut ChaCha8Rng) -> f32 {
    let u1: f32 = rng.random::<f32>().max(1e-12);
    let u2: f32 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let sigmas: Vec<f32> = std::env::args()
        .skip(1)
        .map(|a| a.parse())
        .collect::<Result<_, _>>()?;
    let sigmas = if sigmas.is_empty() {
        vec![0.0, 0.1, 0.2, 0.3, 0.5, 0.61, 1.0, 2.0, 30.0]
    } else {
        sigmas
    };
    let gain: f32 = std::env::var("GAIN").map_or(Ok(1.0), |g| g.parse())?;
    let mut cfg = scenario::load("standup")?;
    cfg.episode.morphology = Morphology::Chain;
    println!("gain,sigma,normalised_mean,normalised_std");
    for sigma in sigmas {
        let mut scores = Vec::new();
        for ep in 0..EPISODES {
            let mut env = Env::new(cfg.clone(), 1000 + ep)?;
            let mut rng = ChaCha8Rng::seed_from_u64(ep);
            let mut law = UprightController::default();
            let mut actions = vec![LimbAction::default(); env.num_limbs()];
            for _ in 0..STEPS {
                law.act(&env, &mut actions);
                for a in &mut actions {
                    for t in &mut a.torque {
                        *t = (gain * *t + sigma * standard_normal(&mut rng)).clamp(-1.0, 1.0);
                    }
                }
                let out = env.step(&actions)?;
                if out.terminated || out.truncated {
                    break;
                }
            }
            let stats = env.episode_stats();
            scores.push(stats.normalized_score(cfg.task, cfg.limb.length));
        }
        let m = scores.iter().sum::<f64>() / scores.len() as f64;
        let s = (scores.iter().map(|x| (x - m).powi(2)).sum::<f64>() / scores.len() as f64).sqrt();
        println!("{gain},{sigma},{m:.3},{s:.3}");
    }
    Ok(())
}
