//! Rust mirrors of the structs in `forward/shaders/common.wgsl` and `forward/shaders/project.wgsl`, shared by the
//! forward, backward and mesh passes; `tests/shaders_validate.rs` checks them against naga's layout of the WGSL.

use bytemuck::{Pod, Zeroable};
use glam::Vec3;

use crate::camera::Camera;
use crate::types::{RenderSettings, TAN_CLAMP, tiles};

/// Format of the mesh pass's layer: rgb colour, a = camera z (−1: no mesh).
pub const MESH_LAYER_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba32Float;
/// Format of the mesh pass's depth attachment.
pub const MESH_DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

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
    pub batch: [u32; 4],
    pub pad: [[u32; 4]; 4],
}

/// Bytes between two cameras in the per-batch camera buffer: the struct's size (it is read as a storage array by
/// the batched passes) and the dynamic-offset alignment (the mesh and backward passes read one camera as a uniform).
pub const CAMERA_STRIDE: u64 = 256;

/// Where one camera's work sits in a batch.
#[derive(Debug, Clone, Copy, Default)]
pub struct BatchSlot {
    /// The camera's index among the batch's cameras (its projected pairs start at `camera * splat count`).
    pub camera: u32,
    /// Its first tile in the batch's tile id space.
    pub first_tile: u32,
    /// Its first pixel in the batch's output images.
    pub first_pixel: u32,
    /// Cameras in the batch.
    pub cameras: u32,
}

impl CameraUniform {
    pub fn new(
        cam: &Camera,
        s: &RenderSettings,
        num_splats: u32,
        has_mesh: bool,
        capacity: u32,
        slot: BatchSlot,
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
            tan_clamp: [TAN_CLAMP * tan_x, TAN_CLAMP * tan_y, 0.0, 0.0],
            background: [s.background.x, s.background.y, s.background.z, 0.0],
            size: [cam.width, cam.height, tiles_x, tiles_y],
            scene: [num_splats, has_mesh as u32, capacity, slot.cameras],
            batch: [slot.camera, slot.first_tile, slot.first_pixel, 0],
            pad: [[0; 4]; 4],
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_camera_fills_its_stride() {
        // The batched passes index the camera buffer as an array: the struct must be exactly one stride.
        assert_eq!(size_of::<CameraUniform>() as u64, CAMERA_STRIDE);
    }
}

/// `OptimStep` in `optim/shaders/adam_step.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct OptimStepUniform {
    pub lr_position: f32,
    pub lr_opacity: f32,
    pub lr_scale: f32,
    pub lr_rotation: f32,
    pub lr_sh0: f32,
    pub lr_sh_rest: f32,
    pub beta1: f32,
    pub beta2: f32,
    pub epsilon: f32,
    pub bias1: f32,
    pub bias2: f32,
    pub opacity_reg: f32,
    pub scale_reg: f32,
    pub count: f32,
    pub noise_scale: f32,
    pub accumulate: u32,
    pub sh_active: u32,
    pub pad0: u32,
    pub pad1: u32,
    pub pad2: u32,
}
