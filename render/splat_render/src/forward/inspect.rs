//! The intermediate lists of a batch, read back for the per-pass tests against the CPU reference and for
//! debugging: what `project`, the compaction and depth sort, `count_tiles` + scan, `emit_intersections` + the tile
//! sort, and `tile_ranges` left in the working buffers.

use super::{Frame, GpuScene, RenderError, RenderSettings, SplatRenderer};
use crate::camera::Camera;
use crate::gpu_types::ProjectedGpu;
use crate::gpu_util;

/// One batch's pass outputs. Pairs are (camera, splat) at `camera * splats + splat`.
#[derive(Debug, Clone)]
pub struct BatchPasses {
    pub frames: Vec<Frame>,
    /// `project`: every pair's projection (radius 0: culled).
    pub projected: Vec<ProjectedGpu>,
    /// The compacted visible pairs sorted by depth: (depth key, pair).
    pub depth_sorted: Vec<(u32, u32)>,
    /// Tiles each sorted pair covers, and their exclusive prefix sum.
    pub tile_counts: Vec<u32>,
    pub tile_offsets: Vec<u32>,
    /// The tile-sorted intersections: (batch tile id, pair).
    pub intersections: Vec<(u32, u32)>,
    /// Each batch tile's `[start, end)` in `intersections`.
    pub ranges: Vec<[u32; 2]>,
}

impl SplatRenderer {
    /// Render `cameras` as one batch and read back every pass's output. Cameras that do not fit one batch are an
    /// error (the buffers would hold only the last batch's lists).
    pub fn inspect(
        &mut self,
        scene: &GpuScene,
        cameras: &[Camera],
        settings: &RenderSettings,
    ) -> Result<BatchPasses, RenderError> {
        if self.batch_end(scene, cameras, 0, false) < cameras.len() {
            return Err(RenderError::Gpu(format!(
                "inspect: {} cameras do not fit one batch; inspect fewer or smaller cameras",
                cameras.len()
            )));
        }
        let frames = self.render(scene, cameras, settings, None)?;
        let pairs = (scene.len() * cameras.len() as u32) as u64;
        let tiles: u64 = cameras
            .iter()
            .map(|c| {
                let (x, y) = crate::types::tiles(c.width, c.height);
                (x * y) as u64
            })
            .sum();
        let work = self
            .work
            .as_ref()
            .expect("a render fills the working buffers");
        let ctx = &self.ctx;
        let read = |b: &wgpu::Buffer, bytes: u64| gpu_util::copy_and_read(ctx, b, bytes);
        let u32s = |b: &wgpu::Buffer, count: u64| -> Result<Vec<u32>, RenderError> {
            let bytes = read(b, count * 4)?;
            Ok(bytemuck::cast_slice::<u8, u32>(&bytes)[..count as usize].to_vec())
        };
        let visible = u32s(&work.visible_count, 1)?[0] as u64;
        let total = (u32s(&work.totals, 1)?[0] as u64).min(work.capacity as u64);
        let bytes = read(&work.projected, pairs * size_of::<ProjectedGpu>() as u64)?;
        let projected = bytemuck::cast_slice::<u8, ProjectedGpu>(&bytes)[..pairs as usize].to_vec();
        let kv = |v: Vec<u32>| v.chunks(2).map(|p| (p[0], p[1])).collect::<Vec<_>>();
        let depth_sorted = kv(u32s(&work.depth_sorted, visible * 2)?);
        let tile_counts = u32s(&work.tile_counts, visible)?;
        let tile_offsets = u32s(&work.tile_offsets, visible)?;
        let sorted = kv(u32s(&work.intersections_sorted, total * 2)?);
        let isect_pair = u32s(&work.isect_splat, work.capacity as u64)?;
        let intersections = sorted
            .iter()
            .map(|&(tile, slot)| (tile, isect_pair[slot as usize]))
            .collect();
        let ranges = u32s(&work.ranges, tiles * 2)?
            .chunks(2)
            .map(|r| [r[0], r[1]])
            .collect();
        Ok(BatchPasses {
            frames,
            projected,
            depth_sorted,
            tile_counts,
            tile_offsets,
            intersections,
            ranges,
        })
    }
}
