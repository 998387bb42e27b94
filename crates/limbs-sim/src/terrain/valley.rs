//! The valley: a bumpy corridor along +X between walls.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::generator::{check_height, check_rows, Tile, TileHeights};
use super::TerrainConfig;
use crate::error::SimResult;
use crate::validate::check;

/// Parameters of [`Generator::Valley`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ValleyParams {
    /// Width of the corridor in tiles. Default 4.
    pub corridor_tiles: usize,
    /// Height of the walls (m). Default 1.0.
    pub wall_height: f32,
    /// Highest bump of the corridor floor (m). Default 0.15.
    pub bump_height: f32,
}
impl Default for ValleyParams {
    fn default() -> Self {
        Self {
            corridor_tiles: 4,
            wall_height: 1.0,
            bump_height: 0.15,
        }
    }
}

impl TileHeights for ValleyParams {
    fn validate(&self, g: &str, cfg: &TerrainConfig) -> SimResult<()> {
        check_rows(&format!("{g}.corridor_tiles"), self.corridor_tiles)?;
        check(
            self.corridor_tiles <= cfg.tiles_y,
            &format!("{g}.corridor_tiles"),
            self.corridor_tiles,
            "at most terrain.tiles_y",
        )?;
        check_height(&format!("{g}.wall_height"), self.wall_height)?;
        check_height(&format!("{g}.bump_height"), self.bump_height)
    }

    fn height(&self, t: &Tile, rng: &mut ChaCha8Rng) -> Option<f32> {
        let lo = (t.tiles_y - self.corridor_tiles) / 2;
        let inside = t.iy >= lo && t.iy < lo + self.corridor_tiles;
        Some(if !inside {
            self.wall_height
        } else if t.is_feature {
            rng.random::<f32>() * self.bump_height
        } else {
            0.0
        })
    }

    fn spawn_tiles(&self, _cfg: &TerrainConfig) -> usize {
        self.corridor_tiles
    }
}
