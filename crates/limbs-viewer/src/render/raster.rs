//! Z-buffered, flat-shaded triangle rasterisation into an RGB framebuffer.

use super::camera::{View, NEAR};
use super::math::{cross, dot, normalize, sub, V3};

/// Direction (world, unit after normalising) towards the light.
const SUN: V3 = [-0.35, -0.55, 0.76];
/// Share of the colour that is lit whatever the orientation.
const AMBIENT: f32 = 0.42;

/// An RGB image with a depth buffer; pixel `(x, y)` at index `y * width + x`, y down.
pub struct Framebuffer {
    /// Width (pixels).
    pub width: usize,
    /// Height (pixels).
    pub height: usize,
    /// Colours, 8-bit sRGB.
    pub rgb: Vec<[u8; 3]>,
    /// Inverse camera depth (1/m) of the nearest surface drawn at each pixel; 0 = nothing.
    inv_depth: Vec<f32>,
}

impl Framebuffer {
    /// A framebuffer cleared to `background`.
    pub fn new(width: usize, height: usize, background: [u8; 3]) -> Self {
        Self {
            width,
            height,
            rgb: vec![background; width * height],
            inv_depth: vec![0.0; width * height],
        }
    }

    /// Clears colour to `background` and depth to infinity.
    pub fn clear(&mut self, background: [u8; 3]) {
        self.rgb.fill(background);
        self.inv_depth.fill(0.0);
    }

    /// Draws the world-space triangle `tri` in `color` (sRGB), lit by the fixed sun.
    pub fn triangle(&mut self, view: &View, tri: [V3; 3], color: [u8; 3]) {
        let mut n = normalize(cross(sub(tri[1], tri[0]), sub(tri[2], tri[0])));
        // Shade the side that faces the camera (meshes need no consistent winding).
        if dot(n, sub(view.eye(), tri[0])) < 0.0 {
            n = [-n[0], -n[1], -n[2]];
        }
        let light = AMBIENT + (1.0 - AMBIENT) * dot(n, normalize(SUN)).max(0.0);
        let shaded = color.map(|c| (c as f32 * light).round().clamp(0.0, 255.0) as u8);
        let cam = tri.map(|p| view.to_camera(p));
        // Clip against the near plane (Sutherland–Hodgman, one plane: at most a quad).
        let mut poly: [V3; 4] = [[0.0; 3]; 4];
        let mut len = 0;
        for i in 0..3 {
            let a = cam[i];
            let b = cam[(i + 1) % 3];
            let (ina, inb) = (a[2] >= NEAR, b[2] >= NEAR);
            if ina {
                poly[len] = a;
                len += 1;
            }
            if ina != inb {
                let t = (NEAR - a[2]) / (b[2] - a[2]);
                poly[len] = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), NEAR];
                len += 1;
            }
        }
        for k in 1..len.saturating_sub(1) {
            self.fill(view, [poly[0], poly[k], poly[k + 1]], shaded);
        }
    }

    /// Fills a camera-space triangle (all depths ≥ NEAR) with a flat colour.
    fn fill(&mut self, view: &View, cam: [V3; 3], color: [u8; 3]) {
        let p = cam.map(|c| view.to_pixel(c));
        let iz = cam.map(|c| 1.0 / c[2]);
        let area =
            (p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[1][1] - p[0][1]) * (p[2][0] - p[0][0]);
        if area.abs() < 1e-9 || !area.is_finite() {
            return;
        }
        let min_x = p
            .iter()
            .map(|q| q[0])
            .fold(f32::INFINITY, f32::min)
            .floor()
            .max(0.0) as usize;
        let max_x = p
            .iter()
            .map(|q| q[0])
            .fold(f32::NEG_INFINITY, f32::max)
            .ceil();
        let min_y = p
            .iter()
            .map(|q| q[1])
            .fold(f32::INFINITY, f32::min)
            .floor()
            .max(0.0) as usize;
        let max_y = p
            .iter()
            .map(|q| q[1])
            .fold(f32::NEG_INFINITY, f32::max)
            .ceil();
        if max_x < 0.0 || max_y < 0.0 {
            return;
        }
        let max_x = (max_x as usize).min(self.width.saturating_sub(1));
        let max_y = (max_y as usize).min(self.height.saturating_sub(1));
        let inv_area = 1.0 / area;
        for y in min_y..=max_y {
            let sy = y as f32 + 0.5;
            for x in min_x..=max_x {
                let sx = x as f32 + 0.5;
                // Barycentric weights from edge functions, signed by the triangle's area.
                let w0 = ((p[2][0] - p[1][0]) * (sy - p[1][1])
                    - (p[2][1] - p[1][1]) * (sx - p[1][0]))
                    * inv_area;
                let w1 = ((p[0][0] - p[2][0]) * (sy - p[2][1])
                    - (p[0][1] - p[2][1]) * (sx - p[2][0]))
                    * inv_area;
                let w2 = 1.0 - w0 - w1;
                if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                    continue;
                }
                let z = w0 * iz[0] + w1 * iz[1] + w2 * iz[2];
                let idx = y * self.width + x;
                if z > self.inv_depth[idx] {
                    self.inv_depth[idx] = z;
                    self.rgb[idx] = color;
                }
            }
        }
    }

    /// Averages `factor × factor` blocks into a smaller image (supersampling).
    pub fn downsample(&self, factor: usize) -> Vec<[u8; 3]> {
        if factor <= 1 {
            return self.rgb.clone();
        }
        let (w, h) = (self.width / factor, self.height / factor);
        let mut out = Vec::with_capacity(w * h);
        let n = (factor * factor) as u32;
        for y in 0..h {
            for x in 0..w {
                let mut acc = [0u32; 3];
                for dy in 0..factor {
                    let row = (y * factor + dy) * self.width + x * factor;
                    for px in &self.rgb[row..row + factor] {
                        for c in 0..3 {
                            acc[c] += px[c] as u32;
                        }
                    }
                }
                out.push(acc.map(|a| ((a + n / 2) / n) as u8));
            }
        }
        out
    }
}
