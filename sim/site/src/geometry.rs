//! The site's static geometry for the simulator: the collision mesh for collisions, ray casts and line of sight,
//! the heightfield for O(1) ground height.

use glam::Vec3;

use crate::Obstacles;
use crate::heightfield::Heightfield;
use crate::mesh::SiteMesh;

pub struct SiteGeometry {
    pub mesh: SiteMesh,
    pub heightfield: Heightfield,
}

impl SiteGeometry {
    pub fn new(mesh: SiteMesh, heightfield: Heightfield) -> Self {
        Self { mesh, heightfield }
    }
}

impl Obstacles for SiteGeometry {
    fn collides(&self, centre: Vec3, radius: f32) -> bool {
        self.mesh.collides(centre, radius)
    }

    fn segment_hits(&self, a: Vec3, b: Vec3) -> bool {
        self.mesh.segment_hits(a, b)
    }

    fn sweep_hits(&self, a: Vec3, b: Vec3, radius: f32) -> bool {
        self.mesh.sweep_hits(a, b, radius)
    }

    fn ray_cast(&self, origin: Vec3, dir: Vec3, max_dist: f32) -> Option<f32> {
        self.mesh.ray_cast(origin, dir, max_dist)
    }

    fn ground_z(&self, x: f32, y: f32) -> f32 {
        self.heightfield.ground_z(x as f64, y as f64)
    }

    fn describe(&self) -> String {
        format!(
            "{}, heightfield {}x{} at {} ",
            self.mesh.describe(),
            self.heightfield.nx,
            self.heightfield.ny,
            self.heightfield.cell
        )
        .trim_end()
        .to_string()
    }
}
