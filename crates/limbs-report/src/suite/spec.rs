//! What a suite run is asked for ([`SuiteSpec`]) and the checks of those settings.

use super::*;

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

impl SuiteSpec {
    /// Checks the numeric options against their ranges (episodes and steps as
    /// [`limbs_sim::EvalSpec::validate`], jobs 1..=256, the limb sweep 0..=256); the error
    /// names the option.
    pub fn validate(&self) -> Result<()> {
        validate_numbers(self)
    }
}

/// Checks the options and that `out` can be written, before any evaluation runs.
pub(crate) fn check(args: &SuiteSpec) -> Result<()> {
    validate_numbers(args)?;
    check_overrides_and_output(args)
}

/// [`SuiteSpec::validate`].
pub(crate) fn validate_numbers(args: &SuiteSpec) -> Result<()> {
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
pub(crate) fn check_overrides_and_output(args: &SuiteSpec) -> Result<()> {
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
