//! Gaps: platforms and holes alternating along +X.

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::generator::{check_rows, Tile, TileHeights};
use super::TerrainConfig;
use crate::error::SimResult;

/// Parameters of [`Generator::Gaps`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GapsParams {
    /// Solid rows of each period. Default 2.
    pub platform_rows: usize,
    /// Removed rows of each period. Default 1.
    pub gap_rows: usize,
}
impl Default for GapsParams {
    fn default() -> Self {
        Self {
            platform_rows: 2,
            gap_rows: 1,
        }
    }
}

impl TileHeights for GapsParams {
    fn validate(&self, g: &str, _cfg: &TerrainConfig) -> SimResult<()> {
        check_rows(&format!("{g}.platform_rows"), self.platform_rows)?;
        check_rows(&format!("{g}.gap_rows"), self.gap_rows)
    }

    fn height(&self, t: &Tile, _rng: &mut ChaCha8Rng) -> Option<f32> {
        let period = self.platform_rows + self.gap_rows;
        // The first feature rows are a gap, so that the spawn platform ends in one.
        if t.is_feature && t.row % period < self.gap_rows {
            None
        } else {
            Some(0.0)
        }
    }
}
