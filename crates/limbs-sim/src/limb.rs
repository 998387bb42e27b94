//! Kinematic state of a limb and the geometry the sensors need.
//!
//! A limb is a capsule whose local +Z axis points from its child end (the free end, at
//! local z = −length/2) to its parent end (the motor, at local z = +length/2).

use serde::{Deserialize, Serialize};

/// The state of one limb after a step, all in the world frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LimbState {
    /// Centre of mass (m).
    pub position: [f32; 3],
    /// Orientation quaternion `[x, y, z, w]`, limb frame to world frame.
    pub orientation: [f32; 4],
    /// Linear velocity of the centre of mass (m/s).
    pub linear_velocity: [f32; 3],
    /// Angular velocity (rad/s).
    pub angular_velocity: [f32; 3],
    /// Tip of the parent end (m).
    pub parent_end: [f32; 3],
    /// Tip of the child end (m).
    pub child_end: [f32; 3],
}

impl LimbState {
    /// Unit vector of the limb axis, child end to parent end.
    pub fn axis(&self) -> [f32; 3] {
        let [x, y, z, w] = self.orientation;
        // Third column of the rotation matrix.
        [
            2.0 * (x * z + w * y),
            2.0 * (y * z - w * x),
            1.0 - 2.0 * (x * x + y * y),
        ]
    }

    /// `v` (a world-frame vector) in the limb's frame: rotated by the conjugate of
    /// `orientation`.
    pub fn to_limb_frame(&self, v: [f32; 3]) -> [f32; 3] {
        let [x, y, z, w] = self.orientation;
        let q = [-x, -y, -z];
        // v' = v + 2w(q×v) + 2 q×(q×v), with w the scalar part of the conjugate.
        let t = cross(q, v);
        let t = [2.0 * t[0], 2.0 * t[1], 2.0 * t[2]];
        let u = cross(q, t);
        [
            v[0] + w * t[0] + u[0],
            v[1] + w * t[1] + u[1],
            v[2] + w * t[2] + u[2],
        ]
    }

    /// Highest point (m, world Z) of the capsule of the given half segment and radius.
    pub fn top(&self, half_segment: f32, radius: f32) -> f32 {
        self.position[2] + half_segment * self.axis()[2].abs() + radius
    }

    /// Endpoints of the capsule's inner segment (the centres of its end caps): child side, parent side.
    pub fn segment(&self, half_segment: f32) -> ([f32; 3], [f32; 3]) {
        let a = self.axis();
        let p = self.position;
        (
            [
                p[0] - a[0] * half_segment,
                p[1] - a[1] * half_segment,
                p[2] - a[2] * half_segment,
            ],
            [
                p[0] + a[0] * half_segment,
                p[1] + a[1] * half_segment,
                p[2] + a[2] * half_segment,
            ],
        )
    }
}

#[inline]
pub(crate) fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
pub(crate) fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
pub(crate) fn dist2(a: [f32; 3], b: [f32; 3]) -> f32 {
    let d = sub(a, b);
    dot(d, d)
}

/// Distance (m) from point `p` to segment `[a, b]`.
pub fn point_segment_distance(p: [f32; 3], a: [f32; 3], b: [f32; 3]) -> f32 {
    let ab = sub(b, a);
    let len2 = dot(ab, ab);
    let t = if len2 > 0.0 {
        (dot(sub(p, a), ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q = [a[0] + ab[0] * t, a[1] + ab[1] * t, a[2] + ab[2] * t];
    dist2(p, q).sqrt()
}

/// Distance (m) between segments `[p1, q1]` and `[p2, q2]` (Ericson, Real-Time Collision
/// Detection, §5.1.9).
pub fn segment_segment_distance(p1: [f32; 3], q1: [f32; 3], p2: [f32; 3], q2: [f32; 3]) -> f32 {
    let d1 = sub(q1, p1);
    let d2 = sub(q2, p2);
    let r = sub(p1, p2);
    let a = dot(d1, d1);
    let e = dot(d2, d2);
    let f = dot(d2, r);
    let eps = 1e-12;
    let (s, t);
    if a <= eps && e <= eps {
        return dist2(p1, p2).sqrt();
    }
    if a <= eps {
        s = 0.0;
        t = (f / e).clamp(0.0, 1.0);
    } else {
        let c = dot(d1, r);
        if e <= eps {
            t = 0.0;
            s = (-c / a).clamp(0.0, 1.0);
        } else {
            let b = dot(d1, d2);
            let denom = a * e - b * b;
            let mut s0 = if denom > eps {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut t0 = (b * s0 + f) / e;
            if t0 < 0.0 {
                t0 = 0.0;
                s0 = (-c / a).clamp(0.0, 1.0);
            } else if t0 > 1.0 {
                t0 = 1.0;
                s0 = ((b - c) / a).clamp(0.0, 1.0);
            }
            s = s0;
            t = t0;
        }
    }
    let c1 = [p1[0] + d1[0] * s, p1[1] + d1[1] * s, p1[2] + d1[2] * s];
    let c2 = [p2[0] + d2[0] * t, p2[1] + d2[1] * t, p2[2] + d2[2] * t];
    dist2(c1, c2).sqrt()
}

/// Cross product `a × b`.
pub(crate) fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segment_distances() {
        let d = segment_segment_distance([0., 0., 0.], [1., 0., 0.], [0.5, 1., -1.], [0.5, 1., 1.]);
        assert!((d - 1.0).abs() < 1e-6);
        let d = segment_segment_distance([0., 0., 0.], [1., 0., 0.], [2., 0., 0.], [3., 0., 0.]);
        assert!((d - 1.0).abs() < 1e-6);
        let d = point_segment_distance([0.5, 2., 0.], [0., 0., 0.], [1., 0., 0.]);
        assert!((d - 2.0).abs() < 1e-6);
    }

    #[test]
    fn axis_of_identity_is_z() {
        let s = LimbState {
            orientation: [0., 0., 0., 1.],
            ..Default::default()
        };
        assert_eq!(s.axis(), [0., 0., 1.]);
        assert!((s.top(0.4, 0.1) - 0.5).abs() < 1e-6);
    }
}
