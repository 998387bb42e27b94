//! Encoding frames: PNG and GIF (fixed 252-colour palette with ordered dithering, so that
//! the output is a pure function of the pixels) into memory, for the caller to write
//! atomically, and MP4 through an `ffmpeg` child process writing the path it is given.

use std::io::Write;
use std::process::{Child, Command, Stdio};

use crate::error::{ViewerError, ViewerResult};

fn enc_err(format: &'static str, e: impl std::fmt::Display) -> ViewerError {
    ViewerError::Encode {
        format,
        message: e.to_string(),
    }
}

/// One RGB frame as the bytes of an 8-bit PNG.
pub fn png_bytes(width: usize, height: usize, px: &[[u8; 3]]) -> ViewerResult<Vec<u8>> {
    let mut bytes = Vec::new();
    let mut enc = png::Encoder::new(&mut bytes, width as u32, height as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().map_err(|e| enc_err("png", e))?;
    w.write_image_data(px.as_flattened())
        .map_err(|e| enc_err("png", e))?;
    w.finish().map_err(|e| enc_err("png", e))?;
    Ok(bytes)
}

/// Levels per channel of the GIF palette (6 × 7 × 6 = 252 colours).
const LEVELS: [usize; 3] = [6, 7, 6];
/// 4 × 4 Bayer matrix, thresholds in sixteenths.
const BAYER: [[u8; 4]; 4] = [[0, 8, 2, 10], [12, 4, 14, 6], [3, 11, 1, 9], [15, 7, 13, 5]];

fn palette() -> Vec<u8> {
    let mut p = Vec::with_capacity(256 * 3);
    for r in 0..LEVELS[0] {
        for g in 0..LEVELS[1] {
            for b in 0..LEVELS[2] {
                for (v, n) in [(r, LEVELS[0]), (g, LEVELS[1]), (b, LEVELS[2])] {
                    p.push((v * 255 / (n - 1)) as u8);
                }
            }
        }
    }
    p.resize(256 * 3, 0);
    p
}

/// Maps a frame to palette indices with ordered dithering.
fn quantize(width: usize, px: &[[u8; 3]]) -> Vec<u8> {
    px.iter()
        .enumerate()
        .map(|(i, c)| {
            let (x, y) = (i % width, i / width);
            let t = (BAYER[y % 4][x % 4] as f32 + 0.5) / 16.0 - 0.5;
            let mut idx = 0usize;
            for ch in 0..3 {
                let n = (LEVELS[ch] - 1) as f32;
                let v = (c[ch] as f32 / 255.0 * n + t).round().clamp(0.0, n) as usize;
                idx = idx * LEVELS[ch] + v;
            }
            idx as u8
        })
        .collect()
}

/// An animated, looping GIF being encoded frame by frame, in memory.
pub struct GifWriter {
    enc: gif::Encoder<Vec<u8>>,
    width: usize,
    height: usize,
    delay_cs: u16,
}

impl GifWriter {
    /// Starts a GIF in which each frame shows for `delay_cs` hundredths of a second.
    pub fn new(width: usize, height: usize, delay_cs: u16) -> ViewerResult<Self> {
        let mut enc = gif::Encoder::new(Vec::new(), width as u16, height as u16, &palette())
            .map_err(|e| enc_err("gif", e))?;
        enc.set_repeat(gif::Repeat::Infinite)
            .map_err(|e| enc_err("gif", e))?;
        Ok(Self {
            enc,
            width,
            height,
            delay_cs,
        })
    }

    /// Appends one RGB frame.
    pub fn frame(&mut self, px: &[[u8; 3]]) -> ViewerResult<()> {
        let mut f = gif::Frame::from_indexed_pixels(
            self.width as u16,
            self.height as u16,
            quantize(self.width, px),
            None,
        );
        f.delay = self.delay_cs;
        self.enc.write_frame(&f).map_err(|e| enc_err("gif", e))
    }

    /// The whole file's bytes.
    pub fn finish(self) -> ViewerResult<Vec<u8>> {
        self.enc.into_inner().map_err(|e| enc_err("gif", e))
    }
}

/// An MP4 (H.264, yuv420p) written by an `ffmpeg` child fed raw RGB frames.
pub struct Mp4Writer {
    child: Child,
    path: String,
}

impl Mp4Writer {
    /// Starts `ffmpeg`; a clear error when it is not installed.
    pub fn spawn(path: &str, width: usize, height: usize, fps: f32) -> ViewerResult<Self> {
        let child = Command::new("ffmpeg")
            .args([
                "-y",
                "-loglevel",
                "error",
                "-f",
                "rawvideo",
                "-pix_fmt",
                "rgb24",
                "-s",
            ])
            .arg(format!("{width}x{height}"))
            .arg("-r")
            .arg(format!("{fps}"))
            .args(["-i", "-", "-an", "-c:v", "libx264", "-pix_fmt", "yuv420p"])
            .args(["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2"])
            .arg(path)
            .stdin(Stdio::piped())
            .spawn()
            .map_err(|e| {
                enc_err(
                    "mp4",
                    format!("could not start ffmpeg ({e}); install ffmpeg (e.g. `apt install ffmpeg`) or write .gif"),
                )
            })?;
        Ok(Self {
            child,
            path: path.to_string(),
        })
    }

    /// Sends one RGB frame.
    pub fn frame(&mut self, px: &[[u8; 3]]) -> ViewerResult<()> {
        let stdin = self
            .child
            .stdin
            .as_mut()
            .ok_or_else(|| enc_err("mp4", "ffmpeg's stdin is closed"))?;
        stdin
            .write_all(px.as_flattened())
            .map_err(|e| enc_err("mp4", e))
    }

    /// Closes the stream and waits for `ffmpeg`.
    pub fn finish(mut self) -> ViewerResult<()> {
        drop(self.child.stdin.take());
        let status = self.child.wait().map_err(|e| enc_err("mp4", e))?;
        if status.success() {
            Ok(())
        } else {
            Err(enc_err(
                "mp4",
                format!("ffmpeg failed writing {} ({status})", self.path),
            ))
        }
    }
}
