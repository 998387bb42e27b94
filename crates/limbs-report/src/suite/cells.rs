//! One file per evaluated pair (`--cells`): written as pairs finish, read back to finish
//! or share a run.

use super::*;

/// The file a cell is stored in by [`write_cells`]: its key with `/` as `+`, `.json`.
pub(crate) fn cell_file(key: &str) -> String {
    format!("{}.json", key.replace('/', "+"))
}

/// The options a cell was evaluated with, stored beside it so that a merge cannot mix cells
/// of other episodes, seeds, action modes, weights or scenario overrides into its tables.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct CellOptions {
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
pub(crate) struct CellFile {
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
