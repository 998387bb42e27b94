//! `Model`: a trained model acting through the Rust agent.

use std::path::Path;

use limbs_policy::{ActionMode, Agent};
use limbs_sim::{Controller, LimbAction, OBS_DIM};
use numpy::{PyArray1, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use crate::convert;

/// A trained model: a run folder (its `final.safetensors`, else its latest checkpoint) or a
/// checkpoint file, loaded with its observation normaliser, acting through
/// `limbs_policy::Agent` exactly as `limbs eval` and `limbs record` do.
#[pyclass(module = "limbs._limbs")]
pub struct Model {
    agent: Agent,
    method: String,
    /// The checkpoint's policy and metadata (its run's config among them), for building its
    /// test scenarios.
    loaded: limbs_train::Loaded,
    path: String,
    num_limbs: usize,
}

#[pymethods]
impl Model {
    /// Loads `path`; `deterministic` acts on the distribution's mode (the suite's setting),
    /// else samples with a stream started by `seed` (see `reset`).
    #[new]
    #[pyo3(signature = (path, deterministic = true, seed = 0))]
    fn new(path: &str, deterministic: bool, seed: u64) -> PyResult<Self> {
        let loaded = limbs_train::load_model(Path::new(path)).map_err(|e| match e {
            limbs_train::TrainError::Io { .. } => PyOSError::new_err(e.to_string()),
            other => PyValueError::new_err(other.to_string()),
        })?;
        let method = loaded.meta.config.method.name().to_string();
        let num_limbs = loaded.policy.layout.num_limbs;
        let mode = if deterministic {
            ActionMode::Deterministic
        } else {
            ActionMode::Sampled
        };
        let mut agent = Agent::new(loaded.policy.clone(), loaded.obs_rms.clone(), mode);
        agent.reset(seed);
        Ok(Self {
            agent,
            method,
            loaded: limbs_train::Loaded {
                optimizer: None,
                resume: None,
                ..loaded
            },
            path: path.to_string(),
            num_limbs,
        })
    }

    /// Restarts the sampling stream from `seed`, as `limbs record --seed` does for its
    /// episode (no effect on deterministic actions).
    fn reset(&mut self, seed: u64) {
        self.agent.reset(seed);
    }

    /// Actions for observations `obs` (`(N, 104)` or `(E, N, 104)` float32, raw as the
    /// arena returns them) under assembly graphs `parents` (`(N,)` or `(E, N)`, per-arena
    /// indices, -1 for none). Returns float32 actions of shape `(..., 5)`: torque x, y, z
    /// (the agent's, before the arena clamps them to [-1, 1]), link and unlink as 1 or -1.
    fn act<'py>(
        &mut self,
        py: Python<'py>,
        obs: PyReadonlyArrayDyn<'py, f32>,
        parents: PyReadonlyArrayDyn<'py, i64>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        let shape = obs.shape().to_vec();
        let (envs, n) = match shape.as_slice() {
            [n, d] if *d == OBS_DIM => (1, *n),
            [e, n, d] if *d == OBS_DIM => (*e, *n),
            _ => {
                return Err(PyValueError::new_err(format!(
                    "obs has shape {shape:?}; expected (N, {OBS_DIM}) or (E, N, {OBS_DIM})"
                )))
            }
        };
        if parents.shape() != &shape[..shape.len() - 1] {
            return Err(PyValueError::new_err(format!(
                "parents has shape {:?}; expected {:?} (one parent per limb of obs)",
                parents.shape(),
                &shape[..shape.len() - 1]
            )));
        }
        if self.num_limbs > 0 && n != self.num_limbs {
            return Err(PyValueError::new_err(format!(
                "this {} model acts for exactly {} limbs; obs has {n}",
                self.method, self.num_limbs
            )));
        }
        if n == 0 {
            return Err(PyValueError::new_err("obs holds no limbs"));
        }
        let raw: Vec<f32> = obs.as_array().iter().copied().collect();
        if let Some(v) = raw.iter().find(|v| !v.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "obs holds {v}: every value must be finite"
            )));
        }
        let mut par = Vec::with_capacity(envs * n);
        for &p in parents.as_array().iter() {
            if p < -1 || p >= n as i64 {
                return Err(PyValueError::new_err(format!(
                    "parents holds {p}; expected -1 or a limb index in 0..{n}"
                )));
            }
            par.push(p as i32);
        }
        let forest = convert::forest(&par, n)?;
        let mut actions = vec![LimbAction::default(); envs * n];
        self.agent.act_rows(&raw, &forest, &mut actions);
        let mut out = Vec::with_capacity(envs * n * convert::ACTION_DIM);
        let switch = |on: bool| if on { 1.0 } else { -1.0 };
        for a in &actions {
            out.extend_from_slice(&a.torque);
            out.push(switch(a.link));
            out.push(switch(a.unlink));
        }
        let mut dims = shape;
        *dims.last_mut().expect("rank >= 2") = convert::ACTION_DIM;
        PyArray1::from_vec(py, out)
            .reshape(dims)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }

    /// The resolved config (JSON) of `scenario` with `overrides` as this model is tested on
    /// it: its body (a fixed chain for the static methods), training overrides and
    /// evaluations' overrides first, as `limbs eval --model` does.
    #[pyo3(signature = (scenario, overrides = Vec::new()))]
    fn test_config(&self, scenario: &str, overrides: Vec<String>) -> PyResult<String> {
        let cfg = self
            .loaded
            .test_scenario(scenario, &overrides)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        serde_json::to_string(&cfg).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }

    /// The method's name (e.g. `"dgn"`, `"monolithic-fixed"`).
    #[getter]
    fn method(&self) -> &str {
        &self.method
    }

    /// The scenario it was trained on.
    #[getter]
    fn training_scenario(&self) -> &str {
        &self.loaded.meta.config.env.scenario
    }

    /// The `--set` overrides it was trained with.
    #[getter]
    fn training_overrides(&self) -> Vec<String> {
        self.loaded.meta.config.env.overrides.clone()
    }

    /// The overrides its periodic evaluations used (`eval.overrides`), which its test
    /// scenarios (`test_config`, `limbs.make_test_env`) apply after the training ones.
    #[getter]
    fn eval_overrides(&self) -> Vec<String> {
        self.loaded.meta.config.eval.overrides.clone()
    }

    /// The path it was loaded from.
    #[getter]
    fn path(&self) -> &str {
        &self.path
    }

    /// The limb count a monolithic model needs, `None` for a DGN (any count).
    #[getter]
    fn num_limbs(&self) -> Option<usize> {
        (self.num_limbs > 0).then_some(self.num_limbs)
    }

    /// Whether it acts on the distribution's mode.
    #[getter]
    fn deterministic(&self) -> bool {
        self.agent.mode() == ActionMode::Deterministic
    }

    /// `limbs eval --model` on this model: `episodes` seeded episodes (batch seed `seed`) of
    /// `steps` steps on `scenario` (default: the training scenario) with `overrides`, acting
    /// deterministically unless `deterministic` is false (default: as loaded). Returns what
    /// `limbs eval --out` writes, as a dict (`score_mean`, `score_std`, `normalized_mean`,
    /// `scores`, ...). The GIL is released while it runs.
    #[pyo3(signature = (scenario = None, episodes = 10, steps = 1200, seed = 0,
                        overrides = Vec::new(), deterministic = None))]
    #[allow(clippy::too_many_arguments)]
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        scenario: Option<String>,
        episodes: usize,
        steps: usize,
        seed: u64,
        overrides: Vec<String>,
        deterministic: Option<bool>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let deterministic = deterministic.unwrap_or(self.deterministic());
        let spec = limbs_sim::EvalSpec {
            episodes,
            steps,
            seed,
        };
        let path = self.path.clone();
        let result = py.detach(|| {
            limbs_cli::evaluate_model(&path, scenario.as_deref(), &overrides, deterministic, spec)
        });
        let e = result.map_err(|e| PyValueError::new_err(format!("{e:#}")))?;
        let text =
            serde_json::to_string(&e.json).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        py.import("json")?.call_method1("loads", (text,))
    }

    /// `limbs record --model` on this model: one episode (arena seed `seed`, at most `steps`
    /// steps) on `scenario` (default: the training scenario) with `overrides`, saved to `out`
    /// (.json, .json.gz, or .html for a replay page only) and, with `html`, also as a replay
    /// page there. Returns the episode as a `limbs.Recording` (which a notebook displays as
    /// the replay page), or `None` when `out` is a page. The GIL is released while it runs.
    #[pyo3(signature = (out = "episode.json".to_string(), scenario = None, seed = 0,
                        steps = 1200, overrides = Vec::new(), deterministic = None, html = None))]
    #[allow(clippy::too_many_arguments)]
    fn record<'py>(
        &self,
        py: Python<'py>,
        out: String,
        scenario: Option<String>,
        seed: u64,
        steps: usize,
        overrides: Vec<String>,
        deterministic: Option<bool>,
        html: Option<String>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let deterministic = deterministic.unwrap_or(self.deterministic());
        let path = self.path.clone();
        let written = out.clone();
        py.detach(|| {
            limbs_cli::record_model(
                &path,
                scenario.as_deref(),
                &overrides,
                deterministic,
                seed,
                steps,
                &out,
                html.as_deref(),
            )
        })
        .map_err(|e| PyValueError::new_err(format!("{e:#}")))?;
        if written.ends_with(".html") {
            return Ok(py.None().into_bound(py));
        }
        py.import("limbs.recording")?
            .getattr("Recording")?
            .call1((written,))
    }
}
