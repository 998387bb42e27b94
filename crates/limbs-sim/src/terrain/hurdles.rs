//! Hurdles: periodic raised rows across the track.

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::generator::{check_height, check_rows, Tile, TileHeights};
use super::TerrainConfig;
use crate::error::SimResult;
use crate::validate::check;

/// Parameters of [`Generator::Hurdles`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HurdlesParams {
    /// Height of a hurdle (m). Default 0.25.
    pub height: f32,
    /// Rows in one period. Default 4.
    pub period_rows: usize,
    /// Raised rows at the start of each period. Default 1.
    pub hurdle_rows: usize,
}
impl Default for HurdlesParams {
    fn default() -> Self {
        Self {
            height: 0.25,
            period_rows: 4,
            hurdle_rows: 1,
        }
    }
}

impl TileHeights for HurdlesParams {
    fn validate(&self, g: &str, _cfg: &TerrainConfig) -> SimResult<()> {
        check_height(&format!("{g}.height"), self.height)?;
        check_rows(&format!("{g}.period_rows"), self.period_rows)?;
        check(
            self.hurdle_rows <= self.period_rows,
            &format!("{g}.hurdle_rows"),
            self.hurdle_rows,
            "an integer in 0..=period_rows",
        )
    }

    fn height(&self, t: &Tile, _rng: &mut ChaCha8Rng) -> Option<f32> {
        Some(
            if t.is_feature && t.row % self.period_rows < self.hurdle_rows {
                self.height
            } else {
                0.0
            },
        )
    }
}
