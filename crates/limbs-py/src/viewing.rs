//! Recordings from Python: the replay page (for a notebook's inline display) and renders.

use limbs_cli::viewing::{render_recording, replay_page};
use limbs_viewer::RenderOptions;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// The self-contained 3D replay page (HTML, three.js inlined, no network) of the recording
/// at `episode` (.json or .json.gz), as `limbs replay` writes it.
#[pyfunction]
pub fn replay_html(py: Python<'_>, episode: String) -> PyResult<String> {
    py.detach(|| replay_page(&episode))
        .map_err(|e| PyValueError::new_err(format!("{e:#}")))
}

/// Renders the recording at `episode` to `out` (.gif animated, .png one frame at `start`,
/// .mp4 through ffmpeg) with the software renderer and a camera following the limbs, as
/// `limbs render` does; sizes in pixels. Returns the frames drawn.
#[pyfunction]
#[pyo3(signature = (episode, out, width = 480, height = 360, supersample = 2, start = 0,
                    end = None, every = 2))]
#[allow(clippy::too_many_arguments)]
pub fn render(
    py: Python<'_>,
    episode: String,
    out: String,
    width: usize,
    height: usize,
    supersample: usize,
    start: usize,
    end: Option<usize>,
    every: usize,
) -> PyResult<usize> {
    let opts = RenderOptions {
        width,
        height,
        supersample,
        start,
        end,
        every,
        ..RenderOptions::default()
    };
    py.detach(|| render_recording(&episode, &out, opts))
        .map_err(|e| PyValueError::new_err(format!("{e:#}")))
}
