//! What every ground generator provides ([`TileHeights`]), the tile it is asked about
//! ([`Tile`]) and the checks they share.

use rand_chacha::ChaCha8Rng;

use super::TerrainConfig;
use crate::error::SimResult;
use crate::validate::check;

/// One tile of the grid, as a generator sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tile {
    /// Index along X (0 at the grid's back edge, `terrain.x_min`).
    pub ix: usize,
    /// Index along Y (0 at the grid's right edge).
    pub iy: usize,
    /// Rows since the first feature row (`terrain.feature_start`); 0 before it.
    pub row: usize,
    /// Whether the tile lies at or beyond the first feature row (before it the ground is the
    /// flat spawn platform).
    pub is_feature: bool,
    /// Tiles of the grid along Y.
    pub tiles_y: usize,
}

/// A ground generator's rule: the height of each tile, its parameters' checks and the band
/// in which limbs may spawn. [`super::Terrain::generate`] asks it about every tile, row by
/// row (`iy` outer, `ix` inner), with one random stream: a rule draws what it needs.
pub trait TileHeights {
    /// Checks the parameters; errors name `field.<parameter>` (`field` is
    /// `terrain.generator`) and the valid range.
    fn validate(&self, field: &str, cfg: &TerrainConfig) -> SimResult<()>;

    /// The top (m above z = 0) of tile `t`, or `None` for a hole down to the pit floor.
    fn height(&self, t: &Tile, rng: &mut ChaCha8Rng) -> Option<f32>;

    /// Tiles (along Y, centred on y = 0) of the band in which limbs may spawn. Default: the
    /// whole grid.
    fn spawn_tiles(&self, cfg: &TerrainConfig) -> usize {
        cfg.tiles_y
    }
}

/// Checks a height parameter: in [0, 20] m.
pub(crate) fn check_height(field: &str, v: f32) -> SimResult<()> {
    check(
        v.is_finite() && (0.0..=20.0).contains(&v),
        field,
        v,
        "a height in [0, 20] m",
    )
}

/// Checks a row-count parameter: in 1..=1000.
pub(crate) fn check_rows(field: &str, v: usize) -> SimResult<()> {
    check((1..=1000).contains(&v), field, v, "an integer in 1..=1000")
}
