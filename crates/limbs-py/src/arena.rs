//! `Arena`: one environment of N limbs.

use limbs_sim::{Env, EnvConfig, Task, OBS_DIM};
use limbs_train::curriculum::start_for;
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray2};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::{convert, sim_err, ClosedError};

/// One arena (`limbs_sim::Env`). `reset` and `step` return numpy arrays: observations
/// `(N, 104)` float32 in each limb's frame (see docs/environment.md), parents `(N,)` int64
/// (the index of the limb holding this limb's child end, -1 for none).
#[pyclass(module = "limbs._limbs")]
pub struct Arena {
    env: Option<Env>,
    scenario: String,
}

impl Arena {
    /// An arena of `cfg`, first episode from `seed`; `scenario` labels it.
    pub fn from_config(cfg: EnvConfig, seed: u64, scenario: &str) -> PyResult<Self> {
        Ok(Self {
            env: Some(Env::with_start(cfg.clone(), seed, start_for(&cfg)).map_err(sim_err)?),
            scenario: scenario.to_string(),
        })
    }

    fn env(&self) -> PyResult<&Env> {
        self.env
            .as_ref()
            .ok_or_else(|| ClosedError::new_err("the arena was closed"))
    }

    fn env_mut(&mut self) -> PyResult<&mut Env> {
        self.env
            .as_mut()
            .ok_or_else(|| ClosedError::new_err("the arena was closed"))
    }
}

type Observation<'py> = (Bound<'py, PyArray2<f32>>, Bound<'py, PyArray1<i64>>);

fn observation<'py>(py: Python<'py>, env: &Env) -> PyResult<Observation<'py>> {
    let n = env.num_limbs();
    let obs = PyArray1::from_slice(py, env.observations()).reshape([n, OBS_DIM])?;
    let parents = PyArray1::from_vec(py, convert::parents_i64([env.graph()]));
    Ok((obs, parents))
}

#[pymethods]
impl Arena {
    /// An arena of `scenario` (a shipped name or a `.toml` path) with `overrides`
    /// (`key=value`, as `limbs --set`), its first episode from `seed`.
    #[new]
    #[pyo3(signature = (scenario, overrides = Vec::new(), seed = 0))]
    fn new(scenario: &str, overrides: Vec<String>, seed: u64) -> PyResult<Self> {
        Self::from_config(convert::resolve(scenario, &overrides)?, seed, scenario)
    }

    /// An arena of a resolved config given as JSON (`scenario_config`'s output).
    #[staticmethod]
    #[pyo3(signature = (config_json, seed = 0, scenario = "custom"))]
    fn from_json(config_json: &str, seed: u64, scenario: &str) -> PyResult<Self> {
        let cfg: EnvConfig = serde_json::from_str(config_json)
            .map_err(|e| pyo3::exceptions::PyValueError::new_err(format!("config: {e}")))?;
        cfg.validate().map_err(sim_err)?;
        Self::from_config(cfg, seed, scenario)
    }

    /// Starts a new episode: from `seed` (the same seed, the same episode as `limbs record
    /// --seed`), or continuing the arena's random stream. Returns `(obs, parents)`.
    #[pyo3(signature = (seed = None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> PyResult<Observation<'py>> {
        let env = self.env_mut()?;
        env.reset(seed);
        observation(py, env)
    }

    /// One control step with `actions` (`(N, 5)` float32: torque x, y, z in [-1, 1], link,
    /// unlink; a switch is on when > 0). Returns `(obs, parents, rewards, reward,
    /// terminated, truncated, unstable)`: per-limb rewards `(N,)` float32 and their mean
    /// (float, the step's share of the episode score).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<i64>>,
        Bound<'py, PyArray1<f32>>,
        f64,
        bool,
        bool,
        bool,
    )> {
        let env = self.env_mut()?;
        let n = env.num_limbs();
        let acts = convert::actions(actions.as_array(), n, n, "action", &format!("({n}, 5)"))?;
        if env.is_done() {
            return Err(PyRuntimeError::new_err(
                "step after the episode ended (terminated or truncated): call reset() first",
            ));
        }
        let o = env.step(&acts).map_err(sim_err)?;
        let rewards = env.rewards();
        let mean = rewards.iter().map(|&r| r as f64).sum::<f64>() / n as f64;
        let r = PyArray1::from_slice(py, rewards);
        let (obs, parents) = observation(py, env)?;
        Ok((obs, parents, r, mean, o.terminated, o.truncated, o.unstable))
    }

    /// Totals of the current episode: `score` (the sum of the steps' mean rewards),
    /// `normalized_score` (in limb lengths), `length`, `mean_assembly_size`,
    /// `max_assembly_size`, `unstable`.
    fn episode_stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let env = self.env()?;
        let s = env.episode_stats();
        let cfg = env.config();
        let d = PyDict::new(py);
        d.set_item("score", s.score)?;
        d.set_item(
            "normalized_score",
            s.normalized_score(cfg.task, cfg.limb.length),
        )?;
        d.set_item("length", s.length)?;
        d.set_item("mean_assembly_size", s.mean_assembly_size)?;
        d.set_item("max_assembly_size", s.max_assembly_size)?;
        d.set_item("unstable", s.unstable)?;
        Ok(d)
    }

    /// The arena as the software renderer of `limbs render` draws it (a camera following the
    /// limbs' centroid; colour = assembly, dark = motor end, white = free end): `(height,
    /// width, 3)` uint8 RGB. `width` and `height` in pixels, 16..=4096.
    #[pyo3(signature = (width = 480, height = 360))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        width: usize,
        height: usize,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let env = self.env()?;
        let rec = limbs_sim::record::Recorder::new(env, &self.scenario, "python", 0).finish(env);
        let view_err =
            |e: limbs_viewer::ViewerError| pyo3::exceptions::PyValueError::new_err(e.to_string());
        let data = limbs_viewer::ReplayData::from_recording(&rec).map_err(view_err)?;
        let opts = limbs_viewer::RenderOptions {
            width,
            height,
            ..Default::default()
        };
        let mut renderer = limbs_viewer::render::Renderer::new(&data, opts).map_err(view_err)?;
        let px: Vec<u8> = renderer.frame(0).into_iter().flatten().collect();
        PyArray1::from_vec(py, px).reshape([height, width, 3])
    }

    /// Frees the arena; any later call raises `ClosedError`. Closing twice is allowed.
    fn close(&mut self) {
        self.env = None;
    }

    /// Whether `close` was called.
    #[getter]
    fn closed(&self) -> bool {
        self.env.is_none()
    }

    /// Limbs in the arena (N).
    #[getter]
    fn num_limbs(&self) -> PyResult<usize> {
        Ok(self.env()?.num_limbs())
    }

    /// Steps before an episode is truncated.
    #[getter]
    fn max_steps(&self) -> PyResult<usize> {
        Ok(self.env()?.config().episode.max_steps)
    }

    /// Control step in seconds.
    #[getter]
    fn dt(&self) -> PyResult<f32> {
        Ok(self.env()?.config().world.dt)
    }

    /// `"standup"` or `"locomotion"`.
    #[getter]
    fn task(&self) -> PyResult<&'static str> {
        Ok(match self.env()?.config().task {
            Task::Standup => "standup",
            Task::Locomotion => "locomotion",
        })
    }

    /// Limb length in metres (tip to tip).
    #[getter]
    fn limb_length(&self) -> PyResult<f32> {
        Ok(self.env()?.config().limb.length)
    }

    /// The scenario label given at construction.
    #[getter]
    fn scenario(&self) -> &str {
        &self.scenario
    }

    /// The resolved config as JSON.
    fn config_json(&self) -> PyResult<String> {
        serde_json::to_string(self.env()?.config())
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }
}
