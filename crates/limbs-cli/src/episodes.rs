//! `limbs scenarios`, `limbs record` and `limbs eval`: one path each for every kind of
//! controller — a trained model (`--model`) or a hand-written one (`--policy`).

use std::path::Path;

use anyhow::{Context, Result};
use limbs_policy::ActionMode;
use limbs_sim::controllers::{Controller, RandomController, UprightController};
use limbs_sim::evaluation::evaluate_from;
use limbs_sim::record::record_episode;
use limbs_sim::{scenario, EnvConfig, EvalSpec};
use limbs_train::curriculum::start_for;

use crate::{PolicyName, ScenarioArgs};

/// Who acts: a trained model or a hand-written policy.
pub struct Actor<'a> {
    /// A run folder or checkpoint file; `None`: `policy` acts.
    pub model: Option<&'a str>,
    /// The hand-written policy acting when there is no model.
    pub policy: PolicyName,
    /// With a model: mean torques and thresholded link decisions instead of sampling.
    pub deterministic: bool,
}

/// A controller ready to act, the scenario it acts in and its label; built once per command
/// and used by both `eval` and its `--record`.
pub struct Acting {
    controller: Box<dyn Controller>,
    env: EnvConfig,
    /// The scenario acted in: `--scenario`, else the model's training scenario (or standup).
    scenario: String,
    label: String,
    /// What `--out` says of who acted: the model's path, method, training overrides and
    /// action mode, or the hand-written policy's name.
    provenance: serde_json::Map<String, serde_json::Value>,
}

impl Actor<'_> {
    /// Builds the controller and the scenario it acts in: for a model, the scenario as the
    /// model is tested on (its training overrides and body, its evaluations' overrides, then
    /// `--set`), announced on stderr; for a hand-written policy, the scenario with `--set`.
    pub fn prepare(&self, args: &ScenarioArgs) -> Result<Acting> {
        let Some(model) = self.model else {
            let controller: Box<dyn Controller> = match self.policy {
                PolicyName::Random => Box::new(RandomController::new(0)),
                PolicyName::Scripted => Box::new(UprightController::default()),
            };
            let mut provenance = serde_json::Map::new();
            provenance.insert("policy".into(), self.policy.as_str().into());
            return Ok(Acting {
                controller,
                env: args.load()?,
                scenario: args
                    .scenario
                    .clone()
                    .unwrap_or_else(|| ScenarioArgs::DEFAULT.into()),
                label: self.policy.as_str().into(),
                provenance,
            });
        };
        let loaded = limbs_train::load_model(Path::new(model))?;
        let cfg = &loaded.meta.config;
        let method = cfg.method;
        let training = cfg.env.overrides.clone();
        let evaluation = cfg.eval.overrides.clone();
        let fixed = method.body() == limbs_policy::Body::FixedChain;
        if !training.is_empty() || !evaluation.is_empty() || fixed {
            let listed = |what: &str, overrides: &[String]| {
                if overrides.is_empty() {
                    String::new()
                } else {
                    format!(", {what} {}", overrides.join(" "))
                }
            };
            let start = |o: &String| {
                o.trim_start().starts_with("episode.start_")
                    || o.trim_start().starts_with("episode.chain_length")
            };
            eprintln!(
                "testing as trained, before --set: the {method} body{}{}{}{}",
                if fixed { " (a fixed chain)" } else { "" },
                listed("training overrides", &training),
                if training.iter().any(start) {
                    ", episodes starting as the scenario's do (the training start curriculum is not tested)"
                } else {
                    ""
                },
                listed("then its evaluations' overrides", &evaluation),
            );
        }
        let scenario = args
            .scenario
            .clone()
            .unwrap_or_else(|| cfg.env.scenario.clone());
        let env = loaded
            .test_scenario(&scenario, &args.overrides)
            .with_context(|| format!("{scenario} as {model} is tested on it"))?;
        let mode = if self.deterministic {
            ActionMode::Deterministic
        } else {
            ActionMode::Sampled
        };
        let mut provenance = serde_json::Map::new();
        provenance.insert("model".into(), model.into());
        provenance.insert("method".into(), method.name().into());
        provenance.insert("training_overrides".into(), training.into());
        provenance.insert("eval_overrides".into(), evaluation.into());
        provenance.insert("deterministic".into(), self.deterministic.into());
        Ok(Acting {
            controller: Box::new(loaded.into_agent(mode)),
            env,
            scenario,
            label: format!("{method} ({model})"),
            provenance,
        })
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

/// Records one episode (arena seed `seed`) of whoever acts.
pub fn record(
    a: &mut Acting,
    seed: u64,
    steps: usize,
    out: &str,
    html: Option<&str>,
) -> Result<()> {
    let rec = record_episode(
        a.controller.as_mut(),
        a.env.clone(),
        start_for(&a.env),
        seed,
        steps,
        &a.scenario,
        &a.label,
    )?;
    crate::viewing::save_recording(&rec, out, html)?;
    println!(
        "recorded {} steps of {} ({}) to {out}: score {:.2}, normalised {:.3}, max assembly {}",
        rec.frames.len() - 1,
        a.scenario,
        a.label,
        rec.summary.stats.score,
        rec.summary.normalized_score,
        rec.summary.stats.max_assembly_size
    );
    Ok(())
}

/// Evaluates whoever acts over `spec.episodes` seeded episodes stepped together: the line
/// `limbs eval` prints, and what its `--out` holds (the summary, every episode's score and
/// who acted) as JSON.
fn evaluation(
    a: &mut Acting,
    args: &ScenarioArgs,
    spec: EvalSpec,
) -> Result<(String, serde_json::Value)> {
    let r = evaluate_from(a.controller.as_mut(), &a.env, &start_for(&a.env), spec)?;
    let s = r.summary();
    let EvalSpec {
        episodes,
        steps,
        seed,
    } = spec;
    let line = format!(
        "{} on {} ({episodes} episodes x {steps} steps): score {:.2} ± {:.2}, normalised {:.3} ± {:.3}, mean assembly size {:.2}, unstable episodes {}",
        a.label,
        a.scenario,
        s.score_mean,
        s.score_std,
        s.normalized_mean,
        s.normalized_std,
        s.mean_assembly_size,
        r.unstable
    );
    let mut json = serde_json::json!({
        "scenario": a.scenario, "overrides": args.overrides,
        "episodes": episodes, "steps": steps, "seed": seed,
        "score_mean": s.score_mean, "score_std": s.score_std,
        "normalized_mean": s.normalized_mean, "normalized_std": s.normalized_std,
        "mean_assembly_size": s.mean_assembly_size, "unstable_episodes": r.unstable,
        "scores": r.scores, "normalized_scores": r.normalized,
    });
    let fields = json.as_object_mut().expect("an object");
    fields.extend(a.provenance.clone());
    Ok((line, json))
}

/// Evaluates whoever acts over `episodes` seeded episodes stepped together.
pub fn eval(
    a: &mut Acting,
    args: &ScenarioArgs,
    episodes: usize,
    steps: usize,
    seed: u64,
    out: Option<&str>,
) -> Result<()> {
    let spec = EvalSpec {
        episodes,
        steps,
        seed,
    };
    let (line, json) = evaluation(a, args, spec)?;
    println!("{line}");
    if let Some(path) = out {
        let text = serde_json::to_string_pretty(&json)?;
        limbs_sim::files::write_bytes_atomic(Path::new(path), text.as_bytes())
            .with_context(|| format!("writing {path}"))?;
    }
    Ok(())
}

/// A trained model evaluated as `limbs eval --model` evaluates it.
#[derive(Debug, Clone)]
pub struct ModelEvaluation {
    /// The line `limbs eval` prints.
    pub summary: String,
    /// What `limbs eval --out` writes.
    pub json: serde_json::Value,
}

/// A trained model acting as `limbs eval --model` and `limbs record --model` prepare it,
/// with the scenario arguments it acts under.
fn model_acting(
    model: &str,
    scenario: Option<&str>,
    overrides: &[String],
    deterministic: bool,
) -> Result<(ScenarioArgs, Acting)> {
    let args = ScenarioArgs {
        scenario: scenario.map(str::to_string),
        overrides: overrides.to_vec(),
    };
    let actor = Actor {
        model: Some(model),
        policy: PolicyName::Scripted,
        deterministic,
    };
    let acting = actor.prepare(&args)?;
    Ok((args, acting))
}

/// `limbs eval --model MODEL [--scenario S] [--set ...] [--deterministic]` with `spec`'s
/// episodes, steps and seed, as a value: the model tested on `scenario` (default: the one it
/// was trained on) exactly as the command tests it.
pub fn evaluate_model(
    model: &str,
    scenario: Option<&str>,
    overrides: &[String],
    deterministic: bool,
    spec: EvalSpec,
) -> Result<ModelEvaluation> {
    spec.validate()?;
    let (args, mut acting) = model_acting(model, scenario, overrides, deterministic)?;
    let (summary, json) = evaluation(&mut acting, &args, spec)?;
    Ok(ModelEvaluation { summary, json })
}

/// `limbs record --model MODEL [--scenario S] [--set ...] [--deterministic] --seed SEED
/// --steps STEPS --out OUT [--html HTML]`: one episode of the model, saved.
#[allow(clippy::too_many_arguments)]
pub fn record_model(
    model: &str,
    scenario: Option<&str>,
    overrides: &[String],
    deterministic: bool,
    seed: u64,
    steps: usize,
    out: &str,
    html: Option<&str>,
) -> Result<()> {
    anyhow::ensure!(
        (1..=crate::MAX_RECORDED_STEPS).contains(&steps),
        "steps must be in 1..={}",
        crate::MAX_RECORDED_STEPS
    );
    let (_, mut acting) = model_acting(model, scenario, overrides, deterministic)?;
    record(&mut acting, seed, steps, out, html)
}
