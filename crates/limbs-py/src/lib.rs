//! `limbs._limbs`: the native core of the Python package (`python/limbs`).
//!
//! Three classes, each a thin owner of the Rust type it is named after, and a few
//! functions. The Python package builds Gymnasium, Gymnasium-vector and PettingZoo
//! environments on them; users normally import `limbs`, not this module.
//!
//! - [`arena::Arena`]: one [`limbs_sim::Env`] (`reset` / `step` on numpy arrays).
//! - [`batch::Batch`]: one [`limbs_sim::VecEnv`], stepped with the GIL released.
//! - [`model::Model`]: a trained run folder or checkpoint acting through
//!   [`limbs_policy::Agent`], evaluated and recorded as `limbs eval` and `limbs record` do.
//! - [`training::Training`]: a `limbs train` run on a thread of its own, read as an
//!   iterator of its updates.
//! - [`training::cli_main`]: the `limbs` command line itself (the package's `limbs` command);
//!   [`viewing`]: replay pages and renders of recordings.
//!
//! Every error is a Python exception whose message names the problem (the field and the
//! valid range, the expected shape); nothing panics across the boundary on bad input.

#[cfg(feature = "mimalloc")]
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;

pub mod arena;
pub mod batch;
mod convert;
pub mod model;
pub mod training;
pub mod viewing;

pyo3::create_exception!(
    _limbs,
    ClosedError,
    PyRuntimeError,
    "The environment was closed: make a new one."
);

/// A simulation error as the Python exception that fits it: I/O problems are `OSError`,
/// everything else (bad config values, unknown scenarios, bad actions) `ValueError`.
pub(crate) fn sim_err(e: limbs_sim::SimError) -> PyErr {
    match e {
        limbs_sim::SimError::Io { .. } => PyOSError::new_err(e.to_string()),
        other => PyValueError::new_err(other.to_string()),
    }
}

/// The seed of arena `k` in a batch (or a training run) seeded with `seed`: a single
/// [`arena::Arena`] reset with this seed plays the same episode as slot `k`.
#[pyfunction]
fn env_seed(seed: u64, k: usize) -> u64 {
    limbs_sim::vec_env::env_seed(seed, k)
}

/// Names of the shipped scenarios, in the paper's table order.
#[pyfunction]
fn scenario_names() -> Vec<&'static str> {
    limbs_sim::scenario::names()
}

/// The resolved config of a scenario (a shipped name or a `.toml` path) after `overrides`
/// (`key=value` strings, as `limbs --set`), as JSON.
#[pyfunction]
#[pyo3(signature = (scenario, overrides = Vec::new()))]
fn scenario_config(scenario: &str, overrides: Vec<String>) -> PyResult<String> {
    let cfg = convert::resolve(scenario, &overrides)?;
    serde_json::to_string(&cfg).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// The matrix-product kernel the policies act with on this CPU: `"avx512"` or `"avx2"` (the
/// hand-written kernels, which give the same bits and whose every output row is the same
/// whatever the number of rows) or `"gemm"` (the `gemm` crate, whose blocking depends on the
/// row count, so that a batch of arenas can differ from each arena alone in the last bits
/// of float32).
#[pyfunction]
fn matmul_kernel() -> &'static str {
    limbs_policy::fused::linalg::kernel().name()
}

/// The module.
#[pymodule]
fn _limbs(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<arena::Arena>()?;
    m.add_class::<batch::Batch>()?;
    m.add_class::<model::Model>()?;
    m.add_class::<training::Training>()?;
    m.add_function(wrap_pyfunction!(training::cli_main, m)?)?;
    m.add_function(wrap_pyfunction!(viewing::replay_html, m)?)?;
    m.add_function(wrap_pyfunction!(viewing::render, m)?)?;
    m.add("ClosedError", m.py().get_type::<ClosedError>())?;
    m.add("OBS_DIM", limbs_sim::OBS_DIM)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("ACTION_DIM", convert::ACTION_DIM)?;
    m.add_function(wrap_pyfunction!(env_seed, m)?)?;
    m.add_function(wrap_pyfunction!(scenario_names, m)?)?;
    m.add_function(wrap_pyfunction!(scenario_config, m)?)?;
    m.add_function(wrap_pyfunction!(matmul_kernel, m)?)?;
    Ok(())
}
