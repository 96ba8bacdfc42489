//! The open world: a flat ground at a fixed height.

use glam::Vec3;

use crate::Obstacles;

#[derive(Debug, Clone, Copy)]
pub struct GroundPlane {
    /// Ground height (m, ENU z).
    pub z: f32,
}

impl Default for GroundPlane {
    fn default() -> Self {
        Self { z: 0.0 }
    }
}

impl Obstacles for GroundPlane {
    fn collides(&self, centre: Vec3, radius: f32) -> bool {
        centre.z - radius < self.z
    }

    fn segment_hits(&self, a: Vec3, b: Vec3) -> bool {
        a.z < self.z || b.z < self.z
    }

    fn ray_cast(&self, origin: Vec3, dir: Vec3, max_dist: f32) -> Option<f32> {
        if dir.z >= 0.0 {
            return (origin.z <= self.z).then_some(0.0);
        }
        let t = (self.z - origin.z) / dir.z;
        (t >= 0.0 && t <= max_dist).then_some(t.max(0.0))
    }

    fn ground_z(&self, _x: f32, _y: f32) -> f32 {
        self.z
    }

    fn describe(&self) -> String {
        format!("ground_plane(z={})", self.z)
    }
}
