//! Where `simGetImages` gets its pixels: an [`ImageSource`] renders one camera of the world (the site's splats, the
//! vehicles and disturbances as meshes). The server calls it on a blocking thread.

use glam::{DQuat, DVec3};

/// One camera to render: pose in the scene (ENU; COLMAP-style camera-from-world is built from it by the source),
/// intrinsics from its capture settings.
#[derive(Debug, Clone)]
pub struct CameraShot {
    /// Camera centre, scene ENU.
    pub position: DVec3,
    /// Camera body attitude FLU -> ENU (x forward, y left, z up).
    pub attitude: DQuat,
    pub width: u32,
    pub height: u32,
    pub fov_deg: f64,
    /// Other bodies to draw (ENU centre, radius, segmentation id >= 1).
    pub bodies: Vec<(DVec3, f64, u8)>,
}

/// What one render gives back: RGB (row-major, top row first), camera-z depth (m, 0 = nothing) and the
/// segmentation id of each pixel (0 = the site, else the body's id).
pub struct Shot {
    pub rgb: Vec<[u8; 3]>,
    pub depth_planar: Vec<f32>,
    pub segmentation: Vec<u8>,
}

pub trait ImageSource: Send + Sync {
    fn render(&self, shot: &CameraShot) -> Result<Shot, String>;
}
