//! The triangles of the scene: terrain tiles (static) and, per frame, limbs coloured by
//! assembly with marked ends and joints. World frame, metres.

use super::math::{add, rotate, scale, V3};
use crate::replay::{ReplayData, PALETTE};

/// A coloured triangle (world positions, sRGB colour).
pub type Tri = ([V3; 3], [u8; 3]);

/// Colour of the parent (motor) end cap.
pub const MOTOR_END: [u8; 3] = [40, 40, 40];
/// Colour of the child (free) end cap.
pub const FREE_END: [u8; 3] = [250, 250, 250];
/// Colour of joint markers.
pub const JOINT: [u8; 3] = [255, 212, 0];
/// Segments around a limb.
const SEGMENTS: usize = 12;
/// Rings in each end cap.
const CAP_RINGS: usize = 3;

fn quad(out: &mut Vec<Tri>, a: V3, b: V3, c: V3, d: V3, color: [u8; 3]) {
    out.push(([a, b, c], color));
    out.push(([a, c, d], color));
}

/// Colour of tile `(ix, iy)` at height `h` in a terrain spanning heights `[lo, hi]`.
fn tile_color(ix: usize, iy: usize, h: f32, lo: f32, hi: f32) -> [u8; 3] {
    let s = if hi > lo { (h - lo) / (hi - lo) } else { 0.5 };
    let checker = if (ix + iy).is_multiple_of(2) {
        0.0
    } else {
        0.04
    };
    let c = [
        0.55 + 0.25 * s - checker,
        0.57 + 0.2 * s - checker,
        0.52 + 0.1 * s - checker,
    ];
    c.map(|v| (v * 255.0).round().clamp(0.0, 255.0) as u8)
}

/// The terrain: tile tops, the exposed sides of tiles, and the pit floor (edge walls are not
/// drawn, so that they never hide the limbs).
pub fn terrain_triangles(data: &ReplayData) -> Vec<Tri> {
    let t = &data.terrain;
    let mut out = Vec::new();
    let height = |ix: isize, iy: isize| -> Option<f32> {
        if ix < 0 || iy < 0 || ix as usize >= t.tiles_x || iy as usize >= t.tiles_y {
            return None;
        }
        t.heights[iy as usize * t.tiles_x + ix as usize]
    };
    let solid = t.heights.iter().flatten();
    let lo = solid.clone().fold(0.0f32, |a, &b| a.min(b));
    let hi = solid.fold(0.0f32, |a, &b| a.max(b));
    let s = t.tile_size;
    let pad = 20.0;
    let (x1, y1) = (
        t.x_min + t.tiles_x as f32 * s,
        t.y_min + t.tiles_y as f32 * s,
    );
    let z = t.pit_floor;
    quad(
        &mut out,
        [t.x_min - pad, t.y_min - pad, z],
        [x1 + pad, t.y_min - pad, z],
        [x1 + pad, y1 + pad, z],
        [t.x_min - pad, y1 + pad, z],
        [58, 58, 64],
    );
    for iy in 0..t.tiles_y {
        for ix in 0..t.tiles_x {
            let Some(h) = t.heights[iy * t.tiles_x + ix] else {
                continue;
            };
            let color = tile_color(ix, iy, h, lo, hi);
            let (x0, y0) = (t.x_min + ix as f32 * s, t.y_min + iy as f32 * s);
            let (xa, ya) = (x0 + s, y0 + s);
            quad(
                &mut out,
                [x0, y0, h],
                [xa, y0, h],
                [xa, ya, h],
                [x0, ya, h],
                color,
            );
            let side = color.map(|c| (c as f32 * 0.8) as u8);
            let (i, j) = (ix as isize, iy as isize);
            // Each side drops to the neighbour's top (or the pit floor) where that is lower.
            let sides = [
                (height(i - 1, j), [x0, y0], [x0, ya]),
                (height(i + 1, j), [xa, y0], [xa, ya]),
                (height(i, j - 1), [x0, y0], [xa, y0]),
                (height(i, j + 1), [x0, ya], [xa, ya]),
            ];
            for (nb, a, b) in sides {
                let bottom = nb.unwrap_or(z);
                if bottom < h {
                    quad(
                        &mut out,
                        [a[0], a[1], bottom],
                        [b[0], b[1], bottom],
                        [b[0], b[1], h],
                        [a[0], a[1], h],
                        side,
                    );
                }
            }
        }
    }
    out
}

/// Appends a capsule of limb `i` in frame `k`: body in `color`, the parent-end cap dark and
/// the child-end cap white.
fn capsule(out: &mut Vec<Tri>, data: &ReplayData, k: usize, i: usize, color: [u8; 3]) {
    let n = data.limbs;
    let pos = ReplayData::vec3(&data.pos, n, k, i);
    let o = (k * n + i) * 4;
    let q = [
        data.quat[o],
        data.quat[o + 1],
        data.quat[o + 2],
        data.quat[o + 3],
    ];
    let r = data.limb.radius;
    let half = (data.limb.length / 2.0 - r).max(0.0);
    let world = |v: V3| add(pos, rotate(q, v));
    let ring = |z: f32, rad: f32, s: usize| -> V3 {
        let a = s as f32 / SEGMENTS as f32 * std::f32::consts::TAU;
        world([rad * a.cos(), rad * a.sin(), z])
    };
    for s in 0..SEGMENTS {
        let (a0, a1) = (ring(-half, r, s), ring(-half, r, s + 1));
        let (b0, b1) = (ring(half, r, s), ring(half, r, s + 1));
        quad(out, a0, a1, b1, b0, color);
    }
    for (sign, cap_color) in [(1.0f32, MOTOR_END), (-1.0, FREE_END)] {
        for ring_i in 0..CAP_RINGS {
            let t0 = ring_i as f32 / CAP_RINGS as f32 * std::f32::consts::FRAC_PI_2;
            let t1 = (ring_i + 1) as f32 / CAP_RINGS as f32 * std::f32::consts::FRAC_PI_2;
            let (z0, r0) = (sign * (half + r * t0.sin()), r * t0.cos());
            let (z1, r1) = (sign * (half + r * t1.sin()), r * t1.cos());
            // The band nearest the body keeps the assembly colour; the tip shows the end.
            let c = if ring_i == 0 { color } else { cap_color };
            for s in 0..SEGMENTS {
                quad(
                    out,
                    ring(z0, r0, s),
                    ring(z0, r0, s + 1),
                    ring(z1, r1, s + 1),
                    ring(z1, r1, s),
                    c,
                );
            }
        }
    }
}

/// Appends an octahedron of radius `r` at `c`.
fn marker(out: &mut Vec<Tri>, c: V3, r: f32, color: [u8; 3]) {
    let axes = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for sx in [-1.0f32, 1.0] {
        for sy in [-1.0f32, 1.0] {
            for sz in [-1.0f32, 1.0] {
                out.push((
                    [
                        add(c, scale(axes[0], sx * r)),
                        add(c, scale(axes[1], sy * r)),
                        add(c, scale(axes[2], sz * r)),
                    ],
                    color,
                ));
            }
        }
    }
}

/// The limbs of frame `k`, coloured by assembly, with a yellow marker at every joint.
pub fn limb_triangles(data: &ReplayData, k: usize, out: &mut Vec<Tri>) {
    out.clear();
    let n = data.limbs;
    for i in 0..n {
        let color = PALETTE[data.root_of(k, i) % PALETTE.len()];
        capsule(out, data, k, i, color);
        let p = data.parent[k * n + i];
        if p >= 0 {
            let dock = ReplayData::vec3(&data.parent_end, n, k, p as usize);
            marker(out, dock, data.limb.radius * 1.2, JOINT);
        }
    }
}
