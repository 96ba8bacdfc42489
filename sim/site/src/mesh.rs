//! A triangle mesh of the site (ground, buildings, obstacles) with parry3d queries on its BVH: first hit with the
//! surface normal, sphere and capsule intersection (UAV bodies), segment line of sight, batched rays (rayon).

use std::path::{Path, PathBuf};

use glam::Vec3;
use parry3d::math::Pose;
use parry3d::query::{PointQuery, Ray, RayCast};
use parry3d::shape::{Capsule, TriMesh};
use rayon::prelude::*;

use crate::Obstacles;
pub use crate::error::SiteMeshError;

/// The first surface a ray meets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayHit {
    /// Distance along the (unit) ray direction, scene units.
    pub distance: f32,
    /// Unit surface normal at the hit, facing the ray's origin.
    pub normal: Vec3,
}

pub struct SiteMesh {
    mesh: TriMesh,
    name: String,
}

impl SiteMesh {
    pub fn from_triangles(
        vertices: Vec<Vec3>,
        indices: Vec<[u32; 3]>,
        name: &str,
    ) -> Result<Self, SiteMeshError> {
        let path = PathBuf::from(name);
        if indices.is_empty() {
            return Err(SiteMeshError::Empty { path });
        }
        let mesh = TriMesh::new(vertices, indices).map_err(|e| SiteMeshError::Invalid {
            path,
            message: format!("{e:?}"),
        })?;
        Ok(Self {
            mesh,
            name: name.to_string(),
        })
    }

    /// Load a `.ply` (the mesh stage's `collision.ply`) or a Wavefront `.obj`.
    pub fn load(path: &Path) -> Result<Self, SiteMeshError> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("ply") => Self::load_ply(path),
            Some("obj") => Self::load_obj(path),
            _ => Err(SiteMeshError::Format {
                path: path.to_path_buf(),
            }),
        }
    }

    /// Load a PLY mesh (ascii or binary; see [`crate::ply`]).
    pub fn load_ply(path: &Path) -> Result<Self, SiteMeshError> {
        let (vertices, indices) = crate::ply::read_ply_mesh(path)?;
        Self::from_triangles(vertices, indices, &file_name(path)).map_err(|e| e.at(path))
    }

    /// Load a Wavefront OBJ (vertices and faces; faces with more than 3 corners are fanned into triangles).
    pub fn load_obj(path: &Path) -> Result<Self, SiteMeshError> {
        let text = std::fs::read_to_string(path).map_err(|source| SiteMeshError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let err = |line: usize, message: String| SiteMeshError::Parse {
            path: path.to_path_buf(),
            line,
            message,
        };
        let mut vertices = Vec::new();
        let mut indices = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let mut it = line.split_whitespace();
            match it.next() {
                Some("v") => {
                    let c: Vec<f32> = it
                        .take(3)
                        .map(|s| {
                            s.parse::<f32>()
                                .map_err(|_| err(i + 1, format!("vertex coordinate {s:?}")))
                        })
                        .collect::<Result<_, _>>()?;
                    if c.len() != 3 || c.iter().any(|v| !v.is_finite()) {
                        return Err(err(i + 1, "a vertex needs 3 finite coordinates".into()));
                    }
                    vertices.push(Vec3::new(c[0], c[1], c[2]));
                }
                Some("f") => {
                    let idx: Vec<u32> = it
                        .map(|s| {
                            let first = s.split('/').next().unwrap_or("");
                            let k: i64 = first
                                .parse()
                                .map_err(|_| err(i + 1, format!("face index {s:?}")))?;
                            let n = vertices.len() as i64;
                            let k = if k < 0 { n + k } else { k - 1 };
                            if k < 0 || k >= n {
                                return Err(err(
                                    i + 1,
                                    format!("face index {s} refers to no vertex"),
                                ));
                            }
                            Ok(k as u32)
                        })
                        .collect::<Result<_, _>>()?;
                    if idx.len() < 3 {
                        return Err(err(i + 1, "a face needs at least 3 corners".into()));
                    }
                    for k in 1..idx.len() - 1 {
                        indices.push([idx[0], idx[k], idx[k + 1]]);
                    }
                }
                _ => {}
            }
        }
        Self::from_triangles(vertices, indices, &file_name(path)).map_err(|e| e.at(path))
    }

    /// Vertices (scene frame) and triangles, e.g. to draw the mesh.
    pub fn triangles(&self) -> (Vec<glam::Vec3>, Vec<[u32; 3]>) {
        (self.mesh.vertices().to_vec(), self.mesh.indices().to_vec())
    }

    pub fn num_triangles(&self) -> usize {
        self.mesh.indices().len()
    }

    /// Axis-aligned bounds (min, max) of the mesh, scene frame.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let aabb = self.mesh.local_aabb();
        (aabb.mins, aabb.maxs)
    }

    /// The first surface along the ray from `origin` in direction `dir` (any length) within `max_dist`.
    pub fn first_hit(&self, origin: Vec3, dir: Vec3, max_dist: f32) -> Option<RayHit> {
        let d = dir.normalize_or_zero();
        if d == Vec3::ZERO {
            return None;
        }
        self.mesh
            .cast_local_ray_and_get_normal(&Ray::new(origin, d), max_dist, false)
            .map(|h| {
                let n = h.normal.normalize_or_zero();
                RayHit {
                    distance: h.time_of_impact,
                    normal: if n.dot(d) > 0.0 { -n } else { n },
                }
            })
    }

    /// Many rays at once, in parallel (range sensors): `(origin, direction)` pairs, results in the same order.
    pub fn first_hits(&self, rays: &[(Vec3, Vec3)], max_dist: f32) -> Vec<Option<RayHit>> {
        rays.par_iter()
            .with_min_len(256)
            .map(|&(o, d)| self.first_hit(o, d, max_dist))
            .collect()
    }

    /// Range-sensor rays: the distance to the first surface along each `(origin, direction)` (unit directions),
    /// in parallel, in order; None where nothing is hit within `max_dist`. (Tracing them sorted by origin cell and
    /// direction octant for cache coherence was measured slower: 3.4 M against 4.6 M rays/s on the demo mesh.)
    pub fn hit_distances(&self, rays: &[(Vec3, Vec3)], max_dist: f32) -> Vec<Option<f32>> {
        rays.par_chunks(4096)
            .flat_map_iter(|chunk| {
                chunk
                    .iter()
                    .map(|&(o, d)| self.mesh.cast_local_ray(&Ray::new(o, d), max_dist, false))
            })
            .collect()
    }

    /// Whether a capsule of `radius` around the segment `a -> b` (a UAV body swept over one step) touches the mesh.
    pub fn capsule_intersects(&self, a: Vec3, b: Vec3, radius: f32) -> bool {
        let capsule = Capsule::new(a, b, radius);
        parry3d::query::intersection_test(&Pose::IDENTITY, &self.mesh, &Pose::IDENTITY, &capsule)
            .map(|r| r.intersecting)
            .unwrap_or_else(|_| self.segment_hits(a, b) || self.collides(b, radius))
    }

    /// Distance from `p` to the surface.
    pub fn distance(&self, p: Vec3) -> f32 {
        self.mesh.distance_to_local_point(p, false)
    }
}

fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

impl Obstacles for SiteMesh {
    fn collides(&self, centre: Vec3, radius: f32) -> bool {
        self.mesh.distance_to_local_point(centre, false) < radius
    }

    fn segment_hits(&self, a: Vec3, b: Vec3) -> bool {
        let d = b - a;
        let len = d.length();
        if len < 1e-6 {
            return false;
        }
        self.mesh.intersects_local_ray(&Ray::new(a, d / len), len)
    }

    fn ray_cast(&self, origin: Vec3, dir: Vec3, max_dist: f32) -> Option<f32> {
        self.mesh
            .cast_local_ray(&Ray::new(origin, dir.normalize()), max_dist, false)
    }

    fn sweep_hits(&self, a: Vec3, b: Vec3, radius: f32) -> bool {
        self.capsule_intersects(a, b, radius)
    }

    /// The highest surface below `(x, y)` by a vertical ray cast (O(log n); [`crate::SiteGeometry`] uses the O(1)
    /// heightfield instead); the mesh's lowest point where nothing is below.
    fn ground_z(&self, x: f32, y: f32) -> f32 {
        let (lo, hi) = self.bounds();
        let top = hi.z + 1.0;
        self.first_hit(Vec3::new(x, y, top), -Vec3::Z, top - lo.z + 1.0)
            .map_or(lo.z, |h| top - h.distance)
    }

    fn describe(&self) -> String {
        format!("mesh:{} ({} triangles)", self.name, self.num_triangles())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube_obj(dir: &Path) -> PathBuf {
        // A 2 m cube on the ground at x in [4, 6], y in [-1, 1], z in [0, 2], plus a ground quad.
        let p = dir.join("site.obj");
        let text = "v 4 -1 0\nv 6 -1 0\nv 6 1 0\nv 4 1 0\nv 4 -1 2\nv 6 -1 2\nv 6 1 2\nv 4 1 2\n\
                    f 1 2 3 4\nf 5 8 7 6\nf 1 5 6 2\nf 2 6 7 3\nf 3 7 8 4\nf 4 8 5 1\n\
                    v -50 -50 0\nv 50 -50 0\nv 50 50 0\nv -50 50 0\nf -4 -3 -2 -1\n";
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn mesh_queries() {
        let d = tempfile::tempdir().unwrap();
        let m = SiteMesh::load_obj(&cube_obj(d.path())).unwrap();
        assert_eq!(m.num_triangles(), 14);
        // Line of sight blocked by the cube, free above it.
        assert!(!m.line_of_sight(Vec3::new(0.0, 0.0, 1.0), Vec3::new(10.0, 0.0, 1.0)));
        assert!(m.line_of_sight(Vec3::new(0.0, 0.0, 3.0), Vec3::new(10.0, 0.0, 3.0)));
        let t = m
            .ray_cast(Vec3::new(0.0, 0.0, 1.0), Vec3::X, 100.0)
            .unwrap();
        assert!((t - 4.0).abs() < 1e-4, "{t}");
        // Ground below.
        let t = m
            .ray_cast(Vec3::new(20.0, 0.0, 7.0), -Vec3::Z, 100.0)
            .unwrap();
        assert!((t - 7.0).abs() < 1e-4);
        assert!(m.collides(Vec3::new(3.9, 0.0, 1.0), 0.15));
        assert!(!m.collides(Vec3::new(3.0, 0.0, 1.0), 0.15));
        assert!(m.describe().contains("site.obj"));
    }

    #[test]
    fn bad_obj_names_file_and_line() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("bad.obj");
        std::fs::write(&p, "v 0 0 0\nv 1 0 0\nf 1 2 7\n").unwrap();
        let e = SiteMesh::load_obj(&p).err().unwrap().to_string();
        assert!(
            e.contains("bad.obj:3") && e.contains("refers to no vertex"),
            "{e}"
        );
        std::fs::write(&p, "# nothing\n").unwrap();
        let e = SiteMesh::load_obj(&p).err().unwrap().to_string();
        assert!(e.contains("no triangles"), "{e}");
    }

    #[test]
    fn ground_plane() {
        let g = crate::GroundPlane::default();
        assert!(g.collides(Vec3::new(0.0, 0.0, 0.1), 0.15));
        assert!(!g.collides(Vec3::new(0.0, 0.0, 1.0), 0.15));
        assert_eq!(
            g.ray_cast(Vec3::new(0.0, 0.0, 5.0), -Vec3::Z, 10.0),
            Some(5.0)
        );
        assert!(g.line_of_sight(Vec3::new(0.0, 0.0, 5.0), Vec3::new(100.0, 0.0, 5.0)));
    }
}
