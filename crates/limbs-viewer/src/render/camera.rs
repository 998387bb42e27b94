//! The pinhole camera of the software renderer: Z up, looking from `eye` at `target`.

use super::math::{cross, dot, normalize, sub, V3};

/// A perspective camera. Positions in metres, world frame; `fov_deg` is the vertical field
/// of view in degrees; the image is `width × height` pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Camera position (m, world).
    pub eye: V3,
    /// Point looked at (m, world).
    pub target: V3,
    /// Vertical field of view (degrees).
    pub fov_deg: f32,
    /// Image width (pixels).
    pub width: usize,
    /// Image height (pixels).
    pub height: usize,
}

/// Distance (m) in front of the eye below which geometry is clipped.
pub const NEAR: f32 = 0.05;

/// The camera's orthonormal basis and focal length, ready to project points.
#[derive(Debug, Clone, Copy)]
pub struct View {
    eye: V3,
    right: V3,
    up: V3,
    forward: V3,
    focal: f32,
    cx: f32,
    cy: f32,
}

impl Camera {
    /// The view transform of this camera.
    pub fn view(&self) -> View {
        let forward = normalize(sub(self.target, self.eye));
        let mut right = cross(forward, [0.0, 0.0, 1.0]);
        if dot(right, right) < 1e-8 {
            right = [1.0, 0.0, 0.0]; // looking straight down or up
        }
        let right = normalize(right);
        let up = cross(right, forward);
        let half = (self.fov_deg.to_radians() / 2.0).tan();
        View {
            eye: self.eye,
            right,
            up,
            forward,
            focal: (self.height as f32 / 2.0) / half,
            cx: self.width as f32 / 2.0,
            cy: self.height as f32 / 2.0,
        }
    }
}

impl View {
    /// World point → camera space `[x right, y up, z depth]` (m).
    pub fn to_camera(&self, p: V3) -> V3 {
        let d = sub(p, self.eye);
        [dot(d, self.right), dot(d, self.up), dot(d, self.forward)]
    }

    /// Camera-space point (depth ≥ [`NEAR`]) → pixel coordinates `[x, y]`, y down.
    pub fn to_pixel(&self, c: V3) -> [f32; 2] {
        [
            self.cx + c[0] / c[2] * self.focal,
            self.cy - c[1] / c[2] * self.focal,
        ]
    }

    /// World point → pixel coordinates, or `None` behind the near plane.
    pub fn project(&self, p: V3) -> Option<[f32; 2]> {
        let c = self.to_camera(p);
        (c[2] >= NEAR).then(|| self.to_pixel(c))
    }

    /// Camera position (m, world).
    pub fn eye(&self) -> V3 {
        self.eye
    }
}
