//! `Batch`: many arenas stepped together on Rust threads, the GIL released.

use limbs_sim::{Autoreset, VecEnv, OBS_DIM};
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::{convert, sim_err, ClosedError};

/// A batch of arenas of one scenario (`limbs_sim::VecEnv`): arena `k` of a batch reset
/// with seed `s` plays the episode of a single `Arena` reset with `env_seed(s, k)`, which is
/// also how the trainer seeds its arenas. Arrays are arena-major: observations
/// `(E, N, 104)`, parents `(E, N)`, rewards `(E, N)`, flags `(E,)`.
#[pyclass(module = "limbs._limbs")]
pub struct Batch {
    envs: Option<VecEnv>,
    num_limbs: usize,
    num_envs: usize,
    threads: usize,
}

type Arrays<'py> = (Bound<'py, PyArray3<f32>>, Bound<'py, PyArray2<i64>>);

impl Batch {
    fn envs(&self) -> PyResult<&VecEnv> {
        self.envs
            .as_ref()
            .ok_or_else(|| ClosedError::new_err("the vector environment was closed"))
    }

    fn envs_mut(&mut self) -> PyResult<&mut VecEnv> {
        self.envs
            .as_mut()
            .ok_or_else(|| ClosedError::new_err("the vector environment was closed"))
    }

    fn arrays<'py>(&self, py: Python<'py>) -> PyResult<Arrays<'py>> {
        let envs = self.envs()?;
        let (e, n) = (self.num_envs, self.num_limbs);
        let obs = PyArray1::from_slice(py, envs.observations()).reshape([e, n, OBS_DIM])?;
        let parents = convert::parents_i64(envs.envs().iter().map(|env| env.graph()));
        let parents = PyArray1::from_vec(py, parents).reshape([e, n])?;
        Ok((obs, parents))
    }
}

#[pymethods]
impl Batch {
    /// `num_envs` arenas of `scenario` with `overrides`, seeded from `seed`, stepped on
    /// `threads` threads (results are identical for any count); `autoreset` is
    /// `"next_step"` (Gymnasium's default) or `"same_step"` (the trainer's); with several
    /// threads, all but one stay awake for up to `linger_us` microseconds after a step,
    /// waiting for the next (`VecEnv::with_linger`; 0: they sleep at once).
    #[new]
    #[pyo3(signature = (scenario, num_envs, overrides = Vec::new(), seed = 0, threads = 1, autoreset = "next_step", linger_us = 0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        scenario: &str,
        num_envs: usize,
        overrides: Vec<String>,
        seed: u64,
        threads: usize,
        autoreset: &str,
        linger_us: u64,
    ) -> PyResult<Self> {
        let mode = convert::autoreset(autoreset)?;
        if !(1..=256).contains(&threads) {
            return Err(PyValueError::new_err(format!(
                "threads is {threads}; expected 1..=256"
            )));
        }
        if linger_us > 1_000_000 {
            return Err(PyValueError::new_err(format!(
                "linger_us is {linger_us}; expected 0..=1000000 (at most a second)"
            )));
        }
        let cfg = convert::resolve(scenario, &overrides)?;
        let num_limbs = cfg.episode.num_limbs;
        let start = limbs_train::curriculum::start_for(&cfg);
        let envs = VecEnv::with_start(cfg, num_envs, seed, threads, start)
            .map_err(sim_err)?
            .with_autoreset(mode)
            .with_linger(std::time::Duration::from_micros(linger_us));
        Ok(Self {
            envs: Some(envs),
            num_limbs,
            num_envs,
            threads,
        })
    }

    /// Resets the arenas (all, or those where `mask` is true), from `env_seed(seed, k)`
    /// streams when `seed` is given. Returns `(obs, parents)` of the whole batch.
    #[pyo3(signature = (seed = None, mask = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
        mask: Option<PyReadonlyArray1<'py, bool>>,
    ) -> PyResult<Arrays<'py>> {
        let envs = self.envs_mut()?;
        match mask {
            None => envs.reset(seed),
            Some(m) => {
                let m = m.as_slice()?.to_vec();
                envs.reset_masked(&m, seed).map_err(sim_err)?;
            }
        }
        self.arrays(py)
    }

    /// Resets arena `k` alone, its stream restarted from exactly `seed` (as a single `Arena`
    /// reset with `seed`). Returns `(obs, parents)` of the whole batch.
    fn reset_exact<'py>(&mut self, py: Python<'py>, k: usize, seed: u64) -> PyResult<Arrays<'py>> {
        self.envs_mut()?.reset_env(k, Some(seed)).map_err(sim_err)?;
        self.arrays(py)
    }

    /// The current `(obs, parents)` of the whole batch.
    fn observation<'py>(&self, py: Python<'py>) -> PyResult<Arrays<'py>> {
        self.arrays(py)
    }

    /// One step of every arena with `actions` (`(E, N, 5)` float32), the GIL released while
    /// the arenas move. Returns `(obs, parents, rewards, reward, terminated, truncated,
    /// unstable)`: `reward` is each arena's mean limb reward `(E,)` float64.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray3<'py, f32>,
    ) -> PyResult<(
        Bound<'py, PyArray3<f32>>,
        Bound<'py, PyArray2<i64>>,
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
    )> {
        let (e, n) = (self.num_envs, self.num_limbs);
        let a = actions.as_array();
        if a.dim() != (e, n, convert::ACTION_DIM) {
            return Err(PyValueError::new_err(format!(
                "actions have shape {:?}; expected ({e}, {n}, 5) (arenas, limbs, [torque x, y, z, link, unlink])",
                a.shape()
            )));
        }
        let flat = a
            .to_shape((e * n, convert::ACTION_DIM))
            .map_err(|err| PyValueError::new_err(err.to_string()))?;
        let acts = convert::actions(flat.view(), e * n, n, "actions", &format!("({e}, {n}, 5)"))?;
        let envs = self.envs_mut()?;
        py.detach(|| envs.step(&acts)).map_err(sim_err)?;
        let envs = self.envs()?;
        let rewards = envs.rewards();
        let mean: Vec<f64> = rewards
            .chunks_exact(n)
            .map(|c| c.iter().map(|&r| r as f64).sum::<f64>() / n as f64)
            .collect();
        let r = PyArray1::from_slice(py, rewards).reshape([e, n])?;
        let flag = |f: fn(&limbs_sim::StepOutcome) -> bool| {
            PyArray1::from_vec(py, envs.outcomes().iter().map(f).collect())
        };
        let (term, trunc, unst) = (
            flag(|o| o.terminated),
            flag(|o| o.truncated),
            flag(|o| o.unstable),
        );
        let (obs, parents) = self.arrays(py)?;
        Ok((
            obs,
            parents,
            r,
            PyArray1::from_vec(py, mean),
            term,
            trunc,
            unst,
        ))
    }

    /// Final observations and parents of the arenas whose episode ended in the last step
    /// (`(E, N, 104)`, `(E, N)`; stale elsewhere). With next-step auto-reset they equal the
    /// observations that step returned.
    fn final_observation<'py>(&self, py: Python<'py>) -> PyResult<Arrays<'py>> {
        let envs = self.envs()?;
        let (e, n) = (self.num_envs, self.num_limbs);
        let obs = PyArray1::from_slice(py, envs.final_observations()).reshape([e, n, OBS_DIM])?;
        let parents =
            PyArray1::from_vec(py, convert::parents_i64(envs.final_graphs())).reshape([e, n])?;
        Ok((obs, parents))
    }

    /// Episodes finished since the last call, oldest first: dicts with `env`, `score`,
    /// `normalized_score`, `length`, `mean_assembly_size`, `max_assembly_size`, `unstable`.
    fn finished_episodes<'py>(&mut self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let envs = self.envs_mut()?;
        let cfg = envs.envs()[0].config().clone();
        let mut out = Vec::new();
        for f in envs.finished_episodes() {
            let d = PyDict::new(py);
            d.set_item("env", f.env)?;
            d.set_item("score", f.stats.score)?;
            d.set_item(
                "normalized_score",
                f.stats.normalized_score(cfg.task, cfg.limb.length),
            )?;
            d.set_item("length", f.stats.length)?;
            d.set_item("mean_assembly_size", f.stats.mean_assembly_size)?;
            d.set_item("max_assembly_size", f.stats.max_assembly_size)?;
            d.set_item("unstable", f.stats.unstable)?;
            out.push(d);
        }
        Ok(out)
    }

    /// Frees the arenas; any later call raises `ClosedError`. Closing twice is allowed.
    fn close(&mut self) {
        self.envs = None;
    }

    /// Whether `close` was called.
    #[getter]
    fn closed(&self) -> bool {
        self.envs.is_none()
    }

    /// Arenas in the batch (E).
    #[getter]
    fn num_envs(&self) -> usize {
        self.num_envs
    }

    /// Limbs per arena (N).
    #[getter]
    fn num_limbs(&self) -> usize {
        self.num_limbs
    }

    /// Threads the arenas step on.
    #[getter]
    fn threads(&self) -> usize {
        self.threads
    }

    /// `"next_step"` or `"same_step"`.
    #[getter]
    fn autoreset(&self) -> PyResult<&'static str> {
        Ok(match self.envs()?.autoreset() {
            Autoreset::NextStep => "next_step",
            Autoreset::SameStep => "same_step",
        })
    }

    /// Steps before an episode is truncated.
    #[getter]
    fn max_steps(&self) -> PyResult<usize> {
        Ok(self.envs()?.envs()[0].config().episode.max_steps)
    }

    /// The resolved config as JSON.
    fn config_json(&self) -> PyResult<String> {
        serde_json::to_string(self.envs()?.envs()[0].config())
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))
    }
}
