//! The paper's evaluation protocol (`limbs suite`): Tables 1 and 2 from a models tree. Every (model, scenario)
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

use limbs_policy::{ActionMode, Method};
use limbs_sim::evaluation::mean_std;
use limbs_sim::{evaluate, Controller, EvalSpec};
use limbs_train::load_model;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::{io_err, ReportError};

type Result<T> = std::result::Result<T, ReportError>;

/// One section of a table: a training task, its training scenario and its zero-shot rows.
#[derive(Debug, Clone, Copy)]
pub struct Section {
    /// Task folder of the models tree (`standup`, `standup-wind`, `locomotion`).
    pub task: &'static str,
    /// Section title, as in the paper.
    pub title: &'static str,
    /// Row label and scenario of the training environment.
    pub training: (&'static str, &'static str),
    /// Row labels and scenarios of the zero-shot environments.
    pub zero_shot: &'static [(&'static str, &'static str)],
}

impl Section {
    /// The section's scenarios: its training scenario, then its zero-shot ones.
    pub fn scenarios(&self) -> impl Iterator<Item = &'static str> {
        std::iter::once(self.training.1).chain(self.zero_shot.iter().map(|z| z.1))
    }
}

/// Table 1 of the paper: zero-shot generalisation to the number of limbs.
pub const TABLE1: &[Section] = &[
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
pub const TABLE2: &[Section] = &[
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

/// The paper's numbers for one row of its Tables 1 and 2: raw scores in the paper's own
/// units (stand-up: the summed top height over 1200 steps of its Unity limbs; locomotion:
/// distance), for DGN with messages and the monolithic policy on a dynamic and on a fixed
/// body (`None`: the paper's n/a).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperRow {
    /// The scenario of our row.
    pub scenario: &'static str,
    /// DGN (ours, in the paper).
    pub dgn: f64,
    /// Monolithic policy, dynamic graph.
    pub monolithic_dynamic: Option<f64>,
    /// Monolithic policy, static graph.
    pub monolithic_fixed: Option<f64>,
}

const fn row(
    scenario: &'static str,
    dgn: f64,
    monolithic_dynamic: Option<f64>,
    monolithic_fixed: Option<f64>,
) -> PaperRow {
    PaperRow {
        scenario,
        dgn,
        monolithic_dynamic,
        monolithic_fixed,
    }
}

/// Every row of the paper's Tables 1 and 2 (Pathak et al. 2019), transcribed.
pub const PAPER: &[PaperRow] = &[
    row("standup", 17518.0, Some(4104.0), Some(5351.0)),
    row("standup-more", 19796.0, None, None),
    row("standup-fewer", 10839.0, None, None),
    row("standup-water-more", 16871.0, None, None),
    row("standup-winds", 16803.0, Some(3923.0), Some(4531.0)),
    row("standup-strong-winds", 15853.0, Some(3937.0), Some(4961.0)),
    row("standup-wind", 18423.0, Some(4176.0), Some(4500.0)),
    row("standup-wind-more", 15351.0, None, None),
    row("standup-wind-strong", 17384.0, Some(4010.0), Some(4507.0)),
    row("standup-wind-water-more-strong", 17068.0, None, None),
    row("locomotion", 8.71, Some(0.96), Some(2.96)),
    row("locomotion-more", 5.47, None, None),
    row("locomotion-fewer", 6.64, None, None),
    row("locomotion-water-more", 6.57, None, None),
    row("locomotion-hurdles", 6.39, Some(-0.77), Some(-3.12)),
    row("locomotion-gaps", 3.25, Some(-0.32), Some(2.09)),
    row("locomotion-bimodal", 6.62, Some(-0.56), Some(-0.44)),
    row("locomotion-stairs", 6.6, Some(-8.8), Some(-3.65)),
    row("locomotion-valley", 5.29, Some(0.47), Some(-1.35)),
];

/// The paper's row for `scenario`, if the paper has one.
pub fn paper_row(scenario: &str) -> Option<&'static PaperRow> {
    PAPER.iter().find(|r| r.scenario == scenario)
}

/// What the suite runs and where it writes (`limbs suite`'s options).
#[derive(Debug, Clone, PartialEq)]
pub struct SuiteSpec {
    /// Root of the models tree (`<task>/<method>/seed<k>/`). Default `models`.
    pub models: String,
    /// Output folder for table1.md, table2.md, results.csv and results.json. Default `results`.
    pub out: String,
    /// Episodes per (model, scenario) pair. Default 50 (the paper's).
    pub episodes: usize,
    /// Steps per episode. Default 1200 (the paper's test length).
    pub steps: usize,
    /// Seed of every evaluation batch (arena k of a batch: its own stream). Default 1000.
    pub seed: u64,
    /// Sample actions instead of acting with the mean torques and thresholded link
    /// decisions (the default, as in the PPO code the paper built on). Default false.
    pub sampled: bool,
    /// Evaluations run at once (each is a batch of `episodes` arenas). Default 2.
    pub jobs: usize,
    /// Largest limb count of the zero-shot limb sweep of modular policies (0: no sweep).
    /// Default 12.
    pub limb_sweep: usize,
    /// Which weights of each run folder are evaluated. Default [`Weights::Final`].
    pub weights: Weights,
    /// Scenario overrides (`KEY=VALUE`, as `limbs eval --set`) applied on top of every test
    /// scenario, after each model's own (training overrides, body, `eval.overrides`) and
    /// before the limb sweep's count: e.g. the engine-default limbs used before the
    /// tasks' limbs were calibrated (docs/environment.md, "The tasks' limbs"). Default none.
    pub overrides: Vec<String>,
}

/// Which weights of a run folder the suite evaluates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Weights {
    /// `final.safetensors`: the weights at the end of training.
    #[default]
    Final,
    /// `best.safetensors`: the weights of the run's best periodic evaluation (the paper's
    /// "best performing model from the training").
    Best,
}

/// The line a table's header gains when the suite applied `--set` overrides (empty without,
/// so that those tables stay as they were).
pub(crate) fn overrides_note(overrides: &[String]) -> String {
    if overrides.is_empty() {
        return String::new();
    }
    format!(
        "Scenario overrides on every test scenario (`--set`): `{}`.\n",
        overrides.join("`, `")
    )
}

/// The line a table's header gains when the suite evaluated other weights than the final
/// ones (empty for [`Weights::Final`], so that those tables stay as they were).
pub(crate) fn weights_note(weights: Weights) -> &'static str {
    match weights {
        Weights::Final => "",
        Weights::Best => {
            "Weights: each run's `best.safetensors` (its best periodic evaluation during training, \
             the paper's \"best performing model\"), not its final ones (`--weights best`).\n"
        }
    }
}

impl Weights {
    /// The file of a run folder that holds these weights.
    pub fn file_name(self) -> &'static str {
        match self {
            Weights::Final => "final.safetensors",
            Weights::Best => "best.safetensors",
        }
    }
}

impl Default for SuiteSpec {
    fn default() -> Self {
        Self {
            models: "models".into(),
            out: "results".into(),
            episodes: 50,
            steps: 1200,
            seed: 1000,
            sampled: false,
            jobs: 2,
            limb_sweep: 12,
            weights: Weights::Final,
            overrides: Vec::new(),
        }
    }
}

/// One evaluated (model, scenario) pair.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Cell {
    /// Task folder.
    pub task: String,
    /// Method name.
    pub method: String,
    /// Seed folder (`seed0`, ...).
    pub seed: String,
    /// Test scenario.
    pub scenario: String,
    /// Limb count imposed on the scenario (the limb sweep), or `None`: the scenario's own.
    pub limbs: Option<usize>,
    /// Normalised score over episodes (limb lengths); `None` when the policy cannot run
    /// the scenario (monolithic, other limb count).
    pub normalized: Option<Stats>,
    /// Raw score over episodes (the task's units).
    pub raw: Option<Stats>,
    /// Mean over episodes of the mean assembly size.
    pub mean_assembly_size: Option<f64>,
    /// Fraction of limb-steps in assemblies of 1, 2, ... limbs.
    pub limbs_by_assembly_size: Option<Vec<f64>>,
    /// Unstable episodes, or why the pair was not evaluated.
    pub note: Option<String>,
}

/// Mean and standard deviation over episodes.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct Stats {
    /// Mean.
    pub mean: f64,
    /// Population standard deviation.
    pub std: f64,
}

/// Why the model in `file` (a run folder's weights) cannot stand in a `task`/`method` folder
/// of the tree: it does not load (a corrupt or foreign file), or it was trained with another
/// method or for another task than its folders say. `None`: it can.
fn unfit_model(file: &Path, section: &Section, method: &str) -> Option<String> {
    let loaded = match load_model(file) {
        Ok(l) => l,
        Err(e) => return Some(format!("does not load: {e}")),
    };
    let trained = loaded.meta.config.method;
    if trained.name() != method {
        return Some(format!(
            "holds a {trained} model but sits in a `{method}` folder"
        ));
    }
    let expected = match limbs_sim::scenario::load(section.training.1) {
        Ok(s) => s.task,
        Err(e) => return Some(e.to_string()),
    };
    match loaded.task() {
        Ok(t) if t == expected => None,
        Ok(t) => Some(format!(
            "was trained for the {t:?} task (scenario `{}`) but sits in the `{}` folder ({expected:?})",
            loaded.meta.config.env.scenario, section.task
        )),
        Err(e) => Some(format!("its training scenario does not build: {e}")),
    }
}

/// A model of the tree: (method, seed folder name, path).
type Model = (String, String, PathBuf);

/// A model left out: (path, why).
type Skipped = (PathBuf, String);

/// The models of one task folder, and those skipped.
fn models_of(root: &Path, section: &Section, weights: Weights) -> (Vec<Model>, Vec<Skipped>) {
    let mut out = Vec::new();
    let mut skipped = Vec::new();
    for method in Method::ALL.map(Method::name) {
        let dir = root.join(section.task).join(method);
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        let mut seeds: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_dir())
            .collect();
        seeds.sort();
        for s in seeds {
            let file = s.join(weights.file_name());
            if !file.exists() {
                eprintln!(
                    "skipping {}: no {} (still training?)",
                    s.display(),
                    weights.file_name()
                );
                continue;
            }
            if let Some(why) = unfit_model(&file, section, method) {
                eprintln!("warning: skipping {}: {why}", s.display());
                skipped.push((s, why));
                continue;
            }
            let name = s.file_name().unwrap().to_string_lossy().into_owned();
            out.push((method.to_string(), name, s));
        }
    }
    (out, skipped)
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

/// The model of a pair and the arena it is tested in: its test scenario
/// ([`limbs_train::Loaded::test_scenario`]) with the suite's `--set` and the pair's limb
/// count on top.
fn pair_setup(
    model: &Path,
    scenario: &str,
    limbs: Option<usize>,
    args: &SuiteSpec,
) -> Result<(limbs_train::Loaded, limbs_sim::EnvConfig)> {
    let context = || format!("{} on {scenario}", model.display());
    let loaded =
        load_model(&model.join(args.weights.file_name())).map_err(|source| ReportError::Model {
            context: context(),
            source,
        })?;
    // The plan checked that the model's method and task are its folders' (`unfit_model`).
    let extra: Vec<String> = args
        .overrides
        .iter()
        .cloned()
        .chain(limbs.map(|k| format!("episode.num_limbs={k}")))
        .collect();
    let cfg = loaded
        .test_scenario(scenario, &extra)
        .map_err(|source| ReportError::Model {
            context: context(),
            source,
        })?;
    Ok((loaded, cfg))
}

/// The first frame of every test episode of a pair: the arenas as the suite starts them.
pub struct PairStart {
    /// The pair's key ([`SuitePlan::pairs`]).
    pub key: String,
    /// The method of its model.
    pub method: Method,
    /// The test episodes, before their first action ([`limbs_sim::evaluation::start_episodes`]).
    pub episodes: limbs_sim::VecEnv,
}

fn evaluate_pair(
    model: &Path,
    scenario: &str,
    limbs: Option<usize>,
    args: &SuiteSpec,
) -> Result<PairResult> {
    let (loaded, cfg) = pair_setup(model, scenario, limbs, args)?;
    let n = cfg.episode.num_limbs;
    let mode = if args.sampled {
        ActionMode::Sampled
    } else {
        ActionMode::Deterministic
    };
    let mut agent = loaded.into_agent(mode);
    if let Some(k) = agent.required_limbs().filter(|&k| k != n) {
        return Ok((
            None,
            Some(format!("monolithic on {k} limbs, scenario has {n}")),
        ));
    }
    let spec = EvalSpec {
        episodes: args.episodes,
        steps: args.steps,
        seed: args.seed,
    };
    let r = evaluate(&mut agent, &cfg, spec)?;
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

/// The paper's numbers of a row as a Markdown cell, `n/a` where it had none.
fn paper_cell(scenario: &str) -> String {
    let Some(p) = paper_row(scenario) else {
        return "-".into();
    };
    let f = |x: Option<f64>| x.map_or("n/a".to_string(), |v| v.to_string());
    format!(
        "{} · {} · {}",
        p.dgn,
        f(p.monolithic_dynamic),
        f(p.monolithic_fixed)
    )
}

/// Writes one table as Markdown to `path`; returns its cells as `tables.csv` rows.
fn write_table(
    path: &Path,
    title: &str,
    sections: &[Section],
    cells: &[Cell],
    args: &SuiteSpec,
) -> Result<Vec<String>> {
    let table = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut rows_csv = Vec::new();
    let mut md = format!(
        "# {title}\n\nGenerated by `limbs suite --models {} --out {}` ({} episodes x {} steps per cell, {} actions, evaluation seed {}).\n\
         The last column: the paper's raw scores (its own units, not comparable to ours; compare the percentages). Each cell: normalised score (limb lengths: stand-up = mean top height per step, locomotion = distance) as mean ± std over seeds \
         of the per-seed mean over episodes (with one seed: ± std over its episodes; with several, the std over episodes follows, pooled over seeds), the raw score in brackets, and the percentage of the training-environment score retained (only where that score is positive). \
         `n/a`: a monolithic policy cannot take another limb count; `-`: no model. The same cells: `tables.csv`.\n",
        args.models,
        args.out,
        args.episodes,
        args.steps,
        if args.sampled { "sampled" } else { "deterministic (mean)" },
        args.seed
    );
    md.push_str(weights_note(args.weights));
    md.push_str(&overrides_note(&args.overrides));
    for sec in sections {
        let methods: Vec<&str> = Method::ALL
            .map(Method::name)
            .into_iter()
            .filter(|m| cells.iter().any(|c| c.task == sec.task && c.method == *m))
            .collect();
        md.push_str(&format!("\n## {}\n\n| environment |", sec.title));
        if methods.is_empty() {
            md.push_str(" (no models) |\n|---|---|\n");
        } else {
            for m in &methods {
                md.push_str(&format!(" {m} |"));
            }
            md.push_str(" the paper: DGN · monolithic dynamic · fixed (raw) |");
            md.push_str(&format!("\n|---|{}\n", "---|".repeat(methods.len() + 1)));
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
            if !methods.is_empty() {
                md.push_str(&format!(" {} |", paper_cell(scen)));
            }
            md.push('\n');
        }
    }
    limbs_sim::files::write_bytes_atomic(path, md.as_bytes()).map_err(|e| io_err(path, e))?;
    Ok(rows_csv)
}

/// Every evaluation of a suite run: the table cells and the limb sweep's.
#[derive(Debug, Clone)]
pub struct SuiteResults {
    /// The (model, scenario) pairs of Tables 1 and 2, sorted by task, method, seed, scenario.
    pub cells: Vec<Cell>,
    /// The limb sweep's pairs (each with `limbs` set), in the same order.
    pub sweep: Vec<Cell>,
}

/// The files a suite run wrote, for the caller to announce.
#[derive(Debug, Clone, Default)]
pub struct Written {
    /// Panels of `assembly-sizes-test` (0: not written).
    pub assembly_panels: usize,
    /// Whether `limb-sweep.*` was written.
    pub limb_sweep: bool,
}

impl SuiteSpec {
    /// Checks the numeric options against their ranges (episodes and steps as
    /// [`limbs_sim::EvalSpec::validate`], jobs 1..=256, the limb sweep 0..=256); the error
    /// names the option.
    pub fn validate(&self) -> Result<()> {
        validate_numbers(self)
    }
}

/// Checks the options and that `out` can be written, before any evaluation runs.
fn check(args: &SuiteSpec) -> Result<()> {
    validate_numbers(args)?;
    check_overrides_and_output(args)
}

/// [`SuiteSpec::validate`].
fn validate_numbers(args: &SuiteSpec) -> Result<()> {
    let spec = limbs_sim::EvalSpec {
        episodes: args.episodes,
        steps: args.steps,
        seed: args.seed,
    };
    spec.validate()?;
    for (field, v, range) in [
        ("jobs", args.jobs, 1..=limbs_sim::vec_env::MAX_THREADS),
        ("limb_sweep", args.limb_sweep, 0..=256),
    ] {
        if !range.contains(&v) {
            return Err(ReportError::InvalidOption {
                field: field.into(),
                value: v.to_string(),
                expected: format!("an integer in {}..={}", range.start(), range.end()),
            });
        }
    }
    Ok(())
}

/// The `--set` overrides apply to every table scenario, and `out` can be written.
fn check_overrides_and_output(args: &SuiteSpec) -> Result<()> {
    // Overrides that do not apply to a table's scenario fail now, naming the option (each
    // distinct scenario loaded once, none without overrides).
    if !args.overrides.is_empty() {
        let scenarios: std::collections::BTreeSet<&str> = TABLE1
            .iter()
            .chain(TABLE2)
            .flat_map(Section::scenarios)
            .collect();
        for scenario in scenarios {
            let applied = limbs_sim::scenario::load(scenario)
                .and_then(|env| env.with_overrides(&args.overrides));
            if let Err(e) = applied {
                return Err(ReportError::InvalidOption {
                    field: "--set".into(),
                    value: args.overrides.join(" "),
                    expected: format!("overrides that apply to scenario `{scenario}` ({e})"),
                });
            }
        }
    }
    // A folder that cannot be written fails now, not after every evaluation has run.
    let out = Path::new(&args.out);
    let probe = out.join(".limbs-suite-probe");
    std::fs::create_dir_all(out)
        .and_then(|()| std::fs::write(&probe, b""))
        .and_then(|()| std::fs::remove_file(&probe))
        .map_err(|e| io_err(out, e))?;
    Ok(())
}

/// Every distinct (task, method, seed, scenario, limbs) job of both tables and the sweep.
type Key = (String, String, String, String, Option<usize>);

/// The jobs of a models tree, and the models skipped (path, why).
type Jobs = (BTreeMap<Key, PathBuf>, Vec<Skipped>);

fn jobs_of(args: &SuiteSpec) -> Result<Jobs> {
    let root = Path::new(&args.models);
    let mut jobs: BTreeMap<Key, PathBuf> = BTreeMap::new();
    let mut skipped = Vec::new();
    for sec in TABLE1.iter().chain(TABLE2) {
        let (models, unfit) = models_of(root, sec, args.weights);
        for s in unfit {
            if !skipped.contains(&s) {
                skipped.push(s);
            }
        }
        for (method, seed, dir) in models {
            for scen in sec.scenarios() {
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
            let modular = method.parse::<Method>().is_ok_and(Method::is_modular);
            if modular {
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
        return Err(ReportError::Models {
            root: root.display().to_string(),
            message: if skipped.is_empty() {
                "no models under it (expected <task>/<method>/seed<k>/)".into()
            } else {
                format!("no usable models under it ({} skipped)", skipped.len())
            },
        });
    }
    Ok((jobs, skipped))
}

/// The evaluations of a suite run, planned once: the options checked, `out` found writable
/// and every (task, method, seed, scenario, limbs) pair of the models tree listed.
#[derive(Debug, Clone)]
pub struct SuitePlan {
    jobs: Vec<(Key, PathBuf)>,
    /// Models left out, with why: unreadable, or in a folder of another method or task.
    /// The suite evaluates the rest; the caller reports these and fails at the end.
    pub skipped: Vec<Skipped>,
}

impl SuitePlan {
    /// Checks `args` and lists the evaluations they ask for.
    pub fn new(args: &SuiteSpec) -> Result<Self> {
        check(args)?;
        let (jobs, skipped) = jobs_of(args)?;
        Ok(Self {
            jobs: jobs.into_iter().collect(),
            skipped,
        })
    }

    /// Calls `visit` with the test episodes of every pair of the plan as the suite starts
    /// them, before any action: the protocol's first frames, to check (one pair's arenas
    /// alive at a time).
    pub fn visit_starts(&self, args: &SuiteSpec, mut visit: impl FnMut(PairStart)) -> Result<()> {
        for (key, dir) in &self.jobs {
            let (_, _, _, scenario, limbs) = key;
            let (loaded, cfg) = pair_setup(dir, scenario, *limbs, args)?;
            let spec = EvalSpec {
                episodes: args.episodes,
                steps: args.steps,
                seed: args.seed,
            };
            visit(PairStart {
                key: key_string(key),
                method: loaded.meta.config.method,
                episodes: limbs_sim::evaluation::start_episodes(&cfg, spec)?,
            });
        }
        Ok(())
    }

    /// The number of evaluations.
    pub fn len(&self) -> usize {
        self.jobs.len()
    }

    /// Whether there is nothing to evaluate (never, for a plan [`SuitePlan::new`] made).
    pub fn is_empty(&self) -> bool {
        self.jobs.is_empty()
    }

    /// Every evaluation of the plan by its key ([`pair_key`]) with the folder of its model,
    /// in the plan's order: what a scheduler shards (one job per pair).
    pub fn pairs(&self) -> Vec<PlannedPair> {
        self.jobs
            .iter()
            .map(|(key, dir)| PlannedPair {
                key: key_string(key),
                model: dir.clone(),
            })
            .collect()
    }

    /// The plan narrowed to the pairs named by `keys` (as [`SuitePlan::pairs`] names them);
    /// a key the plan does not hold is an error that names it.
    pub fn only(mut self, keys: &[String]) -> Result<Self> {
        let known: Vec<String> = self.jobs.iter().map(|(k, _)| key_string(k)).collect();
        if let Some(bad) = keys.iter().find(|k| !known.contains(k)) {
            return Err(ReportError::InvalidOption {
                field: "only".into(),
                value: bad.clone(),
                expected: format!(
                    "a pair of this models tree's plan (`limbs suite --plan` lists its {}), as task/method/seed/scenario[@limbs]",
                    known.len()
                ),
            });
        }
        self.jobs.retain(|(k, _)| keys.contains(&key_string(k)));
        Ok(self)
    }
}

/// One evaluation of a [`SuitePlan`]: its key and the model folder it evaluates.
#[derive(Debug, Clone, Serialize)]
pub struct PlannedPair {
    /// `task/method/seed/scenario`, with `@k` appended for the limb sweep's `k` limbs.
    pub key: String,
    /// The model's run folder, as found under the models root.
    pub model: PathBuf,
}

fn key_string((task, method, seed, scenario, limbs): &Key) -> String {
    let sweep = limbs.map(|k| format!("@{k}")).unwrap_or_default();
    format!("{task}/{method}/{seed}/{scenario}{sweep}")
}

/// The key of an evaluated cell, as [`SuitePlan::pairs`] names its pair.
pub fn pair_key(c: &Cell) -> String {
    key_string(&(
        c.task.clone(),
        c.method.clone(),
        c.seed.clone(),
        c.scenario.clone(),
        c.limbs,
    ))
}

/// The file a cell is stored in by [`write_cells`]: its key with `/` as `+`, `.json`.
fn cell_file(key: &str) -> String {
    format!("{}.json", key.replace('/', "+"))
}

/// The options a cell was evaluated with, stored beside it so that a merge cannot mix cells
/// of other episodes, seeds, action modes, weights or scenario overrides into its tables.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct CellOptions {
    episodes: usize,
    steps: usize,
    seed: u64,
    sampled: bool,
    weights: String,
    overrides: Vec<String>,
}

impl CellOptions {
    fn of(args: &SuiteSpec) -> Self {
        Self {
            episodes: args.episodes,
            steps: args.steps,
            seed: args.seed,
            sampled: args.sampled,
            weights: args.weights.file_name().into(),
            overrides: args.overrides.clone(),
        }
    }
}

/// A cell file: the options of its evaluation and the cell.
#[derive(Serialize, Deserialize)]
struct CellFile {
    options: CellOptions,
    cell: Cell,
}

/// Writes every evaluated cell of `results` as its own JSON file in `dir` (named after its
/// pair's key, holding the cell and the options `args` it was evaluated with), for
/// [`read_cells`] to gather: how shards of a suite run travel. Returns the number of files
/// written.
pub fn write_cells(dir: &Path, results: &SuiteResults, args: &SuiteSpec) -> Result<usize> {
    std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    let cells: Vec<&Cell> = results.cells.iter().chain(&results.sweep).collect();
    let options = CellOptions::of(args);
    for c in &cells {
        let path = dir.join(cell_file(&pair_key(c)));
        let file = CellFile {
            options: options.clone(),
            cell: (*c).clone(),
        };
        let text = serde_json::to_string_pretty(&file).expect("serialisable");
        limbs_sim::files::write_bytes_atomic(&path, text.as_bytes())
            .map_err(|e| io_err(&path, e))?;
    }
    Ok(cells.len())
}

/// The cells of every pair of `plan`, read from the files [`write_cells`] wrote in `dir`
/// (by any number of shards): the same [`SuiteResults`] as [`evaluate_all`] gives, so the
/// tables [`write_all`] writes from them are byte-identical. A pair without its file, a file
/// holding another pair, or one evaluated with other options than `args` is an error that
/// names it.
pub fn read_cells(dir: &Path, plan: &SuitePlan, args: &SuiteSpec) -> Result<SuiteResults> {
    let ours = CellOptions::of(args);
    let mut all = Vec::with_capacity(plan.len());
    for (key, _) in &plan.jobs {
        let key = key_string(key);
        let path = dir.join(cell_file(&key));
        let text = limbs_sim::files::read_text_limited(
            &path,
            limbs_sim::files::MAX_LOG_BYTES,
            "suite cell files",
        )
        .map_err(|e| {
            io_err(
                &path,
                format!("{e} (the cell of pair {key}: was it evaluated into this folder?)"),
            )
        })?;
        let CellFile { options, cell } = serde_json::from_str(&text)
            .map_err(|e| io_err(&path, format!("not a suite cell: {e}")))?;
        if options != ours {
            return Err(io_err(
                &path,
                format!(
                    "was evaluated with {options:?}; this merge asks for {ours:?} (give it the shards' options)"
                ),
            ));
        }
        if pair_key(&cell) != key {
            return Err(io_err(
                &path,
                format!("holds the cell of {}, not of {key}", pair_key(&cell)),
            ));
        }
        all.push(cell);
    }
    Ok(sorted_results(all))
}

/// Sorts cells by (task, method, seed, scenario, limbs) and splits off the limb sweep's.
fn sorted_results(mut all: Vec<Cell>) -> SuiteResults {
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
    SuiteResults { cells, sweep }
}

/// Evaluates every pair of `plan` (both tables and the limb sweep), `args.jobs` at once;
/// `progress` is called after each with a label of the pair just done.
pub fn evaluate_all(
    args: &SuiteSpec,
    plan: &SuitePlan,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<SuiteResults> {
    let list = &plan.jobs;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.jobs)
        .build()
        .map_err(|e| ReportError::InvalidOption {
            field: "jobs".into(),
            value: args.jobs.to_string(),
            expected: format!("a thread count the OS grants ({e})"),
        })?;
    let done = Mutex::new(Vec::new());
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
                progress(&format!("{task}/{method}/{seed} on {scen}"));
                done.lock().expect("no panic while holding it").push(cell);
                Ok(())
            })
    })?;
    Ok(sorted_results(
        done.into_inner().expect("no panic while holding it"),
    ))
}

/// Writes the tables (`table1.md`, `table2.md`, `tables.csv`), every cell
/// (`results.csv`, `results.json`), the morphology at test and the limb sweep under
/// `args.out`.
pub fn write_all(args: &SuiteSpec, results: &SuiteResults) -> Result<Written> {
    let SuiteResults { cells, sweep } = results;
    let out = Path::new(&args.out);
    std::fs::create_dir_all(out).map_err(|e| io_err(out, e))?;
    let mut tables_csv = String::from(TABLES_CSV_HEADER);
    for row in write_table(
        &out.join("table1.md"),
        "Table 1: zero-shot generalisation to the number of limbs",
        TABLE1,
        cells,
        args,
    )?
    .into_iter()
    .chain(write_table(
        &out.join("table2.md"),
        "Table 2: zero-shot generalisation to novel environments",
        TABLE2,
        cells,
        args,
    )?) {
        tables_csv.push_str(&row);
    }
    let write = |name: &str, text: String| -> Result<()> {
        let path = out.join(name);
        limbs_sim::files::write_bytes_atomic(&path, text.as_bytes()).map_err(|e| io_err(&path, e))
    };
    write("tables.csv", tables_csv)?;
    let mut csv = String::from("task,method,seed,scenario,normalized_mean,normalized_std,raw_mean,raw_std,mean_assembly_size,note\n");
    for c in cells {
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
    write("results.csv", csv)?;
    let json = serde_json::json!({
        "episodes": args.episodes, "steps": args.steps, "seed": args.seed,
        "actions": if args.sampled { "sampled" } else { "deterministic" },
        "overrides": args.overrides,
        "cells": cells,
    });
    write(
        "results.json",
        serde_json::to_string_pretty(&json).expect("serialisable"),
    )?;
    let assembly_panels = figures::assembly_sizes_at_test(out, cells)?;
    if !sweep.is_empty() {
        figures::limb_sweep(out, sweep, args)?;
    }
    Ok(Written {
        assembly_panels,
        limb_sweep: !sweep.is_empty(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_row_of_both_tables_has_the_papers_numbers_and_no_more() {
        let rows: Vec<&str> = TABLE1
            .iter()
            .chain(TABLE2)
            .flat_map(|s| std::iter::once(s.training.1).chain(s.zero_shot.iter().map(|z| z.1)))
            .collect();
        for r in &rows {
            assert!(paper_row(r).is_some(), "no paper row for {r}");
            limbs_sim::scenario::load(r).expect("a shipped scenario");
        }
        for p in PAPER {
            assert!(rows.contains(&p.scenario), "{} is in no table", p.scenario);
        }
        // Spot checks against the paper: Table 1's stand-up DGN and Table 2's gaps row.
        assert_eq!(paper_row("standup").unwrap().dgn, 17518.0);
        assert_eq!(
            paper_row("locomotion-gaps").unwrap().monolithic_fixed,
            Some(2.09)
        );
    }
}
