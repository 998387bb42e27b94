//! `Training`: a `limbs train` run on a thread of its own, its updates read as an iterator,
//! and `cli_main`: the whole `limbs` command line in this process.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use limbs_cli::training::TrainRequest;
use limbs_cli::Shipped;
use limbs_train::metrics::{EvalRow, UpdateRow};
use limbs_train::trainer::{RunOptions, RunSummary, UpdateObserver};
use pyo3::exceptions::{PyRuntimeError, PyStopIteration, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The models and training configs the Python package ships (`None`: no such folder).
pub fn shipped(models: Option<String>, configs: Option<String>) -> Shipped {
    Shipped {
        models: models.map(PathBuf::from),
        configs: configs.map(PathBuf::from),
    }
}

/// Runs the `limbs` command line `argv` (the program's name first) in this process, with the
/// GIL released, and returns its exit status: the same code as the `limbs` binary.
#[pyfunction]
#[pyo3(signature = (argv, models = None, configs = None))]
pub fn cli_main(
    py: Python<'_>,
    argv: Vec<String>,
    models: Option<String>,
    configs: Option<String>,
) -> i32 {
    let shipped = shipped(models, configs);
    py.detach(|| limbs_cli::main_with_args(argv, &shipped))
}

/// What the training thread tells the iterator.
type Update = (UpdateRow, Option<EvalRow>);

/// A training run under way on a thread of its own (`limbs.train` and `limbs.Training` in
/// Python). Iterating gives one dict per update (the row `metrics.jsonl` gets, with the
/// update's evaluation under `"eval"` when it had one); the iteration ends with the run.
/// A `KeyboardInterrupt` while waiting asks the run to stop at the end of the update under
/// way, waits for its checkpoint, and is raised again: `--resume` continues it exactly.
#[pyclass(module = "limbs._limbs")]
pub struct Training {
    updates: Mutex<Receiver<Update>>,
    stop: Arc<AtomicBool>,
    worker: Mutex<Option<JoinHandle<anyhow::Result<RunSummary>>>>,
    summary: Mutex<Option<RunSummary>>,
}

impl Training {
    /// Waits for the training thread and keeps its summary; its error as an exception.
    fn join(&self, py: Python<'_>) -> PyResult<()> {
        let handle = self.worker.lock().expect("not poisoned").take();
        let Some(handle) = handle else {
            return Ok(());
        };
        match py.detach(|| handle.join()) {
            Ok(Ok(summary)) => {
                *self.summary.lock().expect("not poisoned") = Some(summary);
                Ok(())
            }
            Ok(Err(e)) => Err(PyValueError::new_err(format!("{e:#}"))),
            Err(_) => Err(PyRuntimeError::new_err("the training thread panicked")),
        }
    }
}

/// A row as a Python dict (through JSON: the names are the log's).
fn as_dict<'py, T: serde::Serialize>(py: Python<'py>, row: &T) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(row).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}

#[pymethods]
impl Training {
    /// Starts the run: a fresh one of `config` (a TOML path, a shipped config's name, or
    /// `None` for the demo) with `overrides`, `seed` and `name` as `limbs train --config
    /// --set --seed --name` take them, into `runs_dir`; or, with `resume`, the run in that
    /// folder continued from its checkpoint. Every check runs on the training thread: a bad
    /// config is raised by the first `next()`.
    #[new]
    #[pyo3(signature = (config = None, overrides = Vec::new(), seed = None, name = None,
                        runs_dir = "runs".to_string(), resume = None, overwrite = false,
                        stop_after_updates = None, command_line = String::new(),
                        models = None, configs = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        config: Option<String>,
        overrides: Vec<String>,
        seed: Option<u64>,
        name: Option<String>,
        runs_dir: String,
        resume: Option<String>,
        overwrite: bool,
        stop_after_updates: Option<usize>,
        command_line: String,
        models: Option<String>,
        configs: Option<String>,
    ) -> PyResult<Self> {
        if stop_after_updates == Some(0) {
            return Err(PyValueError::new_err(
                "stop_after_updates must be at least 1",
            ));
        }
        let request = TrainRequest {
            config: config.map(PathBuf::from),
            overrides,
            seed,
            name,
            resume: resume.map(PathBuf::from),
        };
        let (send, updates) = mpsc::channel::<Update>();
        let send = Mutex::new(send);
        let stop = Arc::new(AtomicBool::new(false));
        let opts = RunOptions {
            runs_dir: PathBuf::from(runs_dir),
            command_line,
            overwrite,
            progress: false,
            stop_after_updates,
            stop: Some(stop.clone()),
            observer: Some(UpdateObserver(Arc::new(move |row, eval| {
                // The iterator may be gone (dropped mid-run): nothing to tell then.
                let _ = send
                    .lock()
                    .expect("not poisoned")
                    .send((row.clone(), eval.cloned()));
            }))),
        };
        let shipped = shipped(models, configs);
        let worker = std::thread::Builder::new()
            .name("limbs-train".into())
            .spawn(move || request.run(&opts, &shipped))
            .map_err(|e| PyRuntimeError::new_err(format!("starting the training thread: {e}")))?;
        Ok(Self {
            updates: Mutex::new(updates),
            stop,
            worker: Mutex::new(Some(worker)),
            summary: Mutex::new(None),
        })
    }

    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __next__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        loop {
            // Checked before every wait, so that a Ctrl-C is seen however fast updates come.
            if let Err(interrupt) = py.check_signals() {
                self.stop.store(true, Ordering::Relaxed);
                self.join(py)?;
                return Err(interrupt);
            }
            let updates = &self.updates;
            let got = py.detach(|| {
                let updates = updates.lock().expect("not poisoned");
                updates.recv_timeout(Duration::from_millis(50))
            });
            match got {
                Ok((row, eval)) => {
                    let d = as_dict(py, &row)?;
                    let eval = match &eval {
                        Some(e) => as_dict(py, e)?,
                        None => py.None().into_bound(py),
                    };
                    d.cast::<PyDict>()?.set_item("eval", eval)?;
                    return Ok(d);
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => {
                    self.join(py)?;
                    return Err(PyStopIteration::new_err(()));
                }
            }
        }
    }

    /// Asks the run to stop at the end of the update under way (with a checkpoint) and
    /// waits for it; the iteration then ends.
    fn stop(&self, py: Python<'_>) -> PyResult<()> {
        self.stop.store(true, Ordering::Relaxed);
        self.join(py)
    }

    /// Whether the run has ended (its thread is done).
    #[getter]
    fn finished(&self) -> bool {
        self.worker
            .lock()
            .expect("not poisoned")
            .as_ref()
            .is_none_or(|h| h.is_finished())
    }

    /// What the ended run reports (`None` while it runs): its folder, env steps, seconds,
    /// last evaluation, and whether it stopped early or had already finished.
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let guard = self.summary.lock().expect("not poisoned");
        let Some(s) = guard.as_ref() else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item("dir", s.dir.to_string_lossy().into_owned())?;
        d.set_item("global_step", s.global_step)?;
        d.set_item("elapsed_s", s.elapsed_s)?;
        let eval = match &s.final_eval {
            Some(e) => as_dict(py, e)?,
            None => py.None().into_bound(py),
        };
        d.set_item("final_eval", eval)?;
        d.set_item("stopped_early", s.stopped_early)?;
        d.set_item("already_finished", s.already_finished)?;
        Ok(Some(d))
    }
}

impl Drop for Training {
    /// A run dropped mid-way stops at the end of its update, with a checkpoint.
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.worker.get_mut().ok().and_then(Option::take) {
            let _ = h.join();
        }
    }
}
