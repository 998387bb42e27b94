//! Stairs: rows rising along +X.

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::generator::{check_height, check_rows, Tile, TileHeights};
use super::TerrainConfig;
use crate::error::SimResult;

/// Parameters of [`Generator::Stairs`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StairsParams {
    /// Rise of one step (m). Default 0.1.
    pub step_height: f32,
    /// Rows of tiles per step. Default 1.
    pub rows_per_step: usize,
}
impl Default for StairsParams {
    fn default() -> Self {
        Self {
            step_height: 0.1,
            rows_per_step: 1,
        }
    }
}

impl TileHeights for StairsParams {
    fn validate(&self, g: &str, _cfg: &TerrainConfig) -> SimResult<()> {
        check_height(&format!("{g}.step_height"), self.step_height)?;
        check_rows(&format!("{g}.rows_per_step"), self.rows_per_step)
    }

    fn height(&self, t: &Tile, _rng: &mut ChaCha8Rng) -> Option<f32> {
        Some(if t.is_feature {
            (t.row / self.rows_per_step + 1) as f32 * self.step_height
        } else {
            0.0
        })
    }
}
