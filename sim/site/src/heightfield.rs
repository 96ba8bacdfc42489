//! The ground model: a regular grid of the site's top-surface height (ground, roofs, canopy: what a UAV flying
//! over the site must clear), sampled from the collision mesh by vertical ray casts. `ground_z(x, y)` and
//! `height_above_ground(p)` are O(1) (bilinear between the four nearest cell centres; outside the grid the nearest
//! edge value). Cells that no ray hit (holes, outside the surveyed area) take the lowest known height and are
//! counted in `unknown_cells`.
//!
//! File format (`SITE_DIR/heightfield.bin`, little endian): magic `b"STHF0001"`, `nx: u32`, `ny: u32`,
//! `x0: f64`, `y0: f64` (centre of cell (0, 0), scene frame), `cell: f64`, then `nx * ny` `f32` heights, row by row
//! from y0 upward (index `j * nx + i`), then `nx * ny` bytes: 1 where the mesh was hit.

use std::path::{Path, PathBuf};

use glam::Vec3;
use rayon::prelude::*;

use crate::mesh::SiteMesh;

const MAGIC: &[u8; 8] = b"STHF0001";

#[derive(Debug, thiserror::Error)]
pub enum HeightfieldError {
    #[error("cannot read heightfield {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {message}; rebuild it with `swarmtwin mesh SITE_DIR`")]
    Invalid { path: PathBuf, message: String },
    #[error("heightfield cell {cell} must be a positive length")]
    BadCell { cell: f64 },
}

#[derive(Debug, Clone, PartialEq)]
pub struct Heightfield {
    pub nx: usize,
    pub ny: usize,
    /// Centre of cell (0, 0), scene frame.
    pub x0: f64,
    pub y0: f64,
    /// Cell edge, scene units.
    pub cell: f64,
    /// Top-surface height per cell, row-major from `y0` upward.
    pub z: Vec<f32>,
    /// Whether the cell's height came from a mesh hit (else filled).
    pub known: Vec<bool>,
}

impl Heightfield {
    /// Sample `mesh` on a grid of `cell` covering its horizontal bounds (cell centres inside them).
    pub fn from_mesh(mesh: &SiteMesh, cell: f64) -> Result<Self, HeightfieldError> {
        if !(cell > 0.0 && cell.is_finite()) {
            return Err(HeightfieldError::BadCell { cell });
        }
        let (lo, hi) = mesh.bounds();
        let nx = (((hi.x - lo.x) as f64 / cell).ceil() as usize).max(1);
        let ny = (((hi.y - lo.y) as f64 / cell).ceil() as usize).max(1);
        let x0 = lo.x as f64 + 0.5 * cell;
        let y0 = lo.y as f64 + 0.5 * cell;
        let top = hi.z + 1.0;
        let depth = hi.z - lo.z + 2.0;
        let hits: Vec<Option<f32>> = (0..nx * ny)
            .into_par_iter()
            .with_min_len(512)
            .map(|k| {
                let (i, j) = (k % nx, k / nx);
                let o = Vec3::new(
                    (x0 + i as f64 * cell) as f32,
                    (y0 + j as f64 * cell) as f32,
                    top,
                );
                mesh.first_hit(o, -Vec3::Z, depth).map(|h| top - h.distance)
            })
            .collect();
        let fill = hits.iter().flatten().copied().fold(f32::INFINITY, f32::min);
        let fill = if fill.is_finite() { fill } else { lo.z };
        Ok(Self {
            nx,
            ny,
            x0,
            y0,
            cell,
            z: hits.iter().map(|h| h.unwrap_or(fill)).collect(),
            known: hits.iter().map(Option::is_some).collect(),
        })
    }

    /// Height of the top surface at `(x, y)` (scene frame), O(1).
    pub fn ground_z(&self, x: f64, y: f64) -> f32 {
        let fx = ((x - self.x0) / self.cell).clamp(0.0, (self.nx - 1) as f64);
        let fy = ((y - self.y0) / self.cell).clamp(0.0, (self.ny - 1) as f64);
        let (i, j) = (fx.floor() as usize, fy.floor() as usize);
        let (i1, j1) = ((i + 1).min(self.nx - 1), (j + 1).min(self.ny - 1));
        let (tx, ty) = ((fx - i as f64) as f32, (fy - j as f64) as f32);
        let z = |i: usize, j: usize| self.z[j * self.nx + i];
        let a = z(i, j) + (z(i1, j) - z(i, j)) * tx;
        let b = z(i, j1) + (z(i1, j1) - z(i, j1)) * tx;
        a + (b - a) * ty
    }

    /// Height of `p` above the top surface below it.
    pub fn height_above_ground(&self, p: Vec3) -> f32 {
        p.z - self.ground_z(p.x as f64, p.y as f64)
    }

    /// How far `p` lies above the highest known top surface of its cell and the eight around it (a splat on a
    /// roof's edge may lie over the ground cell beside the roof); `None` outside the grid or where none of those
    /// cells was hit (nothing is known there).
    pub fn height_above_known_top(&self, p: Vec3) -> Option<f32> {
        let fi = ((p.x as f64 - self.x0) / self.cell).round();
        let fj = ((p.y as f64 - self.y0) / self.cell).round();
        if !(fi >= 0.0 && fj >= 0.0 && fi < self.nx as f64 && fj < self.ny as f64) {
            return None;
        }
        let (i, j) = (fi as usize, fj as usize);
        let mut top = f32::NEG_INFINITY;
        for jj in j.saturating_sub(1)..=(j + 1).min(self.ny - 1) {
            for ii in i.saturating_sub(1)..=(i + 1).min(self.nx - 1) {
                let k = jj * self.nx + ii;
                if self.known[k] {
                    top = top.max(self.z[k]);
                }
            }
        }
        top.is_finite().then_some(p.z - top)
    }

    pub fn unknown_cells(&self) -> usize {
        self.known.iter().filter(|k| !**k).count()
    }

    /// (min, max) of the known heights (all heights when none is known).
    pub fn height_range(&self) -> (f32, f32) {
        let it = self
            .z
            .iter()
            .zip(&self.known)
            .filter(|(_, k)| **k)
            .map(|(z, _)| *z);
        let (lo, hi) = it.fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), z| {
            (a.min(z), b.max(z))
        });
        if lo.is_finite() {
            (lo, hi)
        } else {
            let lo = self.z.iter().copied().fold(f32::INFINITY, f32::min);
            let hi = self.z.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            (lo, hi)
        }
    }

    /// Horizontal extent covered by the cells: (x_min, y_min, x_max, y_max).
    pub fn extent(&self) -> [f64; 4] {
        let h = 0.5 * self.cell;
        [
            self.x0 - h,
            self.y0 - h,
            self.x0 + (self.nx as f64 - 0.5) * self.cell,
            self.y0 + (self.ny as f64 - 0.5) * self.cell,
        ]
    }

    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        let mut out = Vec::with_capacity(40 + self.z.len() * 5);
        out.extend(MAGIC);
        out.extend((self.nx as u32).to_le_bytes());
        out.extend((self.ny as u32).to_le_bytes());
        for v in [self.x0, self.y0, self.cell] {
            out.extend(v.to_le_bytes());
        }
        for z in &self.z {
            out.extend(z.to_le_bytes());
        }
        out.extend(self.known.iter().map(|&k| k as u8));
        let tmp = path.with_extension("bin.tmp");
        std::fs::write(&tmp, out)?;
        std::fs::rename(tmp, path)
    }

    pub fn read(path: &Path) -> Result<Self, HeightfieldError> {
        let data = std::fs::read(path).map_err(|source| HeightfieldError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let bad = |message: &str| HeightfieldError::Invalid {
            path: path.to_path_buf(),
            message: message.into(),
        };
        if data.len() < 40 || &data[..8] != MAGIC {
            return Err(bad("not a swarmtwin heightfield (bad magic)"));
        }
        let u = |o: usize| u32::from_le_bytes(data[o..o + 4].try_into().expect("4 bytes")) as usize;
        let f = |o: usize| f64::from_le_bytes(data[o..o + 8].try_into().expect("8 bytes"));
        let (nx, ny) = (u(8), u(12));
        let (x0, y0, cell) = (f(16), f(24), f(32));
        let n = nx
            .checked_mul(ny)
            .ok_or_else(|| bad("grid size overflows"))?;
        if nx == 0 || ny == 0 || data.len() != 40 + n * 5 {
            return Err(bad("size does not match its grid (truncated?)"));
        }
        if !(cell > 0.0 && x0.is_finite() && y0.is_finite()) {
            return Err(bad("bad origin or cell size"));
        }
        let z: Vec<f32> = data[40..40 + 4 * n]
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
            .collect();
        if z.iter().any(|v| !v.is_finite()) {
            return Err(bad("a height is not finite"));
        }
        let known = data[40 + 4 * n..].iter().map(|&b| b != 0).collect();
        Ok(Self {
            nx,
            ny,
            x0,
            y0,
            cell,
            z,
            known,
        })
    }
}
