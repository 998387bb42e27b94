//! Flat ground: every tile at height 0.

use rand_chacha::ChaCha8Rng;

use super::generator::{Tile, TileHeights};
use super::TerrainConfig;
use crate::error::SimResult;

/// The rule of [`super::Generator::Flat`] (which takes no parameters).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Flat;

impl TileHeights for Flat {
    fn validate(&self, _field: &str, _cfg: &TerrainConfig) -> SimResult<()> {
        Ok(())
    }

    fn height(&self, _t: &Tile, _rng: &mut ChaCha8Rng) -> Option<f32> {
        Some(0.0)
    }
}
