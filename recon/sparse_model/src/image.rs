//! Registered images: name, camera, camera-from-world pose, 2-D observations.

use glam::{DMat3, DQuat, DVec2, DVec3};
use serde::{Deserialize, Serialize};

/// COLMAP's camera-from-world rigid transform: `x_cam = rotation * x_world + translation`.
/// Camera axes are OpenCV's: x right, y down, z forward (viewing direction).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CamFromWorld {
    /// Unit quaternion (COLMAP stores it as qw, qx, qy, qz).
    pub rotation: DQuat,
    pub translation: DVec3,
}

impl CamFromWorld {
    pub fn new(rotation: DQuat, translation: DVec3) -> Self {
        Self {
            rotation,
            translation,
        }
    }

    pub fn transform_point(&self, world: DVec3) -> DVec3 {
        self.rotation * world + self.translation
    }

    /// The camera centre in world coordinates: `-Rᵀ t`.
    pub fn centre(&self) -> DVec3 {
        -(self.rotation.inverse() * self.translation)
    }

    pub fn rotation_matrix(&self) -> DMat3 {
        DMat3::from_quat(self.rotation)
    }

    /// World-frame direction of the camera's viewing axis (+z of the camera).
    pub fn forward(&self) -> DVec3 {
        self.rotation.inverse() * DVec3::Z
    }

    /// World-frame "up" of the image (−y of the camera).
    pub fn up(&self) -> DVec3 {
        self.rotation.inverse() * -DVec3::Y
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Point2D {
    /// Pixel coordinates (COLMAP convention).
    pub xy: DVec2,
    /// The 3-D point it observes, if triangulated.
    pub point3d_id: Option<u64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Image {
    pub id: u32,
    pub camera_id: u32,
    pub name: String,
    pub cam_from_world: CamFromWorld,
    pub points2d: Vec<Point2D>,
}
