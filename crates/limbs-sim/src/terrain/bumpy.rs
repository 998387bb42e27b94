//! The bumpy ground (the locomotion training ground): independent uniform tile heights.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::generator::{check_height, Tile, TileHeights};
use super::TerrainConfig;
use crate::error::SimResult;

/// Parameters of [`Generator::Bumpy`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BumpyParams {
    /// Highest tile top in metres. Default 0.15.
    pub max_height: f32,
}
impl Default for BumpyParams {
    fn default() -> Self {
        Self { max_height: 0.15 }
    }
}

impl TileHeights for BumpyParams {
    fn validate(&self, field: &str, _cfg: &TerrainConfig) -> SimResult<()> {
        check_height(&format!("{field}.max_height"), self.max_height)
    }

    fn height(&self, t: &Tile, rng: &mut ChaCha8Rng) -> Option<f32> {
        Some(if t.is_feature {
            rng.random::<f32>() * self.max_height
        } else {
            0.0
        })
    }
}
