//! Wind: random gusts at random points of each limb at random times.
//!
//! Per limb, gust onsets form a Poisson process of rate `rate` (1/s) while no gust acts on
//! that limb: each control step a new gust starts with probability `1 − exp(−rate·dt)`.
//! A gust has a constant world-frame force (N) of magnitude uniform in
//! `[magnitude_min, magnitude_max]`, azimuth uniform in [0, 2π) and elevation with uniform
//! sine in `[−sin e, sin e]` (`e = max_elevation_deg`), applied at a point of the limb axis
//! uniform along its length, for `duration` seconds (whole control steps, at least one).

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::config::WindConfig;

/// A gust acting on one limb.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Gust {
    /// Force in newtons, world frame.
    pub force: [f32; 3],
    /// Point of application along the limb axis, metres from the centre (+ towards the parent end).
    pub axial_offset: f32,
    /// Control steps left, including the current one; 0 means no gust.
    pub steps_left: u32,
}

/// Advances the gust of one limb by a control step: counts down an active gust or starts a
/// new one with the Poisson probability. Returns the gust to apply this step, if any.
pub fn advance_gust(
    gust: &mut Gust,
    cfg: &WindConfig,
    dt: f32,
    half_length: f32,
    rng: &mut ChaCha8Rng,
) -> Option<Gust> {
    if gust.steps_left > 0 {
        gust.steps_left -= 1;
    }
    if gust.steps_left == 0 {
        let p_start = 1.0 - (-cfg.rate * dt).exp();
        if rng.random::<f32>() >= p_start {
            return None;
        }
        let magnitude =
            cfg.magnitude_min + rng.random::<f32>() * (cfg.magnitude_max - cfg.magnitude_min);
        let azimuth = rng.random::<f32>() * std::f32::consts::TAU;
        let max_sin = cfg.max_elevation_deg.to_radians().sin();
        let sin_el = (2.0 * rng.random::<f32>() - 1.0) * max_sin;
        let cos_el = (1.0 - sin_el * sin_el).sqrt();
        *gust = Gust {
            force: [
                magnitude * cos_el * azimuth.cos(),
                magnitude * cos_el * azimuth.sin(),
                magnitude * sin_el,
            ],
            axial_offset: (2.0 * rng.random::<f32>() - 1.0) * half_length,
            steps_left: ((cfg.duration / dt).round() as u32).max(1),
        };
    }
    Some(*gust)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn onset_rate_matches_poisson_rate() {
        let cfg = WindConfig {
            enabled: true,
            rate: 2.0,
            duration: 0.02,
            ..WindConfig::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut g = Gust::default();
        let steps = 200_000;
        let mut onsets = 0;
        for _ in 0..steps {
            let was = g.steps_left;
            if let Some(now) = advance_gust(&mut g, &cfg, 0.02, 0.5, &mut rng) {
                let m = (now.force[0].powi(2) + now.force[1].powi(2) + now.force[2].powi(2)).sqrt();
                assert!((cfg.magnitude_min - 1e-4..=cfg.magnitude_max + 1e-4).contains(&m));
                assert!(now.axial_offset.abs() <= 0.5);
                if was <= 1 {
                    onsets += 1;
                }
            }
        }
        // A one-step gust leaves the limb free every step: onsets/s = -ln(1-p)/dt = rate.
        let per_second = onsets as f32 / (steps as f32 * 0.02);
        assert!((per_second - 2.0).abs() < 0.1, "{per_second}");
    }
}
