//! A pinhole camera: COLMAP camera-from-world pose + intrinsics, in f32 for rendering.

use glam::{Mat3, Vec3};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Rotation world -> camera (OpenCV axes).
    pub rot_cw: Mat3,
    /// Translation of camera-from-world: `x_cam = rot_cw · x_world + t_cw`.
    pub t_cw: Vec3,
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
    pub width: u32,
    pub height: u32,
}

impl Camera {
    /// From a COLMAP image and its camera's pinhole part, resized to `width` x `height` (distortion is ignored: the
    /// images are expected undistorted).
    pub fn from_colmap(
        image: &sparse_model::Image,
        camera: &sparse_model::Camera,
        width: u32,
        height: u32,
    ) -> Self {
        let pin = camera.pinhole().scaled_to(width, height);
        let pose = image.cam_from_world;
        Self {
            rot_cw: pose.rotation_matrix().as_mat3(),
            t_cw: pose.translation.as_vec3(),
            fx: pin.fx as f32,
            fy: pin.fy as f32,
            cx: pin.cx as f32,
            cy: pin.cy as f32,
            width,
            height,
        }
    }

    /// Camera centre in the world: `−Rᵀ t`.
    pub fn centre(&self) -> Vec3 {
        -(self.rot_cw.transpose() * self.t_cw)
    }

    pub fn to_camera(&self, world: Vec3) -> Vec3 {
        self.rot_cw * world + self.t_cw
    }

    /// Pixel coordinates (COLMAP convention) of a camera-frame point in front of the camera.
    pub fn project(&self, p: Vec3) -> (f32, f32) {
        (self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy)
    }
}
