//! A triangle mesh of the site (ground, buildings, obstacles) with parry3d queries.

use std::path::{Path, PathBuf};

use glam::Vec3;
use parry3d::query::{PointQuery, Ray, RayCast};
use parry3d::shape::TriMesh;

use crate::Obstacles;

#[derive(Debug, thiserror::Error)]
pub enum SiteMeshError {
    #[error("cannot read site mesh {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(
        "{path}:{line}: {message}; the mesh must be a Wavefront OBJ with `v x y z` and `f a b c ...` lines"
    )]
    Parse {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error(
        "{path}: the mesh has no triangles; regenerate it (`swarmtwin mesh SITE_DIR`) or drop --site"
    )]
    Empty { path: PathBuf },
    #[error("{path}: invalid triangle mesh ({message})")]
    Invalid { path: PathBuf, message: String },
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
        let name = path
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        Self::from_triangles(vertices, indices, &name).map_err(|e| match e {
            SiteMeshError::Empty { .. } => SiteMeshError::Empty {
                path: path.to_path_buf(),
            },
            SiteMeshError::Invalid { message, .. } => SiteMeshError::Invalid {
                path: path.to_path_buf(),
                message,
            },
            other => other,
        })
    }

    /// Vertices (scene frame) and triangles, e.g. to draw the mesh.
    pub fn triangles(&self) -> (Vec<glam::Vec3>, Vec<[u32; 3]>) {
        (self.mesh.vertices().to_vec(), self.mesh.indices().to_vec())
    }

    pub fn num_triangles(&self) -> usize {
        self.mesh.indices().len()
    }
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
