//! Steps 6 and 7: limb states read back from the physics, the guard rails on them, touch
//! sensing at both ends and the per-limb observation vectors.

use super::*;

impl Env {
    pub(super) fn read_states(&mut self) {
        let half = 0.5 * self.cfg.limb.length;
        for (i, &h) in self.bodies.iter().enumerate() {
            let b = &self.world.bodies[h];
            let p = b.translation();
            let q = *b.rotation();
            let axis = q * Vector::Z;
            let v = b.linvel();
            let w = b.angvel();
            self.states[i] = LimbState {
                position: p.into(),
                orientation: [q.x, q.y, q.z, q.w],
                linear_velocity: v.into(),
                angular_velocity: w.into(),
                parent_end: (p + axis * half).into(),
                child_end: (p - axis * half).into(),
            };
        }
    }

    pub(super) fn states_are_sane(&self) -> bool {
        if !self.world.quarantine().is_empty() {
            return false;
        }
        let vmax2 = self.cfg.world.max_linear_speed.powi(2);
        let t = &self.terrain;
        let (x0, x1) = (t.x_min - PIT_MARGIN, t.x_max() + PIT_MARGIN);
        let (y0, y1) = (t.y_min - PIT_MARGIN, -t.y_min + PIT_MARGIN);
        let z0 = t.pit_floor - 2.0 * self.cfg.limb.length;
        self.states.iter().all(|s| {
            let finite = s.position.iter().all(|v| v.is_finite())
                && s.linear_velocity.iter().all(|v| v.is_finite())
                && s.angular_velocity.iter().all(|v| v.is_finite())
                && s.orientation.iter().all(|v| v.is_finite());
            let [x, y, z] = s.position;
            let v = s.linear_velocity;
            finite
                && v[0] * v[0] + v[1] * v[1] + v[2] * v[2] <= vmax2
                && (x0..=x1).contains(&x)
                && (y0..=y1).contains(&y)
                && (z0..=1000.0).contains(&z)
        })
    }

    /// Replaces non-finite state components by zeros, so that no NaN reaches an observation.
    pub(super) fn sanitize_states(&mut self) {
        let clean = |v: &mut [f32]| {
            for x in v {
                if !x.is_finite() {
                    *x = 0.0;
                }
            }
        };
        for s in &mut self.states {
            clean(&mut s.position);
            clean(&mut s.linear_velocity);
            clean(&mut s.angular_velocity);
            clean(&mut s.parent_end);
            clean(&mut s.child_end);
            if !s.orientation.iter().all(|v| v.is_finite()) {
                s.orientation = [0.0, 0.0, 0.0, 1.0];
            }
        }
    }

    pub(super) fn update_touches(&mut self) {
        let l = &self.cfg.limb;
        let hs = l.half_segment();
        let floor_reach = l.radius + TOUCH_TOLERANCE;
        let limb_reach = 2.0 * l.radius + TOUCH_TOLERANCE;
        // A point farther than this from a limb's centre is out of its reach (exact bound).
        let centre_reach2 = (hs + limb_reach) * (hs + limb_reach);
        let n = self.states.len();
        for i in 0..n {
            let (child_c, parent_c) = self.states[i].segment(hs);
            let mut out = [Touch::Nothing; 2];
            for (k, c) in [parent_c, child_c].into_iter().enumerate() {
                if self.terrain.distance_to_ground(c, floor_reach + 0.01) <= floor_reach {
                    out[k] = Touch::Floor;
                    continue;
                }
                for j in 0..n {
                    if j == i || dist2(c, self.states[j].position) > centre_reach2 {
                        continue;
                    }
                    let (a, b) = self.states[j].segment(hs);
                    if point_segment_distance(c, a, b) <= limb_reach {
                        out[k] = Touch::Limb;
                        break;
                    }
                }
            }
            self.touches[i] = out;
        }
    }

    pub(super) fn write_observations(&mut self) {
        let l = &self.cfg.limb;
        let sense2 = (l.link_sensor_range * l.length).powi(2);
        let side = obs::HEIGHT_GRID_SIDE;
        let limb_frame = l.sensor_frame == SensorFrame::Limb;
        for i in 0..self.states.len() {
            let s = self.states[i];
            let target = self.nearest_linkable(i, f32::INFINITY);
            let o = &mut self.obs[i * OBS_DIM..(i + 1) * OBS_DIM];
            let frame = |v: [f32; 3]| if limb_frame { s.to_limb_frame(v) } else { v };
            o[obs::POSITION..obs::POSITION + 3].copy_from_slice(&s.position);
            o[obs::LINEAR_VELOCITY..obs::LINEAR_VELOCITY + 3]
                .copy_from_slice(&frame(s.linear_velocity));
            if limb_frame {
                let up = s.to_limb_frame([0.0, 0.0, 1.0]);
                o[obs::ORIENTATION..obs::ORIENTATION + 4]
                    .copy_from_slice(&[up[0], up[1], up[2], 0.0]);
            } else {
                o[obs::ORIENTATION..obs::ORIENTATION + 4].copy_from_slice(&s.orientation);
            }
            o[obs::ANGULAR_VELOCITY..obs::ANGULAR_VELOCITY + 3]
                .copy_from_slice(&frame(s.angular_velocity));
            match target {
                Some((j, d2)) if d2 <= sense2 => {
                    let c = self.states[j].child_end;
                    let d = frame([
                        c[0] - s.parent_end[0],
                        c[1] - s.parent_end[1],
                        c[2] - s.parent_end[2],
                    ]);
                    o[obs::LINK_TARGET..obs::LINK_TARGET + 3].copy_from_slice(&d);
                    o[obs::LINK_TARGET_FOUND] = 1.0;
                }
                _ => {
                    o[obs::LINK_TARGET..obs::LINK_TARGET + 3].fill(0.0);
                    o[obs::LINK_TARGET_FOUND] = 0.0;
                }
            }
            o[obs::PARENT_TOUCH..obs::PARENT_TOUCH + 3]
                .copy_from_slice(&self.touches[i][0].one_hot());
            o[obs::CHILD_TOUCH..obs::CHILD_TOUCH + 3]
                .copy_from_slice(&self.touches[i][1].one_hot());
            self.terrain.sample_grid(
                s.position[0],
                s.position[1],
                l.height_grid_spacing,
                side,
                &mut o[obs::HEIGHT_GRID..obs::HEIGHT_GRID + side * side],
            );
        }
    }
}
