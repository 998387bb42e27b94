//! The ground: a grid of box tiles with their own heights, built by named generators.
//!
//! The grid covers `x ∈ [x_min, x_min + tiles_x·tile_size)` and
//! `y ∈ [−tiles_y·tile_size/2, +tiles_y·tile_size/2)` in the world frame (Z up, +X forward).
//! Tile `(ix, iy)` is stored at index `iy·tiles_x + ix`. Every solid tile is a box from the
//! pit floor up to its top height, so tiles are thick and nothing tunnels through them. A
//! missing tile (a hole) drops to the pit floor, a slab at `z = −pit_depth` that extends
//! [`PIT_MARGIN`] metres beyond the grid on every side and is closed by walls
//! [`PIT_WALL_HEIGHT`] metres above the highest tile: nothing falls forever or wanders off.
//!
//! Each generator is one file: its parameters and its [`TileHeights`] rule (the height of
//! each tile, its checks, its spawn band). A new ground is a new file, a variant of
//! [`Generator`] and its arm in [`Generator::tiles`].

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::SimResult;
use crate::validate::check;

mod bimodal;
mod bumpy;
mod flat;
mod gaps;
mod generator;
mod hurdles;
mod stairs;
mod valley;

pub use bimodal::BimodalParams;
pub use bumpy::BumpyParams;
pub use flat::Flat;
pub use gaps::GapsParams;
pub use generator::{Tile, TileHeights};
pub use hurdles::HurdlesParams;
pub use stairs::StairsParams;
pub use valley::ValleyParams;

/// Largest side (m) of a merged ground box; see [`Terrain::boxes`].
pub const MAX_BOX_SIDE: f32 = 4.0;

/// How far (m) the pit floor extends beyond the tile grid on every side; walls close it.
pub const PIT_MARGIN: f32 = 20.0;

/// Height (m) of the pit's walls above the highest tile.
pub const PIT_WALL_HEIGHT: f32 = 5.0;

/// Most tiles a terrain may have (`tiles_x · tiles_y`): 500 × 500. Building an arena costs
/// about 1 µs and 1 KB per tile (a 2000 × 2000 grid took 36 s and 2.5 GB per arena).
pub const MAX_TILES: usize = 250_000;

/// Largest |coordinate| (m) of the grid's placement fields (`x_min`, `spawn_x`,
/// `feature_start`): far beyond any arena, well inside f32's metre-exact range.
pub const MAX_COORDINATE: f32 = 10_000.0;

/// Parameters of the procedural ground; the generator decides the tile heights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TerrainConfig {
    /// Edge length of a square tile in metres. Default 1.0.
    pub tile_size: f32,
    /// X coordinate (m) of the back edge of the grid. Default −20.
    pub x_min: f32,
    /// Number of tiles along X. Default 40.
    pub tiles_x: usize,
    /// Number of tiles along Y (the grid is centred on y = 0). Default 40.
    pub tiles_y: usize,
    /// Depth (m) of the pit floor below z = 0. Default 3.
    pub pit_depth: f32,
    /// Friction of the pit floor (under holes and beyond the grid) as a fraction of
    /// `world.friction`, in [0, 1]. Default 1 (the same as the tiles). At 0, limbs that fall
    /// off the grid keep the horizontal momentum they left with but cannot push themselves
    /// along, as when the paper's limbs left its finite terrain (docs/pilots/locomotion-ice.md).
    pub pit_friction_factor: f32,
    /// X (m) from which the generator's features begin; tiles whose centre lies before it are
    /// flat at height 0 (so that limbs spawn on clear ground). `None`: everywhere. Default `None`.
    pub feature_start: Option<f32>,
    /// Centre of the spawn square along X (m); the square is centred on y = 0. Default 0.
    pub spawn_x: f32,
    /// Height (m, above the highest tile) of frictionless walls along the four edges of the
    /// grid; 0 for none. Default 0. The stand-up arenas use 5 m so that limbs cannot wander off
    /// into the pit (frictionless, because with friction trained assemblies climbed them like
    /// powered wheels and stood on top).
    pub edge_wall_height: f32,
    /// The generator and its parameters.
    pub generator: Generator,
}

impl Default for TerrainConfig {
    fn default() -> Self {
        Self {
            tile_size: 1.0,
            x_min: -20.0,
            tiles_x: 40,
            tiles_y: 40,
            pit_depth: 3.0,
            pit_friction_factor: 1.0,
            feature_start: None,
            spawn_x: 0.0,
            edge_wall_height: 0.0,
            generator: Generator::Flat {},
        }
    }
}

/// A named terrain generator. Heights are tile tops in metres above z = 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Generator {
    /// Every tile at height 0 (takes no parameters: `max_height` beside it is an error).
    Flat {},
    /// Independent uniform tile heights in `[0, max_height]` (the locomotion training ground).
    Bumpy(BumpyParams),
    /// Bumps from two modes: with probability `p_high` a tile is uniform in
    /// `[high_min, high_max]`, else uniform in `[0, low_max]`.
    Bimodal(BimodalParams),
    /// Rows rising along +X: every `rows_per_step` rows the height grows by `step_height`.
    Stairs(StairsParams),
    /// Periodic raised rows across the track: in every `period_rows` rows the first
    /// `hurdle_rows` are raised to `height`.
    Hurdles(HurdlesParams),
    /// Alternating platforms and holes along +X: `platform_rows` solid rows, then `gap_rows`
    /// removed rows, repeated.
    Gaps(GapsParams),
    /// A corridor along +X, `corridor_tiles` wide and centred on y = 0, between walls of
    /// `wall_height`; the corridor floor has uniform bumps in `[0, bump_height]`.
    Valley(ValleyParams),
}

impl Generator {
    /// The generator's tile rule.
    pub fn tiles(&self) -> &dyn TileHeights {
        match self {
            Generator::Flat {} => &Flat,
            Generator::Bumpy(p) => p,
            Generator::Bimodal(p) => p,
            Generator::Stairs(p) => p,
            Generator::Hurdles(p) => p,
            Generator::Gaps(p) => p,
            Generator::Valley(p) => p,
        }
    }
}

impl TerrainConfig {
    /// Checks every field; the error names the field and its valid range.
    pub fn validate(&self) -> SimResult<()> {
        check(
            self.tile_size.is_finite() && self.tile_size >= 0.05 && self.tile_size <= 100.0,
            "terrain.tile_size",
            self.tile_size,
            "a size in [0.05, 100] m",
        )?;
        check(
            (1..=2000).contains(&self.tiles_x),
            "terrain.tiles_x",
            self.tiles_x,
            "1..=2000",
        )?;
        check(
            (1..=2000).contains(&self.tiles_y),
            "terrain.tiles_y",
            self.tiles_y,
            "1..=2000",
        )?;
        check(
            self.tiles_x * self.tiles_y <= MAX_TILES,
            "terrain.tiles_x",
            self.tiles_x,
            &format!(
                "at most {MAX_TILES} tiles in all (tiles_x · tiles_y; tiles_y = {}): each tile is a collider of every arena",
                self.tiles_y
            ),
        )?;
        for (field, v) in [
            ("terrain.x_min", self.x_min),
            ("terrain.spawn_x", self.spawn_x),
        ] {
            check(
                v.is_finite() && v.abs() <= MAX_COORDINATE,
                field,
                v,
                &format!("a coordinate in [-{MAX_COORDINATE}, {MAX_COORDINATE}] m"),
            )?;
        }
        check(
            self.pit_depth.is_finite() && self.pit_depth >= 0.5 && self.pit_depth <= 100.0,
            "terrain.pit_depth",
            self.pit_depth,
            "a depth in [0.5, 100] m",
        )?;
        let f = self.pit_friction_factor;
        check(
            f.is_finite() && (0.0..=1.0).contains(&f),
            "terrain.pit_friction_factor",
            f,
            "a fraction of world.friction in [0, 1]",
        )?;
        check(
            self.edge_wall_height.is_finite() && (0.0..=100.0).contains(&self.edge_wall_height),
            "terrain.edge_wall_height",
            self.edge_wall_height,
            "a height in [0, 100] m (0: no walls)",
        )?;
        if let Some(f) = self.feature_start {
            check(
                f.is_finite() && f.abs() <= MAX_COORDINATE,
                "terrain.feature_start",
                f,
                &format!("a coordinate in [-{MAX_COORDINATE}, {MAX_COORDINATE}] m"),
            )?;
        }
        self.generator.tiles().validate("terrain.generator", self)?;
        Ok(())
    }

    /// Half-width (m, along Y) of the band in which limbs may spawn: the corridor of a
    /// valley, else the whole grid.
    pub fn spawn_half_width(&self) -> f32 {
        let tiles = self.generator.tiles().spawn_tiles(self);
        0.5 * tiles as f32 * self.tile_size
    }
}

/// A generated ground: tile tops and holes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Terrain {
    /// Tile edge length (m).
    pub tile_size: f32,
    /// X (m) of the grid's back edge.
    pub x_min: f32,
    /// Y (m) of the grid's right edge (−tiles_y·tile_size/2).
    pub y_min: f32,
    /// Tiles along X.
    pub tiles_x: usize,
    /// Tiles along Y.
    pub tiles_y: usize,
    /// Top height (m, world Z) of tile `iy·tiles_x + ix`; `None` for a hole.
    pub heights: Vec<Option<f32>>,
    /// Z (m) of the top of the pit floor.
    pub pit_floor: f32,
    /// Friction of the pit floor as a fraction of the world's (1: the same as the tiles).
    #[serde(default = "default_pit_friction_factor")]
    pub pit_friction_factor: f32,
    /// Height (m) above the highest tile of the walls along the grid's edges; 0 for none.
    #[serde(default)]
    pub edge_wall_height: f32,
}

/// A solid box of the ground in world coordinates (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundBox {
    /// Lower corner (x, y, z).
    pub min: [f32; 3],
    /// Upper corner (x, y, z).
    pub max: [f32; 3],
    /// Friction of the box as a fraction of the world's (`world.friction`): 1 for tiles, 0 for
    /// walls (edge and pit walls, so that limbs cannot climb them like wheels), and
    /// `terrain.pit_friction_factor` for the pit floor.
    pub friction_factor: f32,
}

/// Serde default of [`Terrain::pit_friction_factor`] for recordings made before it existed.
fn default_pit_friction_factor() -> f32 {
    1.0
}

/// Four frictionless walls of thickness `t` just outside the rectangle `[x0, x1] × [y0, y1]`.
fn walls(x0: f32, x1: f32, y0: f32, y1: f32, z0: f32, z1: f32, t: f32) -> [GroundBox; 4] {
    let b = |min: [f32; 3], max: [f32; 3]| GroundBox {
        min,
        max,
        friction_factor: 0.0,
    };
    [
        b([x0 - t, y0 - t, z0], [x0, y1 + t, z1]),
        b([x1, y0 - t, z0], [x1 + t, y1 + t, z1]),
        b([x0, y0 - t, z0], [x1, y0, z1]),
        b([x0, y1, z0], [x1, y1 + t, z1]),
    ]
}

impl Terrain {
    /// Checks a terrain read from a file (a recording): a grid of at most [`MAX_TILES`]
    /// tiles, one height per tile, finite numbers. The error names the field.
    pub fn check(&self) -> SimResult<()> {
        check(
            self.tile_size.is_finite() && (0.05..=100.0).contains(&self.tile_size),
            "terrain.tile_size",
            self.tile_size,
            "a size in [0.05, 100] m",
        )?;
        check(
            self.tiles_x >= 1
                && self.tiles_y >= 1
                && self.tiles_x.saturating_mul(self.tiles_y) <= MAX_TILES,
            "terrain.tiles_x",
            format!("{} (tiles_y = {})", self.tiles_x, self.tiles_y),
            &format!("a grid of 1 to {MAX_TILES} tiles"),
        )?;
        check(
            self.heights.len() == self.tiles_x * self.tiles_y,
            "terrain.heights",
            format!("{} entries", self.heights.len()),
            &format!(
                "tiles_x · tiles_y = {} entries",
                self.tiles_x * self.tiles_y
            ),
        )?;
        for (field, v) in [
            ("terrain.x_min", self.x_min),
            ("terrain.y_min", self.y_min),
            ("terrain.pit_floor", self.pit_floor),
            ("terrain.pit_friction_factor", self.pit_friction_factor),
            ("terrain.edge_wall_height", self.edge_wall_height),
        ] {
            check(v.is_finite(), field, v, "a finite number")?;
        }
        if let Some(k) = self
            .heights
            .iter()
            .position(|h| h.is_some_and(|h| !h.is_finite()))
        {
            return Err(crate::SimError::invalid(
                &format!("terrain.heights[{k}]"),
                self.heights[k].unwrap_or_default(),
                "a finite height or null (a hole)",
            ));
        }
        Ok(())
    }

    /// Runs the configured generator with `rng`. The config must be valid.
    pub fn generate(cfg: &TerrainConfig, rng: &mut ChaCha8Rng) -> Self {
        let (nx, ny) = (cfg.tiles_x, cfg.tiles_y);
        let mut heights = vec![Some(0.0f32); nx * ny];
        let ts = cfg.tile_size;
        let feature_row0 = cfg
            .feature_start
            .map(|f| ((f - cfg.x_min) / ts).ceil().max(0.0) as usize)
            .unwrap_or(0);
        let generator = cfg.generator.tiles();
        for iy in 0..ny {
            for ix in 0..nx {
                let h = &mut heights[iy * nx + ix];
                *h = generator.height(
                    &Tile {
                        ix,
                        iy,
                        row: ix.saturating_sub(feature_row0),
                        is_feature: ix >= feature_row0,
                        tiles_y: ny,
                    },
                    rng,
                );
            }
        }
        Self {
            tile_size: ts,
            x_min: cfg.x_min,
            y_min: -0.5 * ny as f32 * ts,
            tiles_x: nx,
            tiles_y: ny,
            heights,
            pit_floor: -cfg.pit_depth,
            pit_friction_factor: cfg.pit_friction_factor,
            edge_wall_height: cfg.edge_wall_height,
        }
    }

    /// Tile indices containing world point (x, y), or `None` outside the grid.
    #[inline]
    pub fn tile_at(&self, x: f32, y: f32) -> Option<(usize, usize)> {
        let fx = (x - self.x_min) / self.tile_size;
        let fy = (y - self.y_min) / self.tile_size;
        if fx >= 0.0 && fy >= 0.0 && fx < self.tiles_x as f32 && fy < self.tiles_y as f32 {
            Some((fx as usize, fy as usize))
        } else {
            None
        }
    }

    /// Surface height (m, world Z) under world point (x, y): the tile top, or the pit floor
    /// in a hole or outside the grid.
    #[inline]
    pub fn height_at(&self, x: f32, y: f32) -> f32 {
        match self.tile_at(x, y) {
            Some((ix, iy)) => self.heights[iy * self.tiles_x + ix].unwrap_or(self.pit_floor),
            None => self.pit_floor,
        }
    }

    /// Fills `out` (row-major, `side × side`, rows along +Y, columns along +X) with the
    /// surface heights on a world-aligned square grid of `side × side` points, `spacing`
    /// metres apart, centred on (cx, cy).
    ///
    /// The grid is world-aligned, so the tile column of each grid column and the tile row of
    /// each grid row are found once (same arithmetic as [`Terrain::tile_at`], so the result
    /// equals `height_at` point by point). Columns go in blocks of 64 to stay off the heap.
    pub fn sample_grid(&self, cx: f32, cy: f32, spacing: f32, side: usize, out: &mut [f32]) {
        const BLOCK: usize = 64;
        let half = (side as f32 - 1.0) * 0.5;
        for c0 in (0..side).step_by(BLOCK) {
            let width = (side - c0).min(BLOCK);
            // Tile column of each grid column of the block (usize::MAX: outside the grid).
            let mut cols = [usize::MAX; BLOCK];
            for (j, col) in cols[..width].iter_mut().enumerate() {
                let c = c0 + j;
                let fx = (cx + (c as f32 - half) * spacing - self.x_min) / self.tile_size;
                if fx >= 0.0 && fx < self.tiles_x as f32 {
                    *col = fx as usize;
                }
            }
            for r in 0..side {
                let fy = (cy + (r as f32 - half) * spacing - self.y_min) / self.tile_size;
                let row = &mut out[r * side + c0..r * side + c0 + width];
                if !(fy >= 0.0 && fy < self.tiles_y as f32) {
                    row.fill(self.pit_floor);
                    continue;
                }
                let base = fy as usize * self.tiles_x;
                for (o, &ix) in row.iter_mut().zip(&cols[..width]) {
                    *o = if ix == usize::MAX {
                        self.pit_floor
                    } else {
                        self.heights[base + ix].unwrap_or(self.pit_floor)
                    };
                }
            }
        }
    }

    /// Distance (m) from world point `p` to the ground (tiles and pit floor); 0 inside.
    /// Only tiles within `reach` metres of `p` are considered (farther ones return `reach`).
    pub fn distance_to_ground(&self, p: [f32; 3], reach: f32) -> f32 {
        let mut best = (p[2] - self.pit_floor).max(0.0).min(reach);
        let ts = self.tile_size;
        let ix0 = ((p[0] - reach - self.x_min) / ts).floor().max(0.0) as isize;
        let ix1 = ((p[0] + reach - self.x_min) / ts).floor() as isize;
        let iy0 = ((p[1] - reach - self.y_min) / ts).floor().max(0.0) as isize;
        let iy1 = ((p[1] + reach - self.y_min) / ts).floor() as isize;
        let ix1 = ix1.min(self.tiles_x as isize - 1);
        let iy1 = iy1.min(self.tiles_y as isize - 1);
        for iy in iy0..=iy1 {
            for ix in ix0..=ix1 {
                let Some(top) = self.heights[iy as usize * self.tiles_x + ix as usize] else {
                    continue;
                };
                let x0 = self.x_min + ix as f32 * ts;
                let y0 = self.y_min + iy as f32 * ts;
                let dx = (x0 - p[0]).max(p[0] - (x0 + ts)).max(0.0);
                let dy = (y0 - p[1]).max(p[1] - (y0 + ts)).max(0.0);
                let dz = (self.pit_floor - p[2]).max(p[2] - top).max(0.0);
                best = best.min((dx * dx + dy * dy + dz * dz).sqrt());
            }
        }
        best
    }

    /// The solid boxes of the ground: equal-height tiles merged greedily into rectangles
    /// (first along X, then along Y) of at most [`MAX_BOX_SIDE`] metres a side, every box
    /// reaching down to the pit floor, then the edge walls (if any), the four pit walls and the
    /// pit floor (last). Merging cuts the collider
    /// count; the cap exists because Rapier 0.36's capsule–cuboid contacts lose precision
    /// on large boxes (measured: a capsule lying at rest on a 40 m box starts rolling and
    /// reaches 0.09 m/s within 6 s; on 1–4 m boxes it stays within 0.3 mm).
    pub fn boxes(&self) -> Vec<GroundBox> {
        let mut out = Vec::new();
        let ts = self.tile_size;
        let (nx, ny) = (self.tiles_x, self.tiles_y);
        let mut used = vec![false; nx * ny];
        for iy in 0..ny {
            for ix in 0..nx {
                let k = iy * nx + ix;
                let Some(top) = self.heights[k] else { continue };
                if used[k] {
                    continue;
                }
                let same = |x: usize, y: usize, used: &[bool]| {
                    !used[y * nx + x] && self.heights[y * nx + x] == Some(top)
                };
                let mut x1 = ix;
                let cap = ((MAX_BOX_SIDE / ts).floor() as usize).max(1);
                while x1 + 1 < nx && x1 + 1 - ix < cap && same(x1 + 1, iy, &used) {
                    x1 += 1;
                }
                let mut y1 = iy;
                while y1 + 1 < ny && y1 + 1 - iy < cap && (ix..=x1).all(|x| same(x, y1 + 1, &used))
                {
                    y1 += 1;
                }
                for y in iy..=y1 {
                    for x in ix..=x1 {
                        used[y * nx + x] = true;
                    }
                }
                out.push(GroundBox {
                    min: [
                        self.x_min + ix as f32 * ts,
                        self.y_min + iy as f32 * ts,
                        self.pit_floor,
                    ],
                    max: [
                        self.x_min + (x1 + 1) as f32 * ts,
                        self.y_min + (y1 + 1) as f32 * ts,
                        top.max(self.pit_floor + 0.01),
                    ],
                    friction_factor: 1.0,
                });
            }
        }
        if self.edge_wall_height > 0.0 {
            let (x0, x1, y0, y1) = (self.x_min, self.x_max(), self.y_min, -self.y_min);
            let (z0, z1) = (self.pit_floor, self.max_height() + self.edge_wall_height);
            out.extend(walls(x0, x1, y0, y1, z0, z1, 0.5));
        }
        let (x0, x1) = (self.x_min - PIT_MARGIN, self.x_max() + PIT_MARGIN);
        let (y0, y1) = (self.y_min - PIT_MARGIN, -self.y_min + PIT_MARGIN);
        let (z0, z1) = (self.pit_floor - 1.0, self.max_height() + PIT_WALL_HEIGHT);
        out.extend(walls(x0, x1, y0, y1, z0, z1, 1.0));
        out.push(GroundBox {
            min: [x0, y0, z0],
            max: [x1, y1, self.pit_floor],
            friction_factor: self.pit_friction_factor,
        });
        out
    }

    /// X (m) of the grid's front edge.
    pub fn x_max(&self) -> f32 {
        self.x_min + self.tiles_x as f32 * self.tile_size
    }

    /// Highest tile top (m).
    pub fn max_height(&self) -> f32 {
        self.heights
            .iter()
            .flatten()
            .fold(self.pit_floor, |a, &b| a.max(b))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn gen(g: Generator) -> Terrain {
        let cfg = TerrainConfig {
            generator: g,
            feature_start: Some(0.0),
            ..TerrainConfig::default()
        };
        cfg.validate().unwrap();
        Terrain::generate(&cfg, &mut ChaCha8Rng::seed_from_u64(1))
    }

    #[test]
    fn height_at_matches_tile_array() {
        let t = gen(Generator::Bumpy(BumpyParams::default()));
        for iy in 0..t.tiles_y {
            for ix in 0..t.tiles_x {
                let x = t.x_min + (ix as f32 + 0.37) * t.tile_size;
                let y = t.y_min + (iy as f32 + 0.81) * t.tile_size;
                assert_eq!(Some(t.height_at(x, y)), t.heights[iy * t.tiles_x + ix]);
            }
        }
        assert_eq!(t.height_at(t.x_max() + 1.0, 0.0), t.pit_floor);
    }

    #[test]
    fn stairs_rise_along_x() {
        let t = gen(Generator::Stairs(StairsParams::default()));
        let a = t.height_at(0.5, 0.0);
        let b = t.height_at(1.5, 0.0);
        assert!((b - a - 0.1).abs() < 1e-6 && t.height_at(-0.5, 0.0) == 0.0);
    }

    #[test]
    fn sample_grid_equals_height_at_point_by_point() {
        let t = gen(Generator::Gaps(GapsParams::default()));
        // The observation's 9x9 grid, and one wider than a column block (64).
        for side in [9usize, 70] {
            let mut out = vec![0.0; side * side];
            let half = (side as f32 - 1.0) * 0.5;
            // Centres inside, on edges and beyond the grid (rows and columns outside it).
            for &(cx, cy) in &[
                (0.3, 0.1),
                (t.x_min + 0.05, 0.0),
                (t.x_max() - 0.2, t.y_min + 0.4),
                (t.x_max() + 0.9, 0.0),
            ] {
                t.sample_grid(cx, cy, 0.25, side, &mut out);
                for r in 0..side {
                    for c in 0..side {
                        let x = cx + (c as f32 - half) * 0.25;
                        let y = cy + (r as f32 - half) * 0.25;
                        assert_eq!(
                            out[r * side + c].to_bits(),
                            t.height_at(x, y).to_bits(),
                            "side {side} ({cx}, {cy}) r{r} c{c}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn gaps_are_holes_to_the_pit() {
        let t = gen(Generator::Gaps(GapsParams::default()));
        assert_eq!(t.height_at(0.5, 0.0), t.pit_floor);
        assert_eq!(t.height_at(1.5, 0.0), 0.0);
        assert_eq!(t.height_at(3.5, 0.0), t.pit_floor);
    }

    #[test]
    fn valley_has_walls() {
        let t = gen(Generator::Valley(ValleyParams::default()));
        assert_eq!(t.height_at(0.5, 15.0), 1.0);
        assert!(t.height_at(0.5, 0.5) <= 0.15);
    }

    #[test]
    fn boxes_cover_the_surface() {
        let t = gen(Generator::Hurdles(HurdlesParams::default()));
        let boxes = t.boxes();
        for iy in 0..t.tiles_y {
            for ix in 0..t.tiles_x {
                let x = t.x_min + (ix as f32 + 0.5) * t.tile_size;
                let y = t.y_min + (iy as f32 + 0.5) * t.tile_size;
                let top = boxes
                    .iter()
                    .filter(|b| b.min[0] <= x && x < b.max[0] && b.min[1] <= y && y < b.max[1])
                    .map(|b| b.max[2])
                    .fold(f32::MIN, f32::max);
                assert_eq!(top, t.height_at(x, y));
            }
        }
    }

    #[test]
    fn pit_floor_friction_is_configurable_and_checked() {
        let mut cfg = TerrainConfig {
            pit_friction_factor: 0.25,
            ..TerrainConfig::default()
        };
        let t = Terrain::generate(&cfg, &mut ChaCha8Rng::seed_from_u64(1));
        let boxes = t.boxes();
        let (floor, rest) = boxes.split_last().unwrap();
        assert_eq!(floor.max[2], t.pit_floor);
        assert_eq!(floor.friction_factor, 0.25);
        // Tiles keep the world's friction and walls have none.
        assert!(rest
            .iter()
            .all(|b| b.friction_factor == 1.0 || b.friction_factor == 0.0));
        assert_eq!(rest.iter().filter(|b| b.friction_factor == 0.0).count(), 4);
        cfg.pit_friction_factor = 1.5;
        let e = cfg.validate().unwrap_err().to_string();
        assert!(
            e.contains("terrain.pit_friction_factor") && e.contains("[0, 1]"),
            "{e}"
        );
    }

    #[test]
    fn level_ground_is_merged_into_capped_boxes() {
        let t = gen(Generator::Flat {});
        // 40 x 40 tiles of 1 m in 4 m squares, four walls and the pit floor.
        assert_eq!(t.boxes().len(), 105);
    }

    #[test]
    fn distance_to_ground() {
        let t = gen(Generator::Flat {});
        assert!((t.distance_to_ground([0.3, 0.2, 0.5], 1.0) - 0.5).abs() < 1e-6);
        assert_eq!(t.distance_to_ground([0.3, 0.2, -0.1], 1.0), 0.0);
        let g = gen(Generator::Gaps(GapsParams::default()));
        // In the middle of the first 1 m gap, 0.2 m below the tile tops: 0.5 m to each wall.
        let d = g.distance_to_ground([0.5, 0.0, -0.2], 2.0);
        assert!((d - 0.5).abs() < 1e-5, "{d}");
    }
}
