use limbs_sim::controllers::*;
use limbs_sim::*;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let torque: f32 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(20.0);
    let mut cfg = EnvConfig::default();
    cfg.limb.max_torque = torque;
    cfg.episode.morphology = Morphology::Chain;
    let mut env = Env::new(cfg.clone(), 1).unwrap();
    let mut c = UprightController::default();
    c.lean = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(0.1);
    c.kp = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(60.0);
    let mut actions = vec![LimbAction::default(); 6];
    for t in 0..1200 {
        c.act(&env, &mut actions);
        let o = env.step(&actions).unwrap();
        if t % 100 == 0 || o.unstable {
            let s = env.limb_states();
            let tops: Vec<String> = s
                .iter()
                .map(|s| format!("{:.2}", s.top(0.4, 0.1)))
                .collect();
            println!(
                "t={t} reward={:.2} tops={:?} unstable={}",
                env.rewards()[0],
                tops,
                o.unstable
            );
        }
    }
    let st = env.episode_stats();
    println!(
        "chain PD score {:.1} normalized {:.3}",
        st.score,
        st.normalized_score(Task::Standup, 1.0)
    );
    // random
    for (name, n) in [("standup", 6), ("standup-12", 12)] {
        let mut cfg = EnvConfig::default();
        cfg.episode.num_limbs = n;
        let mut env = Env::new(cfg, 2).unwrap();
        let mut rc = RandomController::new(3);
        let mut actions = vec![LimbAction::default(); n];
        let t0 = Instant::now();
        let steps = 5000;
        let mut maxsize = 0;
        for _ in 0..steps {
            rc.act(&env, &mut actions);
            let o = env.step(&actions).unwrap();
            maxsize = maxsize.max(env.graph().max_assembly_size());
            if o.unstable {
                println!("UNSTABLE at {}", env.episode_stats().length);
                break;
            }
        }
        let dt = t0.elapsed().as_secs_f64();
        let vmax = env
            .limb_states()
            .iter()
            .map(|s| {
                let v = s.linear_velocity;
                (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
            })
            .fold(0f32, f32::max);
        println!(
            "{name}: {:.0} steps/s, max assembly {maxsize}, final vmax {vmax:.2}, score {:.1}",
            steps as f64 / dt,
            env.episode_stats().score
        );
    }
}
