//! Tile lists of one camera: every projected splat listed, front to back, in the tiles where it can change a pixel
//! ([`splat_tile_rect`], the GPU's rule). Counting, an exclusive prefix sum and a fill in depth order, so each
//! tile's list is already sorted: no per-tile sort.

use crate::cpu::blend::Splat2d;
use crate::reference::Projected;
use crate::types::{alpha_extent, splat_tile_rect, tiles};

/// The splats of one camera and the tiles' lists over them.
pub(crate) struct TileLists {
    pub(crate) splats: Vec<Splat2d>,
    /// `offsets[t]..offsets[t + 1]` in `items` is tile `t`'s list (tiles row-major).
    pub(crate) offsets: Vec<u32>,
    pub(crate) items: Vec<u32>,
    pub(crate) tiles_x: u32,
}

impl TileLists {
    /// Bin `projected` (sorted front to back) for a `width` x `height` image.
    pub(crate) fn new(projected: &[Projected], width: u32, height: u32) -> Self {
        let grid = tiles(width, height);
        let n_tiles = (grid.0 * grid.1) as usize;
        let rects: Vec<[u32; 4]> = projected
            .iter()
            .map(|p| splat_tile_rect(p.mean2d, p.radius, p.conic, p.opacity, grid))
            .collect();
        let mut counts = vec![0u32; n_tiles + 1];
        for r in &rects {
            for ty in r[1]..r[3] {
                for tx in r[0]..r[2] {
                    counts[(ty * grid.0 + tx) as usize] += 1;
                }
            }
        }
        let mut offsets = vec![0u32; n_tiles + 1];
        for t in 0..n_tiles {
            offsets[t + 1] = offsets[t] + counts[t];
        }
        let mut cursor = offsets.clone();
        let mut items = vec![0u32; offsets[n_tiles] as usize];
        for (k, r) in rects.iter().enumerate() {
            for ty in r[1]..r[3] {
                for tx in r[0]..r[2] {
                    let t = (ty * grid.0 + tx) as usize;
                    items[cursor[t] as usize] = k as u32;
                    cursor[t] += 1;
                }
            }
        }
        let splats = projected
            .iter()
            .map(|p| Splat2d {
                mean: p.mean2d,
                conic: p.conic,
                opacity: p.opacity,
                depth: p.depth,
                colour: p.colour,
                reach_y: alpha_extent(p.conic, p.opacity).y,
            })
            .collect();
        Self {
            splats,
            offsets,
            items,
            tiles_x: grid.0,
        }
    }

    /// The list of tile `(tx, ty)`.
    pub(crate) fn list(&self, tx: u32, ty: u32) -> &[u32] {
        let t = (ty * self.tiles_x + tx) as usize;
        &self.items[self.offsets[t] as usize..self.offsets[t + 1] as usize]
    }

    /// Splat-tile pairs listed (each is a 16×16 block of blends at most).
    pub(crate) fn pairs(&self) -> usize {
        self.items.len()
    }
}
