//! `limbs suite`: the paper's Tables 1 and 2 from a models tree. Every (model, scenario)
//! pair is evaluated (50 episodes of 1200 steps by default, the paper's protocol), then the
//! rows are written as Markdown tables with the percentage of training performance
//! retained, the same cells as CSV (`tables.csv`: mean, std over seeds and over episodes)
//! and every per-seed evaluation as CSV and JSON (`results.{csv,json}`).
//!
//! A model of a fixed-body method (`monolithic-fixed`, `dgn-static`) is evaluated with its
//! training overrides (`episode.morphology=chain`) applied on top of each test scenario; a
//! monolithic policy on a scenario with another limb count is `n/a`. Evaluation seeds are
//! fixed, so the suite is deterministic: rerunning it gives the same tables.
//!
//! Beside the tables it writes the appendix's limb sweep (every modular policy, trained on
//! 6 limbs, evaluated zero-shot on its training scenario with 1 to `--limb-sweep` limbs:
//! `limb-sweep.{md,csv,png,svg}`) and the morphology distribution at test (the fraction of
//! limb-steps spent in assemblies of each size, training scenario:
//! `assembly-sizes-test.{csv,png,svg}`).

mod figures;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use crate::training::model_scenario;
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use limbs_train::evaluate::{evaluate, mean_std, EvalSpec};
use limbs_train::trainer::load_model;
use rayon::prelude::*;
use serde::Serialize;

/// One section of a table: a training task, its training scenario and its zero-shot rows.
struct Section {
    task: &'static str,
    title: &'static str,
    training: (&'static str, &'static str),
    zero_shot: &'static [(&'static str, &'static str)],
}

/// Table 1 of the paper: zero-shot generalisation to the number of limbs.
const TABLE1: &[Section] = &[
    Section {
        task: "standup",
        title: "Standing Up Task",
        training: ("Standing Up", "standup"),
        zero_shot: &[
            ("More (2x) Limbs", "standup-more"),
            ("Fewer (.5x) Limbs", "standup-fewer"),
        ],
    },
    Section {
        task: "standup-wind",
        title: "Standing Up in the Wind Task",
        training: ("Stand-Up in Wind", "standup-wind"),
        zero_shot: &[("2x Limbs + (S)Wind", "standup-wind-more")],
    },
    Section {
        task: "locomotion",
        title: "Locomotion Task",
        training: ("Locomotion", "locomotion"),
        zero_shot: &[
            ("More (2x) Limbs", "locomotion-more"),
            ("Fewer (.5x) Limbs", "locomotion-fewer"),
        ],
    },
];

/// Table 2 of the paper: zero-shot generalisation to novel environments.
const TABLE2: &[Section] = &[
    Section {
        task: "standup",
        title: "Standing Up Task",
        training: ("Standing Up", "standup"),
        zero_shot: &[
            ("Water + 2x Limbs", "standup-water-more"),
            ("Winds", "standup-winds"),
            ("Strong Winds", "standup-strong-winds"),
        ],
    },
    Section {
        task: "standup-wind",
        title: "Standing Up in the Wind Task",
        training: ("Stand-Up in Wind", "standup-wind"),
        zero_shot: &[
            ("(S)trong Wind", "standup-wind-strong"),
            ("Water+2x+SWd", "standup-wind-water-more-strong"),
        ],
    },
    Section {
        task: "locomotion",
        title: "Locomotion Task",
        training: ("Locomotion", "locomotion"),
        zero_shot: &[
            ("Water + 2x Limbs", "locomotion-water-more"),
            ("Hurdles", "locomotion-hurdles"),
            ("Gaps in Terrain", "locomotion-gaps"),
            ("Bi-modal Bumps", "locomotion-bimodal"),
            ("Stairs", "locomotion-stairs"),
            ("Inside Valley", "locomotion-valley"),
        ],
    },
];

/// Column order of the tables (methods not present are left out).
const METHODS: &[&str] = &[
    "dgn",
    "dgn-nomsg",
    "dgn-topdown",
    "dgn-both",
    "monolithic-dynamic",
    "monolithic-fixed",
    "dgn-static",
];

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
    #[arg(long, default_value_t = 50)]
    episodes: usize,
    /// Steps per episode (the paper's test length).
    #[arg(long, default_value_t = 1200)]
    steps: usize,
    /// Seed of the first evaluation episode (episode k of a batch: its own stream).
    #[arg(long, default_value_t = 1000)]
    seed: u64,
    /// Sample actions instead of acting with the mean torques and thresholded link
    /// decisions (the default, as in the PPO code the paper built on).
    #[arg(long)]
    sampled: bool,
    /// Evaluations run at once (each is a batch of `episodes` arenas).
    #[arg(long, default_value_t = 2)]
    jobs: usize,
    /// Largest limb count of the zero-shot limb sweep of modular policies (0: no sweep).
    #[arg(long, default_value_t = 12)]
    limb_sweep: usize,
}

/// One evaluated (model, scenario) pair.
#[derive(Debug, Clone, Serialize)]
struct Cell {
    task: String,
    method: String,
    seed: String,
    scenario: String,
    /// Limb count imposed on the scenario (the limb sweep), or `None`: the scenario's own.
    limbs: Option<usize>,
    /// `None` when the policy cannot run the scenario (monolithic, other limb count).
    normalized: Option<Stats>,
    raw: Option<Stats>,
    mean_assembly_size: Option<f64>,
    /// Fraction of limb-steps in assemblies of 1, 2, ... limbs.
    limbs_by_assembly_size: Option<Vec<f64>>,
    note: Option<String>,
}

#[derive(Debug, Clone, Copy, Serialize)]
struct Stats {
    mean: f64,
    std: f64,
}

fn models_of(root: &Path, task: &str) -> Vec<(String, String, PathBuf)> {
    let mut out = Vec::new();
    for &method in METHODS {
        let dir = root.join(task).join(method);
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        let mut seeds: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_dir())
            .collect();
        seeds.sort();
        for s in seeds {
            if !s.join("final.safetensors").exists() {
                eprintln!(
                    "skipping {}: no final.safetensors (still training?)",
                    s.display()
                );
                continue;
            }
            let name = s.file_name().unwrap().to_string_lossy().into_owned();
            out.push((method.to_string(), name, s));
        }
    }
    out
}

/// What an evaluated pair gives (`None` when the policy cannot run the scenario).
struct Evaluated {
    normalized: Stats,
    raw: Stats,
    mean_assembly_size: f64,
    limbs_by_assembly_size: Vec<f64>,
}

/// The evaluation and a note (unstable episodes, or why not).
type PairResult = (Option<Evaluated>, Option<String>);

fn evaluate_pair(
    model: &Path,
    scenario: &str,
    limbs: Option<usize>,
    args: &SuiteArgs,
) -> Result<PairResult> {
    let loaded = load_model(model).with_context(|| format!("loading {}", model.display()))?;
    let limb_count: Vec<String> = limbs
        .map(|k| format!("episode.num_limbs={k}"))
        .into_iter()
        .collect();
    let cfg = model_scenario(scenario, &loaded.meta.config.env.overrides, &limb_count)?;
    let n = cfg.episode.num_limbs;
    if loaded.policy.num_limbs() != 0 && loaded.policy.num_limbs() != n {
        return Ok((
            None,
            Some(format!(
                "monolithic on {} limbs, scenario has {n}",
                loaded.policy.num_limbs()
            )),
        ));
    }
    let spec = EvalSpec {
        episodes: args.episodes,
        steps: args.steps,
        seed: args.seed,
        deterministic: !args.sampled,
    };
    let r = evaluate(
        &loaded.policy,
        &loaded.obs_rms,
        &cfg,
        spec,
        &limbs_policy::cpu(),
    )?;
    let (nm, ns) = mean_std(&r.normalized);
    let (sm, ss) = mean_std(&r.scores);
    let (am, _) = mean_std(&r.assembly_sizes);
    let note = (r.unstable > 0).then(|| format!("{} unstable episodes", r.unstable));
    Ok((
        Some(Evaluated {
            normalized: Stats { mean: nm, std: ns },
            raw: Stats { mean: sm, std: ss },
            mean_assembly_size: am,
            limbs_by_assembly_size: r.limbs_by_assembly_size,
        }),
        note,
    ))
}

/// One table cell: a method's score on a scenario, over its seeds (limb lengths).
struct Aggregate {
    /// Mean over seeds of the per-seed mean over episodes, normalised.
    mean: f64,
    /// Std over seeds of the per-seed means (`None` with one seed).
    std_over_seeds: Option<f64>,
    /// Std over episodes: the root mean square of the per-seed stds over episodes.
    std_over_episodes: f64,
    /// Mean raw score (the task's own units).
    raw: f64,
    /// Number of seeds.
    seeds: usize,
}

impl Aggregate {
    /// The spread a table cell shows: over seeds, or over episodes with one seed.
    fn spread(&self) -> f64 {
        self.std_over_seeds.unwrap_or(self.std_over_episodes)
    }
}

/// Aggregates one method's cells on one scenario over seeds; `None` when none was evaluated.
fn over_seeds(cells: &[&Cell]) -> Option<Aggregate> {
    let vals: Vec<&Cell> = cells
        .iter()
        .copied()
        .filter(|c| c.normalized.is_some())
        .collect();
    if vals.is_empty() {
        return None;
    }
    let norm: Vec<f64> = vals.iter().map(|c| c.normalized.unwrap().mean).collect();
    let raw: Vec<f64> = vals.iter().map(|c| c.raw.unwrap().mean).collect();
    let variance = vals
        .iter()
        .map(|c| c.normalized.unwrap().std.powi(2))
        .sum::<f64>()
        / vals.len() as f64;
    let (mean, std) = mean_std(&norm);
    Some(Aggregate {
        mean,
        std_over_seeds: (vals.len() > 1).then_some(std),
        std_over_episodes: variance.sqrt(),
        raw: mean_std(&raw).0,
        seeds: vals.len(),
    })
}

/// A CSV field: the number in full precision, or empty when there is none.
fn csv_number(x: Option<f64>) -> String {
    x.map(|v| v.to_string()).unwrap_or_default()
}

/// Header of `tables.csv`: one row per cell of Tables 1 and 2.
const TABLES_CSV_HEADER: &str = "table,task,method,scenario,kind,seeds,normalized_mean,\
    std_over_seeds,std_over_episodes,raw_mean,retained_percent\n";

/// Writes one table as Markdown to `path`; returns its cells as `tables.csv` rows.
fn write_table(
    path: &Path,
    title: &str,
    sections: &[Section],
    cells: &[Cell],
    args: &SuiteArgs,
) -> Result<Vec<String>> {
    let table = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut rows_csv = Vec::new();
    let mut md = format!(
        "# {title}\n\nGenerated by `limbs suite --models {} --out {}` ({} episodes x {} steps per cell, {} actions, evaluation seed {}).\n\
         Each cell: normalised score (limb lengths: stand-up = mean top height per step, locomotion = distance) as mean ± std over seeds \
         of the per-seed mean over episodes (with one seed: ± std over its episodes; with several, the std over episodes follows, pooled over seeds), the raw score in brackets, and the percentage of the training-environment score retained (only where that score is positive). \
         `n/a`: a monolithic policy cannot take another limb count; `-`: no model. The same cells: `tables.csv`.\n",
        args.models,
        args.out,
        args.episodes,
        args.steps,
        if args.sampled { "sampled" } else { "deterministic (mean)" },
        args.seed
    );
    for sec in sections {
        let methods: Vec<&str> = METHODS
            .iter()
            .copied()
            .filter(|m| cells.iter().any(|c| c.task == sec.task && c.method == *m))
            .collect();
        md.push_str(&format!("\n## {}\n\n| environment |", sec.title));
        if methods.is_empty() {
            md.push_str(" (no models) |\n|---|---|\n");
        } else {
            for m in &methods {
                md.push_str(&format!(" {m} |"));
            }
            md.push_str(&format!("\n|---|{}\n", "---|".repeat(methods.len())));
        }
        let cell_of = |m: &str, scen: &str| -> Vec<&Cell> {
            cells
                .iter()
                .filter(|c| c.task == sec.task && c.method == m && c.scenario == scen)
                .collect()
        };
        let rows = std::iter::once((sec.training.0, sec.training.1, true))
            .chain(sec.zero_shot.iter().map(|&(l, s)| (l, s, false)));
        for (label, scen, training) in rows {
            let kind = if training { "training" } else { "zero-shot" };
            md.push_str(&format!("| {label} ({kind}: `{scen}`) |"));
            if methods.is_empty() {
                md.push_str(" - |");
            }
            for m in &methods {
                let here = cell_of(m, scen);
                let text = match over_seeds(&here) {
                    None if here.is_empty() => "-".to_string(),
                    None => "n/a".to_string(),
                    Some(a) => {
                        let base = over_seeds(&cell_of(m, sec.training.1)).map(|b| b.mean);
                        let retained = match (training, base) {
                            // A share of a non-positive training score means nothing.
                            (false, Some(b)) if b > 1e-9 => Some(100.0 * a.mean / b),
                            _ => None,
                        };
                        let f = csv_number;
                        rows_csv.push(format!(
                            "{table},{},{m},{scen},{kind},{},{},{},{},{},{}\n",
                            sec.task,
                            a.seeds,
                            a.mean,
                            f(a.std_over_seeds),
                            a.std_over_episodes,
                            a.raw,
                            f(retained)
                        ));
                        let pct = retained.map(|r| format!(" ({r:.0}%)")).unwrap_or_default();
                        let seeds = match a.std_over_seeds {
                            Some(_) => format!(
                                " ({} seeds; episodes ± {:.3})",
                                a.seeds, a.std_over_episodes
                            ),
                            None => String::new(),
                        };
                        format!(
                            "{:.3} ± {:.3} [{:.0}]{pct}{seeds}",
                            a.mean,
                            a.spread(),
                            a.raw
                        )
                    }
                };
                md.push_str(&format!(" {text} |"));
            }
            md.push('\n');
        }
    }
    std::fs::write(path, md).with_context(|| format!("writing {}", path.display()))?;
    Ok(rows_csv)
}

/// Runs the suite.
pub fn run(args: &SuiteArgs) -> Result<()> {
    if args.episodes == 0 || args.steps == 0 || args.jobs == 0 {
        anyhow::bail!("--episodes, --steps and --jobs must be at least 1");
    }
    let root = Path::new(&args.models);
    // Every distinct (task, model, scenario) pair of both tables, then the limb sweep.
    type Key = (String, String, String, String, Option<usize>);
    let mut jobs: BTreeMap<Key, PathBuf> = BTreeMap::new();
    for sec in TABLE1.iter().chain(TABLE2) {
        for (method, seed, dir) in models_of(root, sec.task) {
            for scen in std::iter::once(sec.training.1).chain(sec.zero_shot.iter().map(|z| z.1)) {
                jobs.insert(
                    (
                        sec.task.into(),
                        method.clone(),
                        seed.clone(),
                        scen.into(),
                        None,
                    ),
                    dir.clone(),
                );
            }
            if method.starts_with("dgn") {
                for k in 1..=args.limb_sweep {
                    jobs.insert(
                        (
                            sec.task.into(),
                            method.clone(),
                            seed.clone(),
                            sec.training.1.into(),
                            Some(k),
                        ),
                        dir.clone(),
                    );
                }
            }
        }
    }
    if jobs.is_empty() {
        anyhow::bail!(
            "no models under {} (expected <task>/<method>/seed<k>/)",
            root.display()
        );
    }
    let bar = ProgressBar::new(jobs.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} evaluations  {msg}  ETA {eta}")
            .expect("template"),
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.jobs)
        .build()?;
    let done = Mutex::new(Vec::new());
    let list: Vec<_> = jobs.into_iter().collect();
    pool.install(|| {
        list.par_iter()
            .try_for_each(|((task, method, seed, scen, limbs), dir)| -> Result<()> {
                let (r, note) = evaluate_pair(dir, scen, *limbs, args)?;
                let cell = Cell {
                    task: task.clone(),
                    method: method.clone(),
                    seed: seed.clone(),
                    scenario: scen.clone(),
                    limbs: *limbs,
                    normalized: r.as_ref().map(|x| x.normalized),
                    raw: r.as_ref().map(|x| x.raw),
                    mean_assembly_size: r.as_ref().map(|x| x.mean_assembly_size),
                    limbs_by_assembly_size: r.map(|x| x.limbs_by_assembly_size),
                    note,
                };
                bar.set_message(format!("{task}/{method}/{seed} on {scen}"));
                bar.inc(1);
                done.lock().unwrap().push(cell);
                Ok(())
            })
    })?;
    bar.finish_and_clear();
    let mut all = done.into_inner().unwrap();
    all.sort_by(|a, b| {
        (&a.task, &a.method, &a.seed, &a.scenario, a.limbs).cmp(&(
            &b.task,
            &b.method,
            &b.seed,
            &b.scenario,
            b.limbs,
        ))
    });
    let (sweep, cells): (Vec<Cell>, Vec<Cell>) = all.into_iter().partition(|c| c.limbs.is_some());
    let out = Path::new(&args.out);
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut tables_csv = String::from(TABLES_CSV_HEADER);
    for row in write_table(
        &out.join("table1.md"),
        "Table 1: zero-shot generalisation to the number of limbs",
        TABLE1,
        &cells,
        args,
    )?
    .into_iter()
    .chain(write_table(
        &out.join("table2.md"),
        "Table 2: zero-shot generalisation to novel environments",
        TABLE2,
        &cells,
        args,
    )?) {
        tables_csv.push_str(&row);
    }
    std::fs::write(out.join("tables.csv"), tables_csv)?;
    let mut csv = String::from("task,method,seed,scenario,normalized_mean,normalized_std,raw_mean,raw_std,mean_assembly_size,note\n");
    for c in &cells {
        let f = csv_number;
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{}\n",
            c.task,
            c.method,
            c.seed,
            c.scenario,
            f(c.normalized.map(|s| s.mean)),
            f(c.normalized.map(|s| s.std)),
            f(c.raw.map(|s| s.mean)),
            f(c.raw.map(|s| s.std)),
            f(c.mean_assembly_size),
            c.note.clone().unwrap_or_default()
        ));
    }
    std::fs::write(out.join("results.csv"), csv)?;
    let json = serde_json::json!({
        "episodes": args.episodes, "steps": args.steps, "seed": args.seed,
        "actions": if args.sampled { "sampled" } else { "deterministic" },
        "cells": cells,
    });
    std::fs::write(
        out.join("results.json"),
        serde_json::to_string_pretty(&json)?,
    )?;
    println!(
        "{} evaluations -> {}/table1.md, table2.md, tables.csv, results.csv, results.json",
        cells.len(),
        args.out
    );
    if figures::assembly_sizes_at_test(out, &cells)? > 0 {
        println!(
            "morphology at test -> {}/assembly-sizes-test.{{csv,png,svg}}",
            args.out
        );
    }
    if !sweep.is_empty() {
        figures::limb_sweep(out, &sweep, args)?;
        println!(
            "{} evaluations -> {}/limb-sweep.{{md,csv,png,svg}}",
            sweep.len(),
            args.out
        );
    }
    Ok(())
}
