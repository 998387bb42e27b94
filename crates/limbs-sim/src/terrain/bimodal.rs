//! Bi-modal bumps: every tile from a low or a high mode of heights.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::generator::{check_height, Tile, TileHeights};
use super::TerrainConfig;
use crate::error::SimResult;
use crate::validate::check;

/// Parameters of [`Generator::Bimodal`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BimodalParams {
    /// Upper bound of the low mode (m). Default 0.1.
    pub low_max: f32,
    /// Lower bound of the high mode (m). Default 0.25.
    pub high_min: f32,
    /// Upper bound of the high mode (m). Default 0.35.
    pub high_max: f32,
    /// Probability that a tile belongs to the high mode. Default 0.3.
    pub p_high: f32,
}
impl Default for BimodalParams {
    fn default() -> Self {
        Self {
            low_max: 0.1,
            high_min: 0.25,
            high_max: 0.35,
            p_high: 0.3,
        }
    }
}

impl TileHeights for BimodalParams {
    fn validate(&self, g: &str, _cfg: &TerrainConfig) -> SimResult<()> {
        check_height(&format!("{g}.low_max"), self.low_max)?;
        check_height(&format!("{g}.high_min"), self.high_min)?;
        check_height(&format!("{g}.high_max"), self.high_max)?;
        check(
            self.high_max >= self.high_min,
            &format!("{g}.high_max"),
            self.high_max,
            "a height >= high_min",
        )?;
        check(
            self.p_high.is_finite() && (0.0..=1.0).contains(&self.p_high),
            &format!("{g}.p_high"),
            self.p_high,
            "a probability in [0, 1]",
        )
    }

    fn height(&self, t: &Tile, rng: &mut ChaCha8Rng) -> Option<f32> {
        Some(if !t.is_feature {
            0.0
        } else if rng.random::<f32>() < self.p_high {
            self.high_min + rng.random::<f32>() * (self.high_max - self.high_min)
        } else {
            rng.random::<f32>() * self.low_max
        })
    }
}
