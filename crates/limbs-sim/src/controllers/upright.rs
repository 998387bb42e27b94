//! The scripted raise: a PD law that stands a chain of limbs up from its free end. The
//! stand-up ceiling among the hand-written controllers (`crate::controllers`), and the start
//! stage of the training start curriculum `episode.start_raise_steps` (`limbs_train::curriculum`).

use crate::env::LimbAction;
use crate::limb::{cross, LimbState};

/// A PD law on each limb's orientation that turns its axis (child end to parent end)
/// towards +Z: `τ = kp·θ·n − kd·ω⊥`, with `θ` the angle to vertical, `n` the unit axis of
/// that rotation and `ω⊥` the angular velocity across the limb, in N·m, converted to the
/// limb frame and scaled into [−1, 1] by the torque limit. It never links or unlinks, so it is
/// meant for the `chain` morphology.
///
/// Limbs of a chain rise in turn, from the chain's top end down: limb k (of N, root 0) aims
/// for vertical once limbs k+1.. stand within `stage_tolerance` rad of vertical; the limbs
/// below it lie flat along the chain and the column above it leans back by `lean` rad over
/// its pivot. This rolls the chain up from its free end, each limb lifting the column that
/// already stands on it.
#[derive(Debug, Clone)]
pub struct UprightController {
    /// Proportional gain (N·m per rad). Default 120.
    pub kp: f32,
    /// Derivative gain (N·m·s per rad). Default 8.
    pub kd: f32,
    /// Angle (rad) under which a limb counts as standing, for staging. Default 0.35.
    pub stage_tolerance: f32,
    /// Angle (rad) by which the standing column leans back over the rising limb's pivot,
    /// shifting its weight off that limb. Default 0.1.
    pub lean: f32,
}

impl Default for UprightController {
    fn default() -> Self {
        Self {
            kp: 120.0,
            kd: 8.0,
            stage_tolerance: 0.35,
            lean: 0.1,
        }
    }
}

impl UprightController {
    /// World-frame torque (N·m) that turns `s` towards `target` (a unit vector).
    pub fn torque_towards(&self, s: &LimbState, target: [f32; 3]) -> [f32; 3] {
        let a = s.axis();
        let c = cross(a, target);
        let sin = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
        let cos = a[0] * target[0] + a[1] * target[1] + a[2] * target[2];
        let angle = sin.atan2(cos);
        let n = if sin > 1e-6 {
            [c[0] / sin, c[1] / sin, c[2] / sin]
        } else if cos < 0.0 {
            // Upside down: any horizontal axis perpendicular to the limb will do.
            let h = cross(a, [1.0, 0.0, 0.0]);
            let m = (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt().max(1e-6);
            [h[0] / m, h[1] / m, h[2] / m]
        } else {
            [0.0; 3]
        };
        let w = s.angular_velocity;
        let wa = w[0] * a[0] + w[1] * a[1] + w[2] * a[2];
        let w_perp = [w[0] - wa * a[0], w[1] - wa * a[1], w[2] - wa * a[2]];
        [
            self.kp * angle * n[0] - self.kd * w_perp[0],
            self.kp * angle * n[1] - self.kd * w_perp[1],
            self.kp * angle * n[2] - self.kd * w_perp[2],
        ]
    }
}

impl UprightController {
    /// Fills `actions` (one per limb, limb frame, in [−1, 1] of the torque limit
    /// `max_torque`, N·m) for limbs in `states`, a chain whose root is limb 0.
    pub fn act_on(&self, states: &[LimbState], max_torque: f32, actions: &mut [LimbAction]) {
        let max = max_torque.max(1e-6);
        let n = states.len();
        let standing = |s: &LimbState| s.axis()[2] >= self.stage_tolerance.cos();
        // The rising limb: the highest-index limb not yet standing (all above it stand).
        let rising = (0..n).rev().find(|&i| !standing(&states[i]));
        // Horizontal heading of the chain (root's axis), for lying flat and leaning back.
        let a0 = states[0].axis();
        let h0 = (a0[0] * a0[0] + a0[1] * a0[1]).sqrt();
        let heading = if h0 > 1e-3 {
            [a0[0] / h0, a0[1] / h0, 0.0]
        } else {
            [1.0, 0.0, 0.0]
        };
        let (sl, cl) = self.lean.sin_cos();
        for i in 0..n {
            let target = match rising {
                // Below the rising limb: lie flat along the chain.
                Some(r) if i < r => heading,
                Some(r) if i == r => [0.0, 0.0, 1.0],
                // Standing above the rising limb: lean back over the pivot to unload it.
                Some(_) => [-heading[0] * sl, -heading[1] * sl, cl],
                None => [0.0, 0.0, 1.0],
            };
            let t = self.torque_towards(&states[i], target);
            let local = states[i].to_limb_frame(t);
            actions[i] = LimbAction {
                torque: [local[0] / max, local[1] / max, 0.0],
                link: false,
                unlink: false,
            };
        }
    }
}
