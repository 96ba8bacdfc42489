//! The site's obstacles for the simulator: collisions, segment sweeps, ray casts and line of sight, in the scene
//! frame (metric ENU: x east, y north, z up, metres).
//!
//! [`Obstacles`] is what the simulator and the radio model query. Two implementations: [`GroundPlane`] (open world,
//! ground at z = 0) and [`SiteMesh`] (a parry3d triangle mesh of ground, buildings and obstacles, loaded from an OBJ
//! file; building that mesh from the reconstructed splats is a later stage and writes `SITE_DIR/collision.obj`).

mod ground;
mod mesh;

pub use ground::GroundPlane;
pub use mesh::{SiteMesh, SiteMeshError};

use glam::Vec3;

/// Geometry queries on the static scene. All positions in scene ENU metres.
pub trait Obstacles: Send + Sync {
    /// Whether a sphere of `radius` at `centre` touches an obstacle (or is below the ground).
    fn collides(&self, centre: Vec3, radius: f32) -> bool;
    /// Whether the straight segment `a -> b` hits an obstacle (catches fast movers that would tunnel through).
    fn segment_hits(&self, a: Vec3, b: Vec3) -> bool;
    /// Distance along the unit direction `dir` from `origin` to the first hit, up to `max_dist`.
    fn ray_cast(&self, origin: Vec3, dir: Vec3, max_dist: f32) -> Option<f32>;
    /// True when nothing blocks the straight line between `a` and `b`.
    fn line_of_sight(&self, a: Vec3, b: Vec3) -> bool {
        !self.segment_hits(a, b)
    }
    /// A short name for reports ("ground_plane", "mesh:collision.obj").
    fn describe(&self) -> String;
}
