//! `limbs suite`: the options of `limbs_report::suite`, a progress bar, and what it wrote.

use std::path::Path;

use anyhow::Result;
use indicatif::{ProgressBar, ProgressStyle};
use limbs_report::suite::{self, SuiteSpec, Weights};

/// Options of `limbs suite`.
#[derive(clap::Args, Debug, Clone)]
pub struct SuiteArgs {
    /// Root of the models tree (`<task>/<method>/seed<k>/`).
    #[arg(long, default_value = "models")]
    models: String,
    /// Output folder for table1.md, table2.md, results.csv and results.json.
    #[arg(long, default_value = "results")]
    out: String,
    /// Episodes per (model, scenario) pair.
    #[arg(long, default_value_t = 50, value_parser = crate::count_in(1, crate::MAX_EPISODES))]
    episodes: usize,
    /// Steps per episode (the paper's test length).
    #[arg(long, default_value_t = 1200, value_parser = crate::count_in(1, crate::MAX_STEPS))]
    steps: usize,
    /// Seed of every evaluation batch (arena k of a batch: its own stream).
    #[arg(long, default_value_t = 1000)]
    seed: u64,
    /// Sample actions instead of acting with the mean torques and thresholded link
    /// decisions (the default, as in the PPO code the paper built on).
    #[arg(long)]
    sampled: bool,
    /// Evaluations run at once (each is a batch of `episodes` arenas).
    #[arg(long, default_value_t = 2, value_parser = crate::count_in(1, limbs_sim::vec_env::MAX_THREADS))]
    jobs: usize,
    /// Largest limb count of the zero-shot limb sweep of modular policies (0: no sweep).
    #[arg(long, default_value_t = 12, value_parser = crate::count_in(0, 256))]
    limb_sweep: usize,
    /// Print the plan (every pair's key and model folder, and the models skipped) as JSON
    /// and stop: what a scheduler shards (`python -m limbs.cluster suite` does).
    #[arg(long, conflicts_with_all = ["only", "cells_out", "from_cells"])]
    plan: bool,
    /// Evaluate only this pair of the plan (`task/method/seed/scenario[@limbs]`; repeatable).
    /// Needs `--cells-out`: a shard writes cells, not tables.
    #[arg(long, value_name = "KEY", requires = "cells_out")]
    only: Vec<String>,
    /// Write each evaluated pair as its own JSON file in this folder instead of the tables.
    #[arg(long, value_name = "DIR", conflicts_with = "from_cells")]
    cells_out: Option<String>,
    /// Evaluate nothing: read every pair's cell from this folder (written by shards with
    /// `--cells-out`) and write the tables from them, byte-identical to an unsharded run
    /// with the same options.
    #[arg(long, value_name = "DIR")]
    from_cells: Option<String>,
    /// Which weights of each run folder to evaluate: `final` (final.safetensors) or `best`
    /// (best.safetensors, the run's best periodic evaluation: the paper's "best performing
    /// model").
    #[arg(long, value_enum, default_value_t = WeightsArg::Final)]
    weights: WeightsArg,
    /// Scenario override applied on top of every test scenario, after each model's own
    /// (repeatable, `KEY=VALUE` as in `limbs eval --set`): e.g. the engine-default limbs
    /// used before the tasks' limbs were calibrated, listed in docs/environment.md.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// Evaluate only the control across topology changes: every self-assembling model on its
    /// training scenario's test episodes, the reward and the value error in the 10 steps after
    /// each link and each unlink against the steps after no change, written to
    /// topology-changes.{md,csv} (the tables are not rewritten).
    #[arg(long, conflicts_with_all = ["plan", "only", "cells_out", "from_cells"])]
    topology: bool,
}

/// `--weights`: which file of each run folder the suite evaluates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum WeightsArg {
    /// final.safetensors.
    Final,
    /// best.safetensors.
    Best,
}

impl From<&SuiteArgs> for SuiteSpec {
    fn from(a: &SuiteArgs) -> Self {
        SuiteSpec {
            models: a.models.clone(),
            out: a.out.clone(),
            episodes: a.episodes,
            steps: a.steps,
            seed: a.seed,
            sampled: a.sampled,
            jobs: a.jobs,
            limb_sweep: a.limb_sweep,
            weights: match a.weights {
                WeightsArg::Final => Weights::Final,
                WeightsArg::Best => Weights::Best,
            },
            overrides: a.overrides.clone(),
        }
    }
}

/// Runs `limbs suite`.
pub fn run(args: &SuiteArgs) -> Result<()> {
    let spec = SuiteSpec::from(args);
    if args.topology {
        spec.validate()?;
        let window = suite::TOPOLOGY_WINDOW;
        let rows = suite::topology_changes(&spec, window)?;
        suite::write_topology(&rows, &spec, window)?;
        println!(
            "wrote {}/topology-changes.{{md,csv}} ({} models)",
            spec.out,
            rows.len()
        );
        return Ok(());
    }
    let plan = suite::SuitePlan::new(&spec)?;
    if args.plan {
        let skipped: Vec<serde_json::Value> = plan
            .skipped
            .iter()
            .map(|(dir, why)| serde_json::json!({"model": dir, "why": why}))
            .collect();
        let json = serde_json::json!({"pairs": plan.pairs(), "skipped": skipped});
        println!("{}", serde_json::to_string_pretty(&json)?);
        return Ok(());
    }
    let plan = if args.only.is_empty() {
        plan
    } else {
        plan.only(&args.only)?
    };
    let results = match &args.from_cells {
        Some(dir) => suite::read_cells(Path::new(dir), &plan, &spec)?,
        None => evaluate(&spec, &plan)?,
    };
    if let Some(dir) = &args.cells_out {
        let n = suite::write_cells(Path::new(dir), &results, &spec)?;
        println!("{n} evaluations -> {dir}/ (one JSON file per pair)");
        return Ok(());
    }
    let written = suite::write_all(&spec, &results)?;
    println!(
        "{} evaluations -> {}/table1.md, table2.md, tables.csv, results.csv, results.json",
        results.cells.len(),
        args.out
    );
    if written.assembly_panels > 0 {
        println!(
            "morphology at test -> {}/assembly-sizes-test.{{csv,png,svg}}",
            args.out
        );
    }
    if written.limb_sweep {
        println!(
            "{} evaluations -> {}/limb-sweep.{{md,csv,png,svg}}",
            results.sweep.len(),
            args.out
        );
    }
    fail_on_skipped(&plan)
}

/// Evaluates every pair of `plan` with a progress bar.
fn evaluate(spec: &SuiteSpec, plan: &suite::SuitePlan) -> Result<suite::SuiteResults> {
    let bar = ProgressBar::new(plan.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} evaluations  {msg}  ETA {eta}")
            .expect("template"),
    );
    let results = suite::evaluate_all(spec, plan, &|label| {
        bar.set_message(label.to_string());
        bar.inc(1);
    })?;
    bar.finish_and_clear();
    Ok(results)
}

/// Lists the models the plan left out and fails, after the tables of the others are written.
fn fail_on_skipped(plan: &suite::SuitePlan) -> Result<()> {
    if !plan.skipped.is_empty() {
        for (dir, why) in &plan.skipped {
            eprintln!("skipped {}: {why}", dir.display());
        }
        anyhow::bail!(
            "{} model(s) were skipped (listed above); the tables hold the others",
            plan.skipped.len()
        );
    }
    Ok(())
}
