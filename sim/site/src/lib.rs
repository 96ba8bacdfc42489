//! The site's geometry for the simulator: collisions, ray casts, line of sight and ground height, in the scene
//! frame (metric ENU: x east, y north, z up, metres).
//!
//! * [`Obstacles`]: what the simulator and the radio model query. Implementations: [`GroundPlane`] (open world),
//!   [`SiteMesh`] (a parry3d triangle mesh from `collision.ply` / `.obj`) and [`SiteGeometry`] (mesh + heightfield).
//! * [`Heightfield`]: the ground model, O(1) `ground_z(x, y)` and `height_above_ground(p)`.
//! * [`SiteManifest`] (`site.toml`) and [`Site`]: one whole site, loaded and validated.
//! * [`ply`]: PLY triangle meshes.
//! * [`floaters`]: the trained splats in free air over the site, which `swarmtwin mesh` leaves out of the splats
//!   the cameras render.
//!
//! The mesh itself is built by `swarmtwin mesh` (depth renders of the splats fused by `sim/site_mesh`, Python).

mod error;
mod floaters;
mod geometry;
mod ground;
pub mod heightfield;
pub mod manifest;
mod mesh;
pub mod ply;
mod site;

pub use floaters::floaters;
pub use geometry::SiteGeometry;
pub use ground::GroundPlane;
pub use heightfield::{Heightfield, HeightfieldError};
pub use manifest::{Bounds, GroundRange, SiteFiles, SiteManifest};
pub use mesh::{RayHit, SiteMesh, SiteMeshError};
pub use site::{SITE_SPLATS, Site, SiteError, TRAINED_SPLATS, file_sha256, splats_file};

use glam::Vec3;

/// Geometry queries on the static scene. All positions in scene ENU metres.
pub trait Obstacles: Send + Sync {
    /// Whether a sphere of `radius` at `centre` touches an obstacle (or is below the ground).
    fn collides(&self, centre: Vec3, radius: f32) -> bool;
    /// Whether the straight segment `a -> b` hits an obstacle (catches fast movers that would tunnel through).
    fn segment_hits(&self, a: Vec3, b: Vec3) -> bool;
    /// Whether a body of `radius` moving straight from `a` to `b` touches an obstacle on the way (a capsule
    /// sweep; catches fast movers that would tunnel through thin walls).
    fn sweep_hits(&self, a: Vec3, b: Vec3, radius: f32) -> bool {
        self.segment_hits(a, b) || self.collides(b, radius)
    }
    /// Distance along the unit direction `dir` from `origin` to the first hit, up to `max_dist`.
    fn ray_cast(&self, origin: Vec3, dir: Vec3, max_dist: f32) -> Option<f32>;
    /// Height of the ground (the top surface: terrain, roofs, canopy) below `(x, y)`.
    fn ground_z(&self, x: f32, y: f32) -> f32;
    /// Height of `p` above [`Obstacles::ground_z`].
    fn height_above_ground(&self, p: Vec3) -> f32 {
        p.z - self.ground_z(p.x, p.y)
    }
    /// True when nothing blocks the straight line between `a` and `b`.
    fn line_of_sight(&self, a: Vec3, b: Vec3) -> bool {
        !self.segment_hits(a, b)
    }
    /// A short name for reports ("ground_plane", "mesh:collision.obj").
    fn describe(&self) -> String;
}
