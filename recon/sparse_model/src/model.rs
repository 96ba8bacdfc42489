//! A whole sparse model and its on-disk folder (binary or text).
//!
//! COLMAP 4.x also writes `rigs.*` and `frames.*`; they are tolerated and ignored (every image here is its own
//! trivial rig/frame, which is what the reconstruction stage produces).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use glam::DVec3;

use crate::binary;
use crate::camera::Camera;
use crate::error::SparseModelError;
use crate::image::Image;
use crate::point::Point3D;
use crate::text;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelFormat {
    Binary,
    Text,
}

impl ModelFormat {
    fn ext(self) -> &'static str {
        match self {
            Self::Binary => "bin",
            Self::Text => "txt",
        }
    }
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct SparseModel {
    pub cameras: BTreeMap<u32, Camera>,
    pub images: BTreeMap<u32, Image>,
    pub points3d: BTreeMap<u64, Point3D>,
}

fn read_bytes(path: &Path) -> Result<Vec<u8>, SparseModelError> {
    std::fs::read(path).map_err(|e| SparseModelError::io(path, e))
}

fn read_string(path: &Path) -> Result<String, SparseModelError> {
    let bytes = read_bytes(path)?;
    String::from_utf8(bytes).map_err(|e| SparseModelError::Invalid {
        path: path.to_path_buf(),
        message: format!("not UTF-8 text ({e}); is it a binary model named .txt?"),
    })
}

impl SparseModel {
    /// Which format a model folder holds (binary preferred when both are present).
    pub fn detect(dir: &Path) -> Result<ModelFormat, SparseModelError> {
        for f in [ModelFormat::Binary, ModelFormat::Text] {
            if ["cameras", "images", "points3D"]
                .iter()
                .all(|n| dir.join(format!("{n}.{}", f.ext())).is_file())
            {
                return Ok(f);
            }
        }
        Err(SparseModelError::NotFound {
            dir: dir.to_path_buf(),
        })
    }

    /// Read a model folder (e.g. `SITE/sparse/0` or `SITE/sparse_txt`), binary or text.
    pub fn read(dir: &Path) -> Result<Self, SparseModelError> {
        let format = Self::detect(dir)?;
        let p = |n: &str| dir.join(format!("{n}.{}", format.ext()));
        let model = match format {
            ModelFormat::Binary => Self {
                cameras: binary::read_cameras_bin(&p("cameras"), &read_bytes(&p("cameras"))?)?,
                images: binary::read_images_bin(&p("images"), &read_bytes(&p("images"))?)?,
                points3d: binary::read_points3d_bin(&p("points3D"), &read_bytes(&p("points3D"))?)?,
            },
            ModelFormat::Text => Self {
                cameras: text::read_cameras_txt(&p("cameras"), &read_string(&p("cameras"))?)?,
                images: text::read_images_txt(&p("images"), &read_string(&p("images"))?)?,
                points3d: text::read_points3d_txt(&p("points3D"), &read_string(&p("points3D"))?)?,
            },
        };
        model.check(dir, format)?;
        Ok(model)
    }

    fn check(&self, dir: &Path, format: ModelFormat) -> Result<(), SparseModelError> {
        for im in self.images.values() {
            if !self.cameras.contains_key(&im.camera_id) {
                return Err(SparseModelError::UnknownCamera {
                    dir: dir.to_path_buf(),
                    image_id: im.id,
                    name: im.name.clone(),
                    camera_id: im.camera_id,
                    ext: format.ext(),
                });
            }
        }
        Ok(())
    }

    /// Write the model into `dir` (created if needed). Each file goes to a temporary name first and is renamed
    /// into place, so a reader never sees a half-written file.
    pub fn write(&self, dir: &Path, format: ModelFormat) -> Result<(), SparseModelError> {
        std::fs::create_dir_all(dir).map_err(|e| SparseModelError::io(dir, e))?;
        let files: [(&str, Vec<u8>); 3] = match format {
            ModelFormat::Binary => [
                ("cameras", binary::write_cameras_bin(&self.cameras)),
                ("images", binary::write_images_bin(&self.images)),
                ("points3D", binary::write_points3d_bin(&self.points3d)),
            ],
            ModelFormat::Text => [
                (
                    "cameras",
                    text::write_cameras_txt(&self.cameras).into_bytes(),
                ),
                ("images", text::write_images_txt(&self.images).into_bytes()),
                (
                    "points3D",
                    text::write_points3d_txt(&self.points3d).into_bytes(),
                ),
            ],
        };
        for (name, bytes) in files {
            let dst: PathBuf = dir.join(format!("{name}.{}", format.ext()));
            let tmp = dir.join(format!(".tmp-{name}.{}", format.ext()));
            std::fs::write(&tmp, bytes).map_err(|e| SparseModelError::io(&tmp, e))?;
            std::fs::rename(&tmp, &dst).map_err(|e| SparseModelError::io(&dst, e))?;
        }
        Ok(())
    }

    /// Images sorted by name (COLMAP ids are arbitrary; names are what users and splits refer to).
    /// The 3-D points as f32 positions (world frame) and RGB colours in 0..1, in point-id order.
    pub fn point_cloud(&self) -> (Vec<glam::Vec3>, Vec<glam::Vec3>) {
        self.points3d
            .values()
            .map(|p| {
                (
                    p.xyz.as_vec3(),
                    glam::Vec3::from_array(p.rgb.map(|c| c as f32 / 255.0)),
                )
            })
            .unzip()
    }

    pub fn images_by_name(&self) -> Vec<&Image> {
        let mut v: Vec<&Image> = self.images.values().collect();
        v.sort_by(|a, b| a.name.cmp(&b.name));
        v
    }

    pub fn image_by_name(&self, name: &str) -> Option<&Image> {
        self.images.values().find(|i| i.name == name)
    }

    pub fn camera_of(&self, image: &Image) -> &Camera {
        &self.cameras[&image.camera_id]
    }

    /// Mean of the camera centres (world frame).
    pub fn mean_camera_centre(&self) -> DVec3 {
        if self.images.is_empty() {
            return DVec3::ZERO;
        }
        self.images
            .values()
            .map(|i| i.cam_from_world.centre())
            .sum::<DVec3>()
            / self.images.len() as f64
    }

    /// Axis-aligned bounds of the 3-D points, or None without points.
    pub fn point_bounds(&self) -> Option<(DVec3, DVec3)> {
        let mut it = self.points3d.values().map(|p| p.xyz);
        let first = it.next()?;
        Some(it.fold((first, first), |(lo, hi), p| (lo.min(p), hi.max(p))))
    }
}
