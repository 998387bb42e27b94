//! Watching recorded episodes (`limbs-episode` JSON, see `docs/recording-format.md`).
//!
//! - [`replay`]: the compact per-frame arrays a viewer needs, derived from a
//!   [`limbs_sim::record::Recording`].
//! - [`html`]: a single self-contained HTML file (three.js bundled in, no network) that plays
//!   an episode with orbit/follow camera, scrubbing, speed and an overlay.
//! - [`render`]: a deterministic CPU rasteriser for the same scene, writing PNG frames,
//!   animated GIFs and (through `ffmpeg`, when installed) MP4 videos.
//!
//! World frame everywhere: metres, Z up, +X forward.

pub mod error;
pub mod html;
pub mod render;
pub mod replay;

pub use error::{ViewerError, ViewerResult};
pub use html::replay_html;
pub use render::{render_episode, Camera, CameraMode, RenderOptions};
pub use replay::ReplayData;
