//! Aggregate: a method's cells on one scenario over its seeds (one table cell).

use super::*;

/// One table cell: a method's score on a scenario, over its seeds (limb lengths).
pub(crate) struct Aggregate {
    /// Mean over seeds of the per-seed mean over episodes, normalised.
    pub(crate) mean: f64,
    /// Std over seeds of the per-seed means (`None` with one seed).
    pub(crate) std_over_seeds: Option<f64>,
    /// Std over episodes: the root mean square of the per-seed stds over episodes.
    pub(crate) std_over_episodes: f64,
    /// Mean raw score (the task's own units).
    pub(crate) raw: f64,
    /// Number of seeds.
    pub(crate) seeds: usize,
}

impl Aggregate {
    /// The spread a table cell shows: over seeds, or over episodes with one seed.
    pub(crate) fn spread(&self) -> f64 {
        self.std_over_seeds.unwrap_or(self.std_over_episodes)
    }
}

/// Aggregates one method's cells on one scenario over seeds; `None` when none was evaluated.
pub(crate) fn over_seeds(cells: &[&Cell]) -> Option<Aggregate> {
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
