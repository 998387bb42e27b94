//! A deterministic software renderer of recorded episodes: the HTML viewer's scene (terrain
//! tiles, limbs coloured by assembly, dark motor ends, white free ends, yellow joints) drawn
//! on the CPU with a z-buffer, so that the same recording and options always give the same
//! pixels on the same machine. Writes PNG (one frame), GIF, and MP4 through `ffmpeg`.

mod camera;
mod encode;
mod math;
mod raster;
mod scene;

pub use camera::{Camera, View};
pub use raster::Framebuffer;

use crate::error::{io_err, ViewerError, ViewerResult};
use crate::replay::ReplayData;
use math::{add, V3};

/// Sky colour behind the scene (sRGB).
const SKY: [u8; 3] = [223, 232, 239];
/// Sky colour under water (sRGB).
const WATER_SKY: [u8; 3] = [29, 79, 115];

/// How the camera moves over the episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CameraMode {
    /// Looks at the (smoothed) centre of the limbs from `offset` (m, world) away.
    Follow {
        /// Eye position relative to the target (m, world).
        offset: V3,
    },
    /// A fixed camera.
    Fixed {
        /// Eye position (m, world).
        eye: V3,
        /// Point looked at (m, world).
        target: V3,
    },
}

/// What to render and how.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptions {
    /// Output width (pixels), 16..=4096.
    pub width: usize,
    /// Output height (pixels), 16..=4096.
    pub height: usize,
    /// Supersampling factor per axis (1 = none), 1..=4.
    pub supersample: usize,
    /// First frame drawn (also the frame of a PNG).
    pub start: usize,
    /// One past the last frame drawn; `None` = the end of the episode.
    pub end: Option<usize>,
    /// Draw every `every`-th frame (≥ 1); the animation still plays in real time.
    pub every: usize,
    /// Vertical field of view (degrees), 5..=120.
    pub fov_deg: f32,
    /// The camera.
    pub camera: CameraMode,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            width: 480,
            height: 360,
            supersample: 2,
            start: 0,
            end: None,
            every: 2,
            fov_deg: 45.0,
            camera: CameraMode::Follow {
                offset: [-6.0, -6.5, 4.5],
            },
        }
    }
}

impl RenderOptions {
    /// Checks every field against its valid range for an episode of `frames` frames.
    pub fn validate(&self, frames: usize) -> ViewerResult<()> {
        let bad = |field: &'static str, value: String, expected: &str| {
            Err(ViewerError::InvalidOption {
                field,
                value,
                expected: expected.to_string(),
            })
        };
        if !(16..=4096).contains(&self.width) {
            return bad("width", self.width.to_string(), "16 to 4096 pixels");
        }
        if !(16..=4096).contains(&self.height) {
            return bad("height", self.height.to_string(), "16 to 4096 pixels");
        }
        if !(1..=4).contains(&self.supersample) {
            return bad("supersample", self.supersample.to_string(), "1 to 4");
        }
        if self.every == 0 {
            return bad("every", "0".into(), "at least 1");
        }
        if !(5.0..=120.0).contains(&self.fov_deg) {
            return bad("fov", self.fov_deg.to_string(), "5 to 120 degrees");
        }
        let finite = |v: V3| v.iter().all(|x| x.is_finite() && x.abs() <= 1e6);
        let far_enough = |a: V3, b: V3| {
            let d: f32 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
            d.sqrt() >= 0.01
        };
        let show = |v: V3| format!("{},{},{}", v[0], v[1], v[2]);
        match self.camera {
            CameraMode::Fixed { eye, target } => {
                if !finite(eye) {
                    return bad("eye", show(eye), "finite coordinates within 1e6 m");
                }
                if !finite(target) || !far_enough(eye, target) {
                    return bad(
                        "target",
                        show(target),
                        "finite coordinates within 1e6 m, at least 0.01 m from the eye",
                    );
                }
            }
            CameraMode::Follow { offset } => {
                if !finite(offset) || !far_enough(offset, [0.0; 3]) {
                    return bad(
                        "follow-offset",
                        show(offset),
                        "a finite offset at least 0.01 m long",
                    );
                }
            }
        }
        if self.start >= frames {
            return bad(
                "start",
                self.start.to_string(),
                &format!("0 to {} (frames in the episode)", frames - 1),
            );
        }
        if let Some(end) = self.end {
            if end <= self.start || end > frames {
                return bad(
                    "end",
                    end.to_string(),
                    &format!("{} to {frames}", self.start + 1),
                );
            }
        }
        Ok(())
    }
}

/// Renders frames of one episode, keeping the static terrain and the follow state.
pub struct Renderer<'a> {
    data: &'a ReplayData,
    opts: RenderOptions,
    terrain: Vec<scene::Tri>,
    limbs: Vec<scene::Tri>,
    fb: Framebuffer,
    /// Smoothed follow target (m, world) and the frame it was last advanced to.
    follow: (V3, usize),
}

/// Point a following camera looks at for frame `k`: the limbs' centroid, raised to at least
/// one limb length so that a standing assembly stays in view.
fn focus(data: &ReplayData, k: usize) -> V3 {
    let c = data.centroid(k);
    [c[0], c[1], c[2].max(data.limb.length * 0.6)]
}

impl<'a> Renderer<'a> {
    /// A renderer of `data` with validated `opts`.
    pub fn new(data: &'a ReplayData, opts: RenderOptions) -> ViewerResult<Self> {
        opts.validate(data.frames)?;
        let ss = opts.supersample;
        Ok(Self {
            data,
            opts,
            terrain: scene::terrain_triangles(data),
            limbs: Vec::new(),
            fb: Framebuffer::new(opts.width * ss, opts.height * ss, SKY),
            follow: (focus(data, 0), 0),
        })
    }

    /// The camera used for frame `k` (following cameras are smoothed over the frames before
    /// it, so frames must be asked for in increasing order for a smooth video; any order gives
    /// the same image for the same `k`).
    pub fn camera(&mut self, k: usize) -> Camera {
        let (eye, target) = match self.opts.camera {
            CameraMode::Fixed { eye, target } => (eye, target),
            CameraMode::Follow { offset } => {
                if k < self.follow.1 {
                    self.follow = (focus(self.data, 0), 0);
                }
                while self.follow.1 < k {
                    self.follow.1 += 1;
                    let c = focus(self.data, self.follow.1);
                    let t = &mut self.follow.0;
                    for d in 0..3 {
                        t[d] += 0.05 * (c[d] - t[d]);
                    }
                }
                (add(self.follow.0, offset), self.follow.0)
            }
        };
        Camera {
            eye,
            target,
            fov_deg: self.opts.fov_deg,
            width: self.opts.width * self.opts.supersample,
            height: self.opts.height * self.opts.supersample,
        }
    }

    /// Draws frame `k` and returns its pixels (`width × height`, row-major, sRGB).
    pub fn frame(&mut self, k: usize) -> Vec<[u8; 3]> {
        let camera = self.camera(k);
        let view = camera.view();
        self.fb.clear(if self.data.water { WATER_SKY } else { SKY });
        for &(tri, color) in &self.terrain {
            self.fb.triangle(&view, tri, color);
        }
        scene::limb_triangles(self.data, k, &mut self.limbs);
        for &(tri, color) in &self.limbs {
            self.fb.triangle(&view, tri, color);
        }
        let mut px = self.fb.downsample(self.opts.supersample);
        // A thin progress bar along the bottom edge: elapsed share of the episode.
        let (w, h) = (self.opts.width, self.opts.height);
        let filled = ((k + 1) * w) / self.data.frames.max(1);
        for y in h.saturating_sub(3)..h {
            for x in 0..w {
                px[y * w + x] = if x < filled {
                    [255, 212, 0]
                } else {
                    [40, 40, 40]
                };
            }
        }
        px
    }

    /// The frames an animation draws.
    pub fn frame_indices(&self) -> impl Iterator<Item = usize> {
        let end = self.opts.end.unwrap_or(self.data.frames);
        (self.opts.start..end).step_by(self.opts.every)
    }
}

/// Renders `data` to `out`: `.png` (the frame `opts.start`), `.gif` (animated, looping) or
/// `.mp4` (H.264 through `ffmpeg`, which must be on the PATH). Returns the frames written.
/// The file appears whole or not at all: it is written beside `out` under a temporary name
/// and renamed over it at the end, so a failed render (a full disk, ffmpeg failing) leaves a
/// file already at `out` as it was.
pub fn render_episode(data: &ReplayData, opts: RenderOptions, out: &str) -> ViewerResult<usize> {
    let mut r = Renderer::new(data, opts)?;
    let lower = out.to_ascii_lowercase();
    let out_path = std::path::Path::new(out);
    let write = |bytes: &[u8]| {
        limbs_sim::files::write_bytes_atomic(out_path, bytes).map_err(|e| io_err(out, e))
    };
    if lower.ends_with(".png") {
        let px = r.frame(opts.start);
        write(&encode::png_bytes(opts.width, opts.height, &px)?)?;
        Ok(1)
    } else if lower.ends_with(".gif") {
        let delay_cs = ((data.dt * opts.every as f32) * 100.0).round().max(2.0) as u16;
        let frames: Vec<usize> = r.frame_indices().collect();
        let mut gif = encode::GifWriter::new(opts.width, opts.height, delay_cs)?;
        for &k in &frames {
            gif.frame(&r.frame(k))?;
        }
        write(&gif.finish()?)?;
        Ok(frames.len())
    } else if lower.ends_with(".mp4") {
        let fps = 1.0 / (data.dt * opts.every as f32);
        let frames: Vec<usize> = r.frame_indices().collect();
        // ffmpeg writes the temporary file (its name ends in the same `.mp4`).
        limbs_sim::files::replace_atomically(
            out_path,
            |at| {
                let at = at.to_string_lossy();
                let mut mp4 = encode::Mp4Writer::spawn(&at, opts.width, opts.height, fps)?;
                for &k in &frames {
                    mp4.frame(&r.frame(k))?;
                }
                mp4.finish()
            },
            |e| io_err(out, e),
        )?;
        Ok(frames.len())
    } else {
        Err(ViewerError::InvalidOption {
            field: "out",
            value: out.to_string(),
            expected: "a path ending in .png, .gif or .mp4".into(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_camera_that_cannot_look_anywhere_is_refused() {
        let fixed = |eye, target| RenderOptions {
            camera: CameraMode::Fixed { eye, target },
            ..RenderOptions::default()
        };
        let e = fixed([1.0; 3], [1.0; 3])
            .validate(10)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("target") && e.contains("0.01 m from the eye"),
            "{e}"
        );
        let e = fixed([f32::NAN, 0.0, 0.0], [0.0; 3])
            .validate(10)
            .unwrap_err();
        assert!(e.to_string().contains("eye"), "{e}");
        let follow = RenderOptions {
            camera: CameraMode::Follow { offset: [0.0; 3] },
            ..RenderOptions::default()
        };
        assert!(follow
            .validate(10)
            .unwrap_err()
            .to_string()
            .contains("follow-offset"));
        fixed([0.0, 0.0, 10.0], [0.0; 3]).validate(10).unwrap();
        RenderOptions::default().validate(10).unwrap();
    }
}
