//! Steps 4 and 5: magnets pull docking child ends in, torques (three axes, limb frame),
//! buoyancy, water drag and gusts are applied; after the physics, angular speeds are capped.

use super::*;

impl Env {
    pub(super) fn apply_forces(&mut self, actions: &[LimbAction]) {
        let l = &self.cfg.limb;
        let half = 0.5 * l.length;
        let axial_max = l.max_torque * l.axial_torque_scale;
        let buoyancy = if self.cfg.water.enabled {
            self.cfg.water.buoyancy * l.mass * self.cfg.world.gravity
        } else {
            0.0
        };
        for i in 0..self.bodies.len() {
            let gust = if self.cfg.wind.enabled {
                advance_gust(
                    &mut self.gusts[i],
                    &self.cfg.wind,
                    self.cfg.world.dt,
                    half,
                    &mut self.rng,
                )
            } else {
                None
            };
            self.applied_gusts[i] = gust;
            let body = &mut self.world.bodies[self.bodies[i]];
            body.reset_forces(false);
            body.reset_torques(false);
            if buoyancy > 0.0 {
                body.add_force(Vector::new(0.0, 0.0, buoyancy), false);
            }
            if let Some(g) = gust {
                let point = body
                    .position()
                    .transform_point(Vector::new(0.0, 0.0, g.axial_offset));
                body.add_force_at_point(to_vec(g.force), point, false);
            }
        }
        for (child, dock) in self.docks.iter_mut().enumerate() {
            if let (Some(d), Some(parent)) = (dock.as_mut(), self.graph.parent(child)) {
                physics::pull_dock(
                    &mut self.world,
                    d,
                    self.bodies[parent],
                    self.bodies[child],
                    half,
                    l.magnet_stiffness,
                    l.magnet_damping,
                    l.magnet_force,
                );
            }
        }
        for (i, a) in actions.iter().enumerate() {
            let t = a.torque;
            let body = &mut self.world.bodies[self.bodies[i]];
            let rot = *body.rotation();
            // Angular velocity in the limb frame, for the motor's torque–speed line.
            let w = rot.inverse() * body.angvel();
            let fade = |tau: f32, w: f32| {
                if tau * w > 0.0 {
                    tau * (1.0 - w.abs() / l.motor_speed).max(0.0)
                } else {
                    tau
                }
            };
            let local = Vector::new(
                fade(t[0].clamp(-1.0, 1.0) * l.max_torque, w.x),
                fade(t[1].clamp(-1.0, 1.0) * l.max_torque, w.y),
                fade(t[2].clamp(-1.0, 1.0) * axial_max, w.z),
            );
            let world_torque = rot * local;
            match l.actuation {
                Actuation::SelfTorque => body.add_torque(world_torque, false),
                Actuation::Joint => {
                    if let Some(p) = self.graph.parent(i) {
                        body.add_torque(world_torque, false);
                        self.world.bodies[self.bodies[p]].add_torque(-world_torque, false);
                    }
                }
            }
        }
    }

    pub(super) fn cap_angular_speed(&mut self) {
        let cap = self.cfg.limb.max_angular_speed;
        for &h in &self.bodies {
            let body = &mut self.world.bodies[h];
            let w = body.angvel();
            let s = w.length();
            if s > cap {
                body.set_angvel(w * (cap / s), false);
            }
        }
    }
}
