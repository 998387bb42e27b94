//! Evaluate: each planned (model, scenario) pair over the test episodes, in parallel.

use super::*;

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

/// What an evaluated pair gives (`None` when the policy cannot run the scenario).
pub(crate) struct Evaluated {
    normalized: Stats,
    raw: Stats,
    mean_assembly_size: f64,
    limbs_by_assembly_size: Vec<f64>,
}

/// The evaluation and a note (unstable episodes, or why not).
pub(crate) type PairResult = (Option<Evaluated>, Option<String>);

/// The model of a pair and the arena it is tested in: its test scenario
/// ([`limbs_train::Loaded::test_scenario`]) with the suite's `--set` and the pair's limb
/// count on top.
pub(crate) fn pair_setup(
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

pub(crate) fn evaluate_pair(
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

/// Every evaluation of a suite run: the table cells and the limb sweep's.
#[derive(Debug, Clone)]
pub struct SuiteResults {
    /// The (model, scenario) pairs of Tables 1 and 2, sorted by task, method, seed, scenario.
    pub cells: Vec<Cell>,
    /// The limb sweep's pairs (each with `limbs` set), in the same order.
    pub sweep: Vec<Cell>,
}

/// Sorts cells by (task, method, seed, scenario, limbs) and splits off the limb sweep's.
pub(crate) fn sorted_results(mut all: Vec<Cell>) -> SuiteResults {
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
