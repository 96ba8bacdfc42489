//! COLMAP's text model format (`cameras.txt`, `images.txt`, `points3D.txt`). Lines starting with `#` are comments.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;
use std::str::FromStr;

use glam::{DVec2, DVec3};

use crate::binary::quat;
use crate::camera::{Camera, CameraModel};
use crate::error::SparseModelError;
use crate::image::{CamFromWorld, Image, Point2D};
use crate::point::{Point3D, TrackElement};

fn malformed(path: &Path, line: usize, message: impl Into<String>) -> SparseModelError {
    SparseModelError::Malformed {
        path: path.to_path_buf(),
        line,
        message: message.into(),
    }
}

struct Fields<'a> {
    path: &'a Path,
    line: usize,
    it: std::str::SplitWhitespace<'a>,
}

impl<'a> Fields<'a> {
    fn new(path: &'a Path, line: usize, s: &'a str) -> Self {
        Self {
            path,
            line,
            it: s.split_whitespace(),
        }
    }
    fn next_str(&mut self, what: &str) -> Result<&'a str, SparseModelError> {
        self.it
            .next()
            .ok_or_else(|| malformed(self.path, self.line, format!("missing {what}")))
    }
    fn next<T: FromStr>(&mut self, what: &str) -> Result<T, SparseModelError> {
        let s = self.next_str(what)?;
        s.parse().map_err(|_| {
            malformed(
                self.path,
                self.line,
                format!("{what} {s:?} is not a valid number"),
            )
        })
    }
    fn finite(&mut self, what: &str) -> Result<f64, SparseModelError> {
        let v: f64 = self.next(what)?;
        if !v.is_finite() {
            return Err(malformed(self.path, self.line, format!("{what} is {v}")));
        }
        Ok(v)
    }
    fn rest(self) -> Vec<&'a str> {
        self.it.collect()
    }
}

fn content_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end()))
        .filter(|(_, l)| !l.trim_start().starts_with('#'))
}

pub fn read_cameras_txt(
    path: &Path,
    text: &str,
) -> Result<BTreeMap<u32, Camera>, SparseModelError> {
    let mut out = BTreeMap::new();
    for (ln, line) in content_lines(text).filter(|(_, l)| !l.trim().is_empty()) {
        let mut f = Fields::new(path, ln, line);
        let id: u32 = f.next("camera id")?;
        let name = f.next_str("camera model")?;
        let model = CameraModel::from_name(name)
            .ok_or_else(|| malformed(path, ln, format!("unknown camera model {name:?}")))?;
        let width = f.next("width")?;
        let height = f.next("height")?;
        let params = (0..model.num_params())
            .map(|_| f.finite("camera parameter"))
            .collect::<Result<Vec<_>, _>>()?;
        if !f.rest().is_empty() {
            return Err(malformed(
                path,
                ln,
                format!(
                    "{} takes {} parameters, the line has more",
                    model.name(),
                    model.num_params()
                ),
            ));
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
    Ok(out)
}

pub fn read_images_txt(path: &Path, text: &str) -> Result<BTreeMap<u32, Image>, SparseModelError> {
    let mut out = BTreeMap::new();
    let mut lines = content_lines(text).peekable();
    while let Some((ln, line)) = lines.next() {
        if line.trim().is_empty() {
            continue;
        }
        let mut f = Fields::new(path, ln, line);
        let id: u32 = f.next("image id")?;
        let mut q = [0.0; 4];
        for v in &mut q {
            *v = f.finite("rotation")?;
        }
        let mut t = [0.0; 3];
        for v in &mut t {
            *v = f.finite("translation")?;
        }
        let camera_id = f.next("camera id")?;
        let name = f.rest().join(" ");
        if name.is_empty() {
            return Err(malformed(path, ln, "missing image name"));
        }
        let (pln, pline) = lines.next().unwrap_or((ln + 1, ""));
        let vals: Vec<&str> = pline.split_whitespace().collect();
        if !vals.len().is_multiple_of(3) {
            return Err(malformed(
                path,
                pln,
                "POINTS2D line must hold triples X Y POINT3D_ID",
            ));
        }
        let mut points2d = Vec::with_capacity(vals.len() / 3);
        for c in vals.chunks(3) {
            let num = |s: &str| {
                s.parse::<f64>()
                    .map_err(|_| malformed(path, pln, format!("{s:?} is not a number")))
            };
            let pid: i64 = c[2].parse().map_err(|_| {
                malformed(
                    path,
                    pln,
                    format!("point3D id {:?} is not an integer", c[2]),
                )
            })?;
            points2d.push(Point2D {
                xy: DVec2::new(num(c[0])?, num(c[1])?),
                point3d_id: (pid >= 0).then_some(pid as u64),
            });
        }
        out.insert(
            id,
            Image {
                id,
                camera_id,
                name,
                cam_from_world: CamFromWorld::new(quat(q, path)?, DVec3::from_array(t)),
                points2d,
            },
        );
    }
    Ok(out)
}

pub fn read_points3d_txt(
    path: &Path,
    text: &str,
) -> Result<BTreeMap<u64, Point3D>, SparseModelError> {
    let mut out = BTreeMap::new();
    for (ln, line) in content_lines(text).filter(|(_, l)| !l.trim().is_empty()) {
        let mut f = Fields::new(path, ln, line);
        let id: u64 = f.next("point3D id")?;
        let xyz = DVec3::new(f.finite("x")?, f.finite("y")?, f.finite("z")?);
        let rgb = [f.next("red")?, f.next("green")?, f.next("blue")?];
        let error = f.next("error")?;
        let rest = f.rest();
        if !rest.len().is_multiple_of(2) {
            return Err(malformed(
                path,
                ln,
                "TRACK must hold pairs IMAGE_ID POINT2D_IDX",
            ));
        }
        let track = rest
            .chunks(2)
            .map(|c| {
                Ok(TrackElement {
                    image_id: c[0]
                        .parse()
                        .map_err(|_| malformed(path, ln, format!("track image id {:?}", c[0])))?,
                    point2d_idx: c[1].parse().map_err(|_| {
                        malformed(path, ln, format!("track point2D index {:?}", c[1]))
                    })?,
                })
            })
            .collect::<Result<Vec<_>, SparseModelError>>()?;
        out.insert(
            id,
            Point3D {
                id,
                xyz,
                rgb,
                error,
                track,
            },
        );
    }
    Ok(out)
}

pub(crate) fn write_cameras_txt(cams: &BTreeMap<u32, Camera>) -> String {
    let mut s = String::from(
        "# Camera list with one line of data per camera:\n#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n",
    );
    let _ = writeln!(s, "# Number of cameras: {}", cams.len());
    for c in cams.values() {
        let _ = write!(s, "{} {} {} {}", c.id, c.model.name(), c.width, c.height);
        for p in &c.params {
            let _ = write!(s, " {p:?}");
        }
        s.push('\n');
    }
    s
}

pub(crate) fn write_images_txt(images: &BTreeMap<u32, Image>) -> String {
    let mut s = String::from(
        "# Image list with two lines of data per image:\n#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n#   POINTS2D[] as (X, Y, POINT3D_ID)\n",
    );
    let _ = writeln!(s, "# Number of images: {}", images.len());
    for im in images.values() {
        let q = im.cam_from_world.rotation;
        let t = im.cam_from_world.translation;
        let _ = writeln!(
            s,
            "{} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {} {}",
            im.id, q.w, q.x, q.y, q.z, t.x, t.y, t.z, im.camera_id, im.name
        );
        let pts: Vec<String> = im
            .points2d
            .iter()
            .map(|p| {
                let id = p.point3d_id.map_or(-1, |v| v as i64);
                format!("{:?} {:?} {id}", p.xy.x, p.xy.y)
            })
            .collect();
        s.push_str(&pts.join(" "));
        s.push('\n');
    }
    s
}

pub(crate) fn write_points3d_txt(points: &BTreeMap<u64, Point3D>) -> String {
    let mut s = String::from(
        "# 3D point list with one line of data per point:\n#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n",
    );
    let _ = writeln!(s, "# Number of points: {}", points.len());
    for p in points.values() {
        let _ = write!(
            s,
            "{} {:?} {:?} {:?} {} {} {} {:?}",
            p.id, p.xyz.x, p.xyz.y, p.xyz.z, p.rgb[0], p.rgb[1], p.rgb[2], p.error
        );
        for t in &p.track {
            let _ = write!(s, " {} {}", t.image_id, t.point2d_idx);
        }
        s.push('\n');
    }
    s
}
