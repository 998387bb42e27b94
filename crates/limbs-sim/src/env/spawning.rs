//! The reset's limb poses: scattered for `dynamic`, one straight chain for `chain` (and for a
//! `dynamic` episode that starts as a chain, `episode.start_as_chain`).

use super::*;

impl Env {
    /// Spawn poses: random positions in the spawn square (side `spawn_spacing·sqrt(N)`,
    /// clipped to the terrain's spawn band), random headings, lying horizontally just above
    /// the ground, no two capsules closer than `2·radius + 0.05` m. With `as_chain`, one
    /// straight line of limbs through the spawn centre with a random heading; or, with
    /// `episode.chain_length` k below the limb count, chains of k limbs scattered as the
    /// single limbs are (each as one rod, limbs in index order along it).
    pub(super) fn spawn_placements(&mut self, as_chain: bool) -> Vec<(Vector, Rotation)> {
        let n = self.cfg.episode.num_limbs;
        let l = self.cfg.limb.clone();
        let e = &self.cfg.episode;
        let half = 0.5 * l.length;
        let centre_x = self.cfg.terrain.spawn_x;
        let lift = l.radius + e.spawn_clearance;
        let ground_under = |t: &Terrain, c: [f32; 3], d: [f32; 3]| -> f32 {
            (0..=8)
                .map(|k| {
                    let s = (k as f32 / 8.0 - 0.5) * l.length;
                    t.height_at(c[0] + d[0] * s, c[1] + d[1] * s)
                })
                .fold(f32::MIN, f32::max)
        };
        // A straight body of `limbs` limbs centred at (x, y) along the heading d, lying on the
        // highest ground under any of its limbs: limb j sits at s_j along d, so the parent
        // end (+d) of limb j holds the child end of limb j + 1.
        let lay_out = |t: &Terrain, x: f32, y: f32, d: [f32; 3], limbs: usize| {
            let q = Rotation::from_rotation_arc(Vector::Z, to_vec(d));
            let total = limbs as f32 * l.length;
            let centres: Vec<[f32; 3]> = (0..limbs)
                .map(|j| {
                    let s = -0.5 * total + (j as f32 + 0.5) * l.length;
                    [x + d[0] * s, y + d[1] * s, 0.0]
                })
                .collect();
            let z = centres
                .iter()
                .map(|c| ground_under(t, *c, d))
                .fold(f32::MIN, f32::max)
                + lift;
            centres
                .into_iter()
                .map(move |c| (Vector::new(c[0], c[1], z), q))
        };
        if as_chain && (e.chain_length == 0 || e.chain_length >= n) {
            let yaw = self.rng.random::<f32>() * std::f32::consts::TAU;
            let d = [yaw.cos(), yaw.sin(), 0.0];
            // y = -0: the additive identity, so each limb's y is exactly d[1]·s.
            return lay_out(&self.terrain, centre_x, -0.0, d, n).collect();
        }
        // Scattered bodies: single limbs or, for a chain start with `chain_length` k below
        // the limb count, straight chains of k limbs (the last one shorter if k does
        // not divide the count), each placed as one rod of its limbs' total length.
        let k = if as_chain {
            e.chain_length.clamp(1, n)
        } else {
            1
        };
        let bodies: Vec<usize> = (0..n.div_ceil(k)).map(|b| k.min(n - b * k)).collect();
        let mut side = e.spawn_spacing * (n as f32).sqrt();
        let min_gap = 2.0 * l.radius + 0.05;
        let mut placed: Vec<([f32; 3], [f32; 3], [f32; 3])> = Vec::with_capacity(bodies.len());
        let mut tries = 0;
        while placed.len() < bodies.len() {
            let limbs = bodies[placed.len()] as f32;
            // Half the rod's length, and half its inner segment (tips moved in by the radius).
            let rod_half = limbs * half;
            let hs = rod_half - l.radius;
            let band = (self.cfg.terrain.spawn_half_width() - rod_half).max(0.0);
            tries += 1;
            if tries % 500 == 0 {
                side *= 1.1;
            }
            let x = centre_x + (self.rng.random::<f32>() - 0.5) * side;
            let y = ((self.rng.random::<f32>() - 0.5) * side).clamp(-band, band);
            let yaw = self.rng.random::<f32>() * std::f32::consts::TAU;
            let d = [yaw.cos(), yaw.sin(), 0.0];
            let a = [x - d[0] * hs, y - d[1] * hs, 0.0];
            let b = [x + d[0] * hs, y + d[1] * hs, 0.0];
            if placed
                .iter()
                .any(|(_, pa, pb)| segment_segment_distance(a, b, *pa, *pb) < min_gap)
            {
                continue;
            }
            placed.push(([x, y, yaw], a, b));
        }
        let mut out = Vec::with_capacity(n);
        for (&limbs, ([x, y, yaw], _, _)) in bodies.iter().zip(placed) {
            let d = [yaw.cos(), yaw.sin(), 0.0];
            out.extend(lay_out(&self.terrain, x, y, d, limbs));
        }
        out
    }

    /// Moves limb `i` to `position` (m, world) with `orientation` (`[x, y, z, w]`, normalised
    /// here) and `linear_velocity` (m/s), at rest otherwise, and refreshes sensors and
    /// observations. For tests and hand-made set-ups; joints are not moved along.
    pub fn place_limb(
        &mut self,
        i: usize,
        position: [f32; 3],
        orientation: [f32; 4],
        linear_velocity: [f32; 3],
    ) -> SimResult<()> {
        if i >= self.bodies.len() {
            return Err(SimError::invalid(
                "limb index",
                i,
                &format!("an index in 0..{}", self.bodies.len()),
            ));
        }
        let all_finite = position
            .iter()
            .chain(&orientation)
            .chain(&linear_velocity)
            .all(|v| v.is_finite());
        let [x, y, z, w] = orientation;
        let norm = (x * x + y * y + z * z + w * w).sqrt();
        if !all_finite || norm < 1e-6 {
            return Err(SimError::invalid(
                "place_limb pose",
                format!("{position:?} {orientation:?} {linear_velocity:?}"),
                "finite numbers and a non-zero quaternion",
            ));
        }
        let q = Rotation::from_xyzw(x / norm, y / norm, z / norm, w / norm);
        let body = &mut self.world.bodies[self.bodies[i]];
        body.set_position(rapier3d::math::Pose::from_parts(to_vec(position), q), true);
        body.set_linvel(to_vec(linear_velocity), true);
        body.set_angvel(Vector::ZERO, true);
        self.read_states();
        self.update_touches();
        self.write_observations();
        Ok(())
    }
}
