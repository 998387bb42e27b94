//! `limbs scenarios`, `limbs record` and `limbs eval` with the hand-written controllers.

use anyhow::{bail, Context, Result};
use limbs_sim::controllers::{run_episode, Controller, RandomController, UprightController};
use limbs_sim::record::Recorder;
use limbs_sim::{scenario, Env, LimbAction};

use crate::{PolicyName, ScenarioArgs};

fn controller(policy: PolicyName, seed: u64) -> Box<dyn Controller> {
    match policy {
        PolicyName::Random => Box::new(RandomController::new(seed ^ 0xA5A5_A5A5)),
        PolicyName::Scripted => Box::new(UprightController::default()),
    }
}

/// Prints the shipped scenarios, or one resolved scenario as TOML.
pub fn scenarios(show: Option<&str>) -> Result<()> {
    if let Some(name) = show {
        print!("{}", scenario::load(name)?.to_toml_string());
        return Ok(());
    }
    println!("{:<32} {:>5}  description", "scenario", "limbs");
    for name in scenario::names() {
        let cfg = scenario::load(name)?;
        println!(
            "{:<32} {:>5}  {}",
            name, cfg.episode.num_limbs, cfg.description
        );
    }
    Ok(())
}

/// Records one episode.
pub fn record(
    args: &ScenarioArgs,
    policy: PolicyName,
    seed: u64,
    steps: usize,
    out: &str,
    html: Option<&str>,
) -> Result<()> {
    let cfg = args.load()?;
    let mut env = Env::new(cfg, seed)?;
    let mut ctl = controller(policy, seed);
    let mut rec = Recorder::new(&env, &args.scenario, policy.as_str(), seed);
    let mut actions = vec![LimbAction::default(); env.num_limbs()];
    for _ in 0..steps {
        ctl.act(&env, &mut actions);
        let o = env.step(&actions)?;
        rec.push(&env, &actions);
        if o.terminated || o.truncated {
            break;
        }
    }
    let rec = rec.finish(&env);
    crate::viewing::save_recording(&rec, out, html)?;
    println!(
        "recorded {} steps of {} ({}) to {out}: score {:.2}, normalised {:.3}, max assembly {}",
        rec.frames.len() - 1,
        args.scenario,
        policy.as_str(),
        rec.summary.stats.score,
        rec.summary.normalized_score,
        rec.summary.stats.max_assembly_size
    );
    Ok(())
}

/// Mean and (population) standard deviation.
pub fn mean_std(xs: &[f64]) -> (f64, f64) {
    let n = xs.len().max(1) as f64;
    let m = xs.iter().sum::<f64>() / n;
    let v = xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n;
    (m, v.sqrt())
}

/// Evaluates a hand-written policy over several seeded episodes.
pub fn eval(
    args: &ScenarioArgs,
    policy: PolicyName,
    episodes: usize,
    steps: usize,
    seed: u64,
    out: Option<&str>,
) -> Result<()> {
    if episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    let mut cfg = args.load()?;
    cfg.episode.max_steps = steps;
    let task = cfg.task;
    let length = cfg.limb.length;
    let mut env = Env::new(cfg, seed)?;
    let (mut raw, mut norm, mut sizes) = (vec![], vec![], vec![]);
    let mut unstable = 0;
    for k in 0..episodes {
        let s = seed + k as u64;
        env.reset(Some(s));
        let mut ctl = controller(policy, s);
        let st = run_episode(&mut env, ctl.as_mut(), steps)?;
        raw.push(st.score);
        norm.push(st.normalized_score(task, length));
        sizes.push(st.mean_assembly_size as f64);
        unstable += st.unstable as usize;
    }
    let (rm, rs) = mean_std(&raw);
    let (nm, ns) = mean_std(&norm);
    let (am, _) = mean_std(&sizes);
    println!(
        "{} on {} ({episodes} episodes x {steps} steps): score {rm:.2} ± {rs:.2}, normalised {nm:.3} ± {ns:.3}, mean assembly size {am:.2}, unstable episodes {unstable}",
        policy.as_str(),
        args.scenario
    );
    if let Some(path) = out {
        let json = serde_json::json!({
            "scenario": args.scenario, "overrides": args.overrides, "policy": policy.as_str(),
            "episodes": episodes, "steps": steps, "seed": seed,
            "score_mean": rm, "score_std": rs, "normalized_mean": nm, "normalized_std": ns,
            "mean_assembly_size": am, "unstable_episodes": unstable, "scores": raw,
        });
        std::fs::write(path, serde_json::to_string_pretty(&json)?)
            .with_context(|| format!("writing {path}"))?;
    }
    Ok(())
}
