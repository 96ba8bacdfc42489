//! Rust mirrors of the structs in `shaders/common.wgsl` and `shaders/project.wgsl`; the tests pin their sizes.

use bytemuck::{Pod, Zeroable};
use glam::Vec3;

use crate::camera::Camera;
use crate::reference::RenderSettings;

/// `Camera` in `common.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct CameraUniform {
    pub view: [[f32; 4]; 4],
    pub centre: [f32; 4],
    pub focal: [f32; 4],
    pub clip: [f32; 4],
    pub tan_clamp: [f32; 4],
    pub background: [f32; 4],
    pub size: [u32; 4],
    pub scene: [u32; 4],
}

/// Bytes between two cameras' uniforms in the per-batch uniform buffer (the dynamic-offset alignment).
pub const CAMERA_STRIDE: u64 = 256;

impl CameraUniform {
    pub fn new(
        cam: &Camera,
        s: &RenderSettings,
        num_splats: u32,
        has_mesh: bool,
        capacity: u32,
    ) -> Self {
        let (tiles_x, tiles_y) = tiles(cam.width, cam.height);
        let view = cam.view_matrix();
        let tan_x = 0.5 * cam.width as f32 / cam.fx;
        let tan_y = 0.5 * cam.height as f32 / cam.fy;
        let c: Vec3 = cam.centre();
        Self {
            view: view.to_cols_array_2d(),
            centre: [c.x, c.y, c.z, 0.0],
            focal: [cam.fx, cam.fy, cam.cx, cam.cy],
            clip: [s.near, s.far, s.low_pass, 0.0],
            tan_clamp: [1.3 * tan_x, 1.3 * tan_y, 0.0, 0.0],
            background: [s.background.x, s.background.y, s.background.z, 0.0],
            size: [cam.width, cam.height, tiles_x, tiles_y],
            scene: [num_splats, has_mesh as u32, capacity, 0],
        }
    }
}

/// `Chunk` in `project.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct ChunkUniform {
    pub offset: u32,
    pub count: u32,
    pub sh_degree: u32,
    pub coeffs: u32,
}

/// `Projected` in `common.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct ProjectedGpu {
    pub xy_depth_opacity: [f32; 4],
    pub conic_radius: [f32; 4],
    pub colour: [f32; 4],
}

/// Side of a square screen tile in pixels (`TILE` in `common.wgsl`).
pub const TILE: u32 = 16;

/// Tiles across and down an image.
pub fn tiles(width: u32, height: u32) -> (u32, u32) {
    (width.div_ceil(TILE), height.div_ceil(TILE))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gpu_struct_sizes_match_wgsl() {
        assert_eq!(size_of::<CameraUniform>(), 176);
        assert!(size_of::<CameraUniform>() as u64 <= CAMERA_STRIDE);
        assert_eq!(size_of::<ChunkUniform>(), 16);
        assert_eq!(size_of::<ProjectedGpu>(), 48);
        assert_eq!(size_of::<lampshade::KeyValue>(), 8);
    }

    #[test]
    fn tile_counts_round_up() {
        assert_eq!(tiles(256, 144), (16, 9));
        assert_eq!(tiles(1920, 1080), (120, 68));
        assert_eq!(tiles(1, 1), (1, 1));
    }
}
