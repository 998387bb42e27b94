//! What the magnet's force cap (`limb.magnet_force`, N) does to docking, with no policy in
//! the loop (docs/calibration.md, experiment 41). For each cap given on the command line
//! (default 30, 60, 100, 200, 300) it prints two kinds of rows:
//!
//! - `pair`: two limbs lying end to end on flat ground with a gap of `gap` metres between the
//!   parent end of limb 0 and the child end of limb 1; limb 0 links, both stay idle. Reports
//!   the control steps (0.02 s) until the dock locks and the top speed (m/s) of either limb.
//! - `storm`: six limbs on the stand-up arena under `RandomController` with a link
//!   probability of 0.5 per step (unlinks 0.02), 1200 steps, `EPISODES` episodes: the
//!   top limb speed, the top height of any limb end (m) and the unstable episodes, the
//!   energy-pumping check of docs/environment.md ("the magnet pulls, it does not teleport").
//!
//! ```sh
//! cargo run --release -p limbs-sim --example magnet [cap ...]
//! ```

use limbs_sim::controllers::{Controller, RandomController};
use limbs_sim::{scenario, Env, LimbAction};

const EPISODES: u64 = 10;
const STEPS: usize = 1200;

fn speed(v: [f32; 3]) -> f32 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let caps: Vec<f32> = std::env::args()
        .skip(1)
        .map(|a| a.parse())
        .collect::<Result<_, _>>()?;
    let caps = if caps.is_empty() {
        vec![30.0, 60.0, 100.0, 200.0, 300.0]
    } else {
        caps
    };
    let base = scenario::load("standup")?;
    let along_x = [
        0.0,
        std::f32::consts::FRAC_1_SQRT_2,
        0.0,
        std::f32::consts::FRAC_1_SQRT_2,
    ];
    println!("kind,magnet_force_n,gap_m,lock_steps,top_speed_m_s,top_height_m,unstable");
    for &cap in &caps {
        let mut cfg = base.clone();
        cfg.limb.magnet_force = cap;
        cfg.episode.num_limbs = 2;
        let length = cfg.limb.length;
        let z = cfg.limb.radius;
        for gap in [0.5, 1.0, 1.33] {
            let mut env = Env::new(cfg.clone(), 0)?;
            env.place_limb(0, [0.0, 0.0, z], along_x, [0.0; 3])?;
            env.place_limb(1, [length + gap, 0.0, z], along_x, [0.0; 3])?;
            let mut actions = vec![LimbAction::default(); 2];
            actions[0].link = true;
            env.step(&actions)?;
            actions[0].link = false;
            let (mut lock, mut top) = (None, 0.0f32);
            for k in 1..=300 {
                env.step(&actions)?;
                for s in env.limb_states() {
                    top = top.max(speed(s.linear_velocity));
                }
                if lock.is_none() && !env.is_docking(1) {
                    lock = Some(k);
                }
            }
            let lock = lock.map_or("never".to_string(), |k| k.to_string());
            println!("pair,{cap},{gap},{lock},{top:.2},,");
        }
        let mut cfg = base.clone();
        cfg.limb.magnet_force = cap;
        let (mut top, mut height, mut unstable) = (0.0f32, 0.0f32, 0);
        for ep in 0..EPISODES {
            let mut env = Env::new(cfg.clone(), 1000 + ep)?;
            let mut ctl = RandomController::new(ep);
            ctl.p_link = 0.5;
            let mut actions = vec![LimbAction::default(); env.num_limbs()];
            for _ in 0..STEPS {
                ctl.act(&env, &mut actions);
                let out = env.step(&actions)?;
                for s in env.limb_states() {
                    top = top.max(speed(s.linear_velocity));
                    height = height.max(s.parent_end[2]).max(s.child_end[2]);
                }
                if out.terminated || out.truncated {
                    unstable += usize::from(out.unstable);
                    break;
                }
            }
        }
        println!("storm,{cap},,,{top:.2},{height:.2},{unstable}");
    }
    Ok(())
}
