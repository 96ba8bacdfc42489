//! COLMAP's binary model format (`cameras.bin`, `images.bin`, `points3D.bin`), little endian.
//!
//! Readers take the whole file as bytes and never trust a count: every length is checked against the bytes left
//! before anything is allocated, so a truncated or corrupt file gives [`SparseModelError::Truncated`], not a panic.

use std::collections::BTreeMap;
use std::path::Path;

use glam::{DQuat, DVec2, DVec3};

use crate::camera::{Camera, CameraModel};
use crate::error::SparseModelError;
use crate::image::{CamFromWorld, Image, Point2D};
use crate::point::{Point3D, TrackElement};

/// COLMAP's invalid point id (`kInvalidPoint3DId`, u64::MAX, written as -1 by older versions).
const INVALID_POINT3D: u64 = u64::MAX;

struct Reader<'a> {
    path: &'a Path,
    data: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn new(path: &'a Path, data: &'a [u8]) -> Self {
        Self { path, data, pos: 0 }
    }

    fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], SparseModelError> {
        if self.data.len() - self.pos < n {
            return Err(self.truncated(what, n));
        }
        let s = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn truncated(&self, what: &'static str, needed: usize) -> SparseModelError {
        SparseModelError::Truncated {
            path: self.path.to_path_buf(),
            what,
            offset: self.pos,
            needed,
            len: self.data.len(),
        }
    }

    fn u8(&mut self, what: &'static str) -> Result<u8, SparseModelError> {
        Ok(self.take(1, what)?[0])
    }
    fn u32(&mut self, what: &'static str) -> Result<u32, SparseModelError> {
        Ok(u32::from_le_bytes(
            self.take(4, what)?.try_into().expect("4 bytes"),
        ))
    }
    fn i32(&mut self, what: &'static str) -> Result<i32, SparseModelError> {
        Ok(i32::from_le_bytes(
            self.take(4, what)?.try_into().expect("4 bytes"),
        ))
    }
    fn u64(&mut self, what: &'static str) -> Result<u64, SparseModelError> {
        Ok(u64::from_le_bytes(
            self.take(8, what)?.try_into().expect("8 bytes"),
        ))
    }
    fn f64(&mut self, what: &'static str) -> Result<f64, SparseModelError> {
        Ok(f64::from_le_bytes(
            self.take(8, what)?.try_into().expect("8 bytes"),
        ))
    }

    /// A count of items of at least `item_size` bytes each, checked against the bytes left.
    fn count(&mut self, item_size: usize, what: &'static str) -> Result<usize, SparseModelError> {
        let n = self.u64(what)?;
        let left = (self.data.len() - self.pos) as u64;
        if item_size > 0 && n > left / item_size as u64 {
            return Err(self.truncated(what, (n as usize).saturating_mul(item_size)));
        }
        Ok(n as usize)
    }

    fn finite(&self, v: f64, what: &str) -> Result<f64, SparseModelError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(SparseModelError::Invalid {
                path: self.path.to_path_buf(),
                message: format!("{what} is {v} at offset {}; the model is corrupt", self.pos),
            })
        }
    }

    fn done(&self) -> Result<(), SparseModelError> {
        if self.pos != self.data.len() {
            return Err(SparseModelError::Invalid {
                path: self.path.to_path_buf(),
                message: format!(
                    "{} unexpected trailing bytes after offset {}; the file is not a COLMAP model",
                    self.data.len() - self.pos,
                    self.pos
                ),
            });
        }
        Ok(())
    }
}

pub fn read_cameras_bin(
    path: &Path,
    data: &[u8],
) -> Result<BTreeMap<u32, Camera>, SparseModelError> {
    let mut r = Reader::new(path, data);
    let n = r.count(24, "camera count")?;
    let mut out = BTreeMap::new();
    for _ in 0..n {
        let id = r.u32("camera id")?;
        let model_id = r.i32("camera model id")?;
        let model =
            CameraModel::from_id(model_id as i64).ok_or(SparseModelError::UnknownCameraModel {
                path: path.to_path_buf(),
                camera_id: id,
                model_id: model_id as i64,
            })?;
        let width = r.u64("camera width")?;
        let height = r.u64("camera height")?;
        let mut params = Vec::with_capacity(model.num_params());
        for _ in 0..model.num_params() {
            let v = r.f64("camera parameter")?;
            params.push(r.finite(v, "a camera parameter")?);
        }
        out.insert(
            id,
            Camera {
                id,
                model,
                width,
                height,
                params,
            },
        );
    }
    r.done()?;
    Ok(out)
}

pub fn read_images_bin(path: &Path, data: &[u8]) -> Result<BTreeMap<u32, Image>, SparseModelError> {
    let mut r = Reader::new(path, data);
    let n = r.count(64, "image count")?;
    let mut out = BTreeMap::new();
    for _ in 0..n {
        let id = r.u32("image id")?;
        let mut q = [0.0; 4];
        for v in &mut q {
            *v = r.f64("image rotation")?;
            r.finite(*v, "an image rotation")?;
        }
        let mut t = [0.0; 3];
        for v in &mut t {
            *v = r.f64("image translation")?;
            r.finite(*v, "an image translation")?;
        }
        let camera_id = r.u32("image camera id")?;
        let rest = &r.data[r.pos..];
        let len = rest
            .iter()
            .position(|&b| b == 0)
            .ok_or_else(|| r.truncated("image name (no terminating NUL)", rest.len() + 1))?;
        let name = String::from_utf8_lossy(&rest[..len]).into_owned();
        r.pos += len + 1;
        let np = r.count(24, "image point2D count")?;
        let mut points2d = Vec::with_capacity(np);
        for _ in 0..np {
            let x = r.f64("point2D x")?;
            let y = r.f64("point2D y")?;
            let pid = r.u64("point2D point3D id")?;
            points2d.push(Point2D {
                xy: DVec2::new(x, y),
                point3d_id: (pid != INVALID_POINT3D).then_some(pid),
            });
        }
        let rotation = quat(q, path)?;
        out.insert(
            id,
            Image {
                id,
                camera_id,
                name,
                cam_from_world: CamFromWorld::new(rotation, DVec3::from_array(t)),
                points2d,
            },
        );
    }
    r.done()?;
    Ok(out)
}

/// COLMAP (qw, qx, qy, qz) -> glam, normalised; a zero quaternion is an error.
pub(crate) fn quat(q: [f64; 4], path: &Path) -> Result<DQuat, SparseModelError> {
    let dq = DQuat::from_xyzw(q[1], q[2], q[3], q[0]);
    let len = dq.length();
    if !(len.is_finite() && len > 1e-12) {
        return Err(SparseModelError::Invalid {
            path: path.to_path_buf(),
            message: format!("image rotation quaternion {q:?} has zero length"),
        });
    }
    // Keep stored values bit-exact when they are already unit length (exact round trips).
    Ok(if (len - 1.0).abs() > 1e-10 {
        dq / len
    } else {
        dq
    })
}

pub fn read_points3d_bin(
    path: &Path,
    data: &[u8],
) -> Result<BTreeMap<u64, Point3D>, SparseModelError> {
    let mut r = Reader::new(path, data);
    let n = r.count(43, "point3D count")?;
    let mut out = BTreeMap::new();
    for _ in 0..n {
        let id = r.u64("point3D id")?;
        let mut xyz = [0.0; 3];
        for v in &mut xyz {
            *v = r.f64("point3D position")?;
            r.finite(*v, "a point3D position")?;
        }
        let rgb = [
            r.u8("point3D colour")?,
            r.u8("point3D colour")?,
            r.u8("point3D colour")?,
        ];
        let error = r.f64("point3D error")?;
        let nt = r.count(8, "point3D track length")?;
        let mut track = Vec::with_capacity(nt);
        for _ in 0..nt {
            track.push(TrackElement {
                image_id: r.u32("track image id")?,
                point2d_idx: r.u32("track point2D index")?,
            });
        }
        out.insert(
            id,
            Point3D {
                id,
                xyz: DVec3::from_array(xyz),
                rgb,
                error,
                track,
            },
        );
    }
    r.done()?;
    Ok(out)
}

pub(crate) fn write_cameras_bin(cams: &BTreeMap<u32, Camera>) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend((cams.len() as u64).to_le_bytes());
    for c in cams.values() {
        b.extend(c.id.to_le_bytes());
        b.extend(c.model.id().to_le_bytes());
        b.extend(c.width.to_le_bytes());
        b.extend(c.height.to_le_bytes());
        for p in &c.params {
            b.extend(p.to_le_bytes());
        }
    }
    b
}

pub(crate) fn write_images_bin(images: &BTreeMap<u32, Image>) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend((images.len() as u64).to_le_bytes());
    for im in images.values() {
        b.extend(im.id.to_le_bytes());
        let q = im.cam_from_world.rotation;
        for v in [q.w, q.x, q.y, q.z] {
            b.extend(v.to_le_bytes());
        }
        for v in im.cam_from_world.translation.to_array() {
            b.extend(v.to_le_bytes());
        }
        b.extend(im.camera_id.to_le_bytes());
        b.extend(im.name.as_bytes());
        b.push(0);
        b.extend((im.points2d.len() as u64).to_le_bytes());
        for p in &im.points2d {
            b.extend(p.xy.x.to_le_bytes());
            b.extend(p.xy.y.to_le_bytes());
            b.extend(p.point3d_id.unwrap_or(INVALID_POINT3D).to_le_bytes());
        }
    }
    b
}

pub(crate) fn write_points3d_bin(points: &BTreeMap<u64, Point3D>) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend((points.len() as u64).to_le_bytes());
    for p in points.values() {
        b.extend(p.id.to_le_bytes());
        for v in p.xyz.to_array() {
            b.extend(v.to_le_bytes());
        }
        b.extend(p.rgb);
        b.extend(p.error.to_le_bytes());
        b.extend((p.track.len() as u64).to_le_bytes());
        for t in &p.track {
            b.extend(t.image_id.to_le_bytes());
            b.extend(t.point2d_idx.to_le_bytes());
        }
    }
    b
}
