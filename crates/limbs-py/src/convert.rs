//! Conversions between numpy arrays and the simulator's types, with the checks that turn
//! bad input into exceptions naming the problem.

use limbs_sim::{EnvConfig, LimbAction};
use numpy::ndarray::ArrayView2;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::sim_err;

/// Action columns per limb: torque x, y, z (each in [-1, 1], the limb frame), link, unlink
/// (each a switch: > 0 is on).
pub const ACTION_DIM: usize = 5;

/// A scenario (shipped name or `.toml` path) with `overrides` applied.
pub fn resolve(scenario: &str, overrides: &[String]) -> PyResult<EnvConfig> {
    limbs_sim::scenario::load(scenario)
        .and_then(|c| c.with_overrides(overrides))
        .map_err(sim_err)
}

/// Limb actions from rows `[tx, ty, tz, link, unlink]`: `rows` of them, every value finite.
/// `what` names the array in errors (e.g. "action"), `limbs` the limbs per arena for the
/// index in the message.
pub fn actions(
    a: ArrayView2<'_, f32>,
    rows: usize,
    limbs: usize,
    what: &str,
    shape: &str,
) -> PyResult<Vec<LimbAction>> {
    if a.dim() != (rows, ACTION_DIM) {
        return Err(PyValueError::new_err(format!(
            "{what} has shape {:?}; expected {shape} (per limb: torque x, y, z in [-1, 1], link, unlink)",
            a.shape()
        )));
    }
    let mut out = Vec::with_capacity(rows);
    for (r, row) in a.outer_iter().enumerate() {
        if let Some(c) = row.iter().position(|v| !v.is_finite()) {
            let column = ["torque x", "torque y", "torque z", "link", "unlink"][c];
            let place = if rows > limbs {
                format!("arena {}, limb {}", r / limbs, r % limbs)
            } else {
                format!("limb {r}")
            };
            return Err(PyValueError::new_err(format!(
                "{what} holds {} at {place}, {column}: every value must be finite",
                row[c]
            )));
        }
        out.push(LimbAction {
            torque: [row[0], row[1], row[2]],
            link: row[3] > 0.0,
            unlink: row[4] > 0.0,
        });
    }
    Ok(out)
}

/// The parent of every limb of `graphs`, arena after arena, as numpy's default integer
/// (`-1`: none).
pub fn parents_i64<'a>(graphs: impl IntoIterator<Item = &'a limbs_sim::AssemblyGraph>) -> Vec<i64> {
    graphs
        .into_iter()
        .flat_map(|g| g.parents().iter().map(|&p| p as i64))
        .collect()
}

/// A `"same_step"` / `"next_step"` name as the auto-reset mode.
pub fn autoreset(name: &str) -> PyResult<limbs_sim::Autoreset> {
    match name {
        "same_step" => Ok(limbs_sim::Autoreset::SameStep),
        "next_step" => Ok(limbs_sim::Autoreset::NextStep),
        other => Err(PyValueError::new_err(format!(
            "autoreset is {other:?}; expected \"next_step\" or \"same_step\""
        ))),
    }
}

/// The assembly graph of per-arena parent arrays (`parents`, arena-major, `limbs` per
/// arena, values -1 or `0..limbs`), checked to form forests: following parents from any limb
/// reaches a root.
pub fn forest(parents: &[i32], limbs: usize) -> PyResult<limbs_sim::Forest> {
    let mut forest = limbs_sim::Forest::new();
    for (e, arena) in parents.chunks_exact(limbs).enumerate() {
        forest.push_block(arena).map_err(|err| {
            PyValueError::new_err(format!(
                "parents of arena {e}: {err} (an assembly is a tree: no cycle)"
            ))
        })?;
    }
    Ok(forest)
}
