//! Plan: the pairs a suite evaluates (every model of the tree on every scenario of its
//! section, and the limb sweep), with the models that cannot stand where they are.

use super::*;

/// Why the model in `file` (a run folder's weights) cannot stand in a `task`/`method` folder
/// of the tree: it does not load (a corrupt or foreign file), or it was trained with another
/// method or for another task than its folders say. `None`: it can.
pub(crate) fn unfit_model(file: &Path, section: &Section, method: &str) -> Option<String> {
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
pub(crate) type Model = (String, String, PathBuf);

/// A model left out: (path, why).
pub(crate) type Skipped = (PathBuf, String);

/// The models of one task folder, and those skipped.
pub(crate) fn models_of(
    root: &Path,
    section: &Section,
    weights: Weights,
) -> (Vec<Model>, Vec<Skipped>) {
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

/// Every distinct (task, method, seed, scenario, limbs) job of both tables and the sweep.
pub(crate) type Key = (String, String, String, String, Option<usize>);

/// The jobs of a models tree, and the models skipped (path, why).
pub(crate) type Jobs = (BTreeMap<Key, PathBuf>, Vec<Skipped>);

pub(crate) fn jobs_of(args: &SuiteSpec) -> Result<Jobs> {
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
    pub(crate) jobs: Vec<(Key, PathBuf)>,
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

pub(crate) fn key_string((task, method, seed, scenario, limbs): &Key) -> String {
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
