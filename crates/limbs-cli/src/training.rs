//! `limbs train` and `limbs eval --model`.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use limbs_train::evaluate::{evaluate, mean_std, EvalSpec};
use limbs_train::trainer::{self, RunOptions};
use limbs_train::TrainConfig;

use crate::ScenarioArgs;

/// Options of `limbs train`.
#[derive(clap::Args, Debug)]
pub struct TrainArgs {
    /// Training config (TOML). Without one: the short stand-up demo `configs/demo.toml`.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Config overrides, `KEY=VALUE` with dotted keys (`ppo.lr=1e-4`, `total_steps=1e6`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// Master seed (overrides the config's).
    #[arg(long)]
    seed: Option<u64>,
    /// Run name (overrides the config's; the run folder is <runs-dir>/<name>).
    #[arg(long)]
    name: Option<String>,
    /// Parent folder of runs.
    #[arg(long, default_value = "runs")]
    runs_dir: PathBuf,
    /// Continue a killed run from its folder's latest checkpoint.
    #[arg(long)]
    resume: Option<PathBuf>,
    /// Hide the progress bar.
    #[arg(long)]
    quiet: bool,
}

/// The demo config, compiled in so that `limbs train` works from any folder.
const DEMO: &str = include_str!("../../../configs/demo.toml");

/// Runs `limbs train`.
pub fn train(args: &TrainArgs) -> Result<()> {
    let mut cfg = if let Some(dir) = &args.resume {
        let text = std::fs::read_to_string(dir.join("config.toml"))
            .with_context(|| format!("reading {}/config.toml", dir.display()))?;
        TrainConfig::from_toml_str(&text, "config.toml")?
    } else {
        match &args.config {
            Some(p) => {
                let text = std::fs::read_to_string(p)
                    .with_context(|| format!("reading {}", p.display()))?;
                TrainConfig::from_toml_str(&text, &p.display().to_string())?
            }
            None => TrainConfig::from_toml_str(DEMO, "configs/demo.toml")?,
        }
    };
    if args.resume.is_some()
        && (!args.overrides.is_empty() || args.seed.is_some() || args.name.is_some())
    {
        bail!("--resume continues a run as configured; it takes no --set, --seed or --name");
    }
    cfg = cfg.with_overrides(&args.overrides)?;
    if let Some(s) = args.seed {
        cfg.seed = s;
    }
    if let Some(n) = &args.name {
        cfg.name = n.clone();
    }
    let opts = RunOptions {
        runs_dir: args.runs_dir.clone(),
        command_line: std::env::args().collect::<Vec<_>>().join(" "),
        resume: args.resume.clone(),
        progress: !args.quiet,
        stop_after_updates: None,
    };
    println!(
        "training {} on {} for {} env steps ({} arenas) -> {}",
        cfg.policy.kind.name(),
        cfg.env.scenario,
        cfg.total_steps,
        cfg.env.num_envs,
        args.resume
            .clone()
            .unwrap_or(args.runs_dir.join(&cfg.name))
            .display()
    );
    let s = trainer::train(cfg, &opts)?;
    let e = &s.final_eval;
    println!(
        "done: {} env steps in {:.0} s ({:.0} steps/s). Evaluation: score {:.2} ± {:.2}, normalised {:.3} ± {:.3}, mean assembly size {:.2}. Run folder: {}",
        s.global_step,
        s.elapsed_s,
        s.global_step as f64 / s.elapsed_s.max(1e-9),
        e.score_mean,
        e.score_std,
        e.normalized_mean,
        e.normalized_std,
        e.mean_assembly_size,
        s.dir.display()
    );
    Ok(())
}

/// The scenario `name` as a trained model is tested on, by `limbs eval`, `limbs record` and
/// `limbs suite`: the model's training overrides (`training`, e.g. the fixed chain of the
/// fixed-body baselines) first, then `extra`, which can change them.
pub(crate) fn model_scenario(
    name: &str,
    training: &[String],
    extra: &[String],
) -> Result<limbs_sim::EnvConfig> {
    let all: Vec<String> = training.iter().chain(extra).cloned().collect();
    limbs_sim::scenario::load(name)?
        .with_overrides(&all)
        .with_context(|| format!("{name} with the model's training overrides"))
}

/// [`model_scenario`] with the command line's `--set`s; says on stderr which training
/// overrides it applied.
fn load_for_model(scenario: &ScenarioArgs, training: &[String]) -> Result<limbs_sim::EnvConfig> {
    if !training.is_empty() {
        eprintln!(
            "applying the model's training overrides before --set: {}",
            training.join(" ")
        );
    }
    model_scenario(&scenario.scenario, training, &scenario.overrides)
}

/// Runs `limbs eval --model`.
pub fn eval_model(
    model: &str,
    scenario: &ScenarioArgs,
    deterministic: bool,
    episodes: usize,
    steps: usize,
    seed: u64,
    out: Option<&str>,
) -> Result<()> {
    if episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    let loaded = trainer::load_model(Path::new(model))?;
    let training_overrides = &loaded.meta.config.env.overrides;
    let env_cfg = load_for_model(scenario, training_overrides)?;
    let r = evaluate(
        &loaded.policy,
        &loaded.obs_rms,
        &env_cfg,
        EvalSpec {
            episodes,
            steps,
            seed,
            deterministic,
        },
        &limbs_policy::cpu(),
    )?;
    let (sm, ss) = mean_std(&r.scores);
    let (nm, ns) = mean_std(&r.normalized);
    let (am, _) = mean_std(&r.assembly_sizes);
    println!(
        "{model} ({}) on {} ({episodes} episodes x {steps} steps): score {sm:.2} ± {ss:.2}, normalised {nm:.3} ± {ns:.3}, mean assembly size {am:.2}, unstable episodes {}",
        loaded.meta.config.policy.kind.name(),
        scenario.scenario,
        r.unstable
    );
    if let Some(path) = out {
        let json = serde_json::json!({
            "model": model, "scenario": scenario.scenario,
            "training_overrides": training_overrides, "overrides": scenario.overrides,
            "episodes": episodes, "steps": steps, "seed": seed, "deterministic": deterministic,
            "score_mean": sm, "score_std": ss, "normalized_mean": nm, "normalized_std": ns,
            "mean_assembly_size": am, "unstable_episodes": r.unstable, "scores": r.scores,
            "normalized_scores": r.normalized,
        });
        std::fs::write(path, serde_json::to_string_pretty(&json)?)
            .with_context(|| format!("writing {path}"))?;
    }
    Ok(())
}

/// Runs `limbs record --model`: one episode of a trained policy (sampling, as in training).
/// Records one episode of a trained model (sampled actions, or means with `deterministic`).
pub fn record_model(
    model: &str,
    scenario: &ScenarioArgs,
    seed: u64,
    steps: usize,
    deterministic: bool,
    out: &str,
    html: Option<&str>,
) -> Result<()> {
    use limbs_policy::dist::sample;
    use limbs_sim::record::Recorder;
    use limbs_sim::{Env, LimbAction};
    use limbs_train::rollout::{forward_rows, log_std_of, to_actions, OBS_CLIP};
    use rand::SeedableRng;
    let loaded = trainer::load_model(Path::new(model))?;
    let mut cfg = load_for_model(scenario, &loaded.meta.config.env.overrides)?;
    cfg.episode.max_steps = cfg.episode.max_steps.max(steps);
    let n = cfg.episode.num_limbs;
    if loaded.policy.num_limbs() != 0 && loaded.policy.num_limbs() != n {
        bail!(
            "a monolithic policy trained on {} limbs cannot control {n}",
            loaded.policy.num_limbs()
        );
    }
    let mut env = Env::new(cfg, seed)?;
    let mut rec = Recorder::new(
        &env,
        &scenario.scenario,
        &format!("{} ({model})", loaded.meta.config.policy.kind.name()),
        seed,
    );
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0xE7A1);
    let log_std = log_std_of(&loaded.policy);
    let device = limbs_policy::cpu();
    let (mut normed, mut samples) = (Vec::new(), Vec::new());
    let mut actions = vec![LimbAction::default(); n];
    for _ in 0..steps {
        loaded
            .obs_rms
            .normalize(env.observations(), OBS_CLIP, &mut normed);
        let outp = forward_rows(&loaded.policy, &normed, env.graph().parents(), n, &device);
        sample(&outp, &log_std, deterministic, &mut rng, &mut samples);
        to_actions(&samples, &mut actions);
        let o = env.step(&actions)?;
        rec.push(&env, &actions);
        if o.terminated || o.truncated {
            break;
        }
    }
    let rec = rec.finish(&env);
    crate::viewing::save_recording(&rec, out, html)?;
    println!(
        "recorded {} steps of {} ({model}) to {out}: score {:.2}, normalised {:.3}, max assembly {}",
        rec.frames.len() - 1,
        scenario.scenario,
        rec.summary.stats.score,
        rec.summary.normalized_score,
        rec.summary.stats.max_assembly_size
    );
    Ok(())
}

/// `limbs plot`: the training curves of a models tree, with the last evaluation per method.
pub fn plot(models: &str, out: &str) -> Result<()> {
    let drawn = limbs_train::compare::training_curves(Path::new(models), Path::new(out))?;
    for (task, curves) in &drawn.tasks {
        for c in curves {
            if let Some(&(step, mean, band)) = c.points.last() {
                println!(
                    "{task} / {} ({} seed(s)): last evaluation at {step} env steps: {mean:.3} ± {band:.3} limb lengths",
                    c.method, c.seeds
                );
            }
        }
    }
    for stem in &drawn.figures {
        println!("wrote {out}/{stem}.png and .svg");
    }
    println!("wrote {out}/training-curves.csv (every method's curve)");
    let (root, dir) = (Path::new(models), Path::new(out));
    let panels = limbs_train::appendix::assembly_sizes_over_training(root, dir)?;
    if !panels.is_empty() {
        println!(
            "wrote {out}/assembly-sizes-training.png, .svg and .csv ({} runs' groups)",
            panels.len()
        );
    }
    let points = limbs_train::appendix::limb_count(root, dir)?;
    for p in &points {
        println!(
            "limb count: {} / monolithic-fixed on {} limbs ({} run(s), {} env steps): {:.3} ± {:.3}",
            p.task, p.limbs, p.runs, p.budget, p.score, p.spread
        );
    }
    if !points.is_empty() {
        println!("wrote {out}/limb-count.png, .svg and .csv");
    }
    Ok(())
}
