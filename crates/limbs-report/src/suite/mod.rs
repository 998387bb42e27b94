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

//!
//! One step per file: `spec` (what is asked), `protocol` (the paper's tables as data),
//! `plan` (the pairs to evaluate), `evaluate` (the pairs over their test episodes),
//! `aggregate` (a table cell over seeds), `write` (tables, CSV, JSON, figures) and
//! `cells` (one file per finished pair).

mod aggregate;
mod cells;
mod evaluate;
mod figures;
mod plan;
mod protocol;
mod spec;
mod topology;
mod write;

use aggregate::*;
pub use cells::*;
pub use evaluate::*;
pub use plan::*;
pub use protocol::*;
pub use spec::*;
pub use topology::*;
pub use write::*;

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
