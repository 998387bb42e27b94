//! `limbs replay` and `limbs render`, and the shared "save a recording, maybe as HTML" step
//! of `limbs record` and `limbs eval --record`.

use anyhow::{Context, Result};
use limbs_sim::record::Recording;
use limbs_viewer::{render_episode, replay_html, CameraMode, RenderOptions, ReplayData};

/// Writes `rec` to `out` (`.json`, `.json.gz`, or `.html` for a replay page) and, when
/// `html` is given, also a replay page there.
pub fn save_recording(rec: &Recording, out: &str, html: Option<&str>) -> Result<()> {
    if out.ends_with(".html") {
        write_html(rec, out)?;
    } else {
        rec.save(out).with_context(|| format!("writing {out}"))?;
    }
    if let Some(page) = html {
        write_html(rec, page)?;
    }
    Ok(())
}

fn write_html(rec: &Recording, out: &str) -> Result<()> {
    let page = replay_html(&ReplayData::from_recording(rec)?)?;
    limbs_sim::files::write_bytes_atomic(std::path::Path::new(out), page.as_bytes())
        .with_context(|| format!("writing {out}"))?;
    println!("replay page: {out}");
    Ok(())
}

/// `limbs replay EP --out ep.html`.
pub fn replay(episode: &str, out: &str) -> Result<()> {
    let rec = Recording::load(episode)?;
    write_html(&rec, out)
}

/// Options of `limbs render`.
#[derive(clap::Args, Debug, Clone)]
pub struct RenderArgs {
    /// The recorded episode (.json or .json.gz).
    episode: String,
    /// Output: .gif (animated), .png (one frame: --start) or .mp4 (needs ffmpeg).
    #[arg(long)]
    out: String,
    /// Image width in pixels (16 to 4096).
    #[arg(long, default_value_t = 480, value_parser = crate::count_in(16, 4096))]
    width: usize,
    /// Image height in pixels (16 to 4096).
    #[arg(long, default_value_t = 360, value_parser = crate::count_in(16, 4096))]
    height: usize,
    /// Supersampling per axis (1 to 4).
    #[arg(long, default_value_t = 2, value_parser = crate::count_in(1, 4))]
    supersample: usize,
    /// First frame (the frame of a PNG).
    #[arg(long, default_value_t = 0, value_parser = crate::count_in(0, limbs_sim::record::MAX_FRAMES - 1))]
    start: usize,
    /// One past the last frame (default: the end).
    #[arg(long, value_parser = crate::count_in(1, limbs_sim::record::MAX_FRAMES))]
    end: Option<usize>,
    /// Draw every n-th frame.
    #[arg(long, default_value_t = 2, value_parser = crate::count_in(1, limbs_sim::record::MAX_FRAMES))]
    every: usize,
    /// Vertical field of view in degrees (5 to 120).
    #[arg(long, default_value_t = 45.0, value_parser = parse_fov)]
    fov: f32,
    /// Fixed camera position `x,y,z` (m, world); without it the camera follows the limbs.
    #[arg(long, value_parser = parse_v3)]
    eye: Option<[f32; 3]>,
    /// Point a fixed camera looks at, `x,y,z` (m, world).
    #[arg(long, value_parser = parse_v3, requires = "eye")]
    target: Option<[f32; 3]>,
    /// Offset `x,y,z` (m) of a following camera from the limbs' centre.
    #[arg(long, value_parser = parse_v3, default_value = "-6,-6.5,4.5", conflicts_with = "eye")]
    follow_offset: [f32; 3],
}

fn parse_fov(s: &str) -> Result<f32, String> {
    let v: f32 = s.trim().parse().map_err(|e| format!("`{s}`: {e}"))?;
    if (5.0..=120.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{v} is not in 5 to 120 degrees"))
    }
}

fn parse_v3(s: &str) -> Result<[f32; 3], String> {
    let v: Vec<f32> = s
        .split(',')
        .map(|p| p.trim().parse::<f32>().map_err(|e| format!("`{p}`: {e}")))
        .collect::<Result<_, _>>()?;
    match v[..] {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok([x, y, z]),
        _ => Err(format!("expected three finite numbers `x,y,z`, got `{s}`")),
    }
}

impl RenderArgs {
    /// The renderer's options; a fixed camera given no `--target` looks at `centroid`.
    pub fn options(&self, centroid: [f32; 3]) -> RenderOptions {
        let camera = match (self.eye, self.target) {
            (Some(eye), Some(target)) => CameraMode::Fixed { eye, target },
            (Some(eye), None) => CameraMode::Fixed {
                eye,
                target: centroid,
            },
            (None, _) => CameraMode::Follow {
                offset: self.follow_offset,
            },
        };
        RenderOptions {
            width: self.width,
            height: self.height,
            supersample: self.supersample,
            start: self.start,
            end: self.end,
            every: self.every,
            fov_deg: self.fov,
            camera,
        }
    }
}

/// `limbs render EP --out ep.gif`.
pub fn render(args: &RenderArgs) -> Result<()> {
    let rec = Recording::load(&args.episode)?;
    let data = ReplayData::from_recording(&rec)?;
    let opts = args.options(data.centroid(args.start.min(data.frames.saturating_sub(1))));
    let n = render_episode(&data, opts, &args.out)?;
    println!("rendered {n} frame(s) of {} to {}", args.episode, args.out);
    Ok(())
}

/// Renders `episode` (a recording) to `out` (.gif, .png or .mp4) with `opts`, as `limbs
/// render` does (its defaults: [`RenderOptions::default`], a camera following the limbs);
/// returns the frames drawn.
pub fn render_recording(episode: &str, out: &str, opts: RenderOptions) -> Result<usize> {
    let data = ReplayData::from_recording(&Recording::load(episode)?)?;
    opts.validate(limbs_sim::record::MAX_FRAMES)?;
    Ok(render_episode(&data, opts, out)?)
}

/// The self-contained 3D replay page (HTML) of a recording, as `limbs replay` writes it.
pub fn replay_page(episode: &str) -> Result<String> {
    let rec = Recording::load(episode)?;
    Ok(replay_html(&ReplayData::from_recording(&rec)?)?)
}
