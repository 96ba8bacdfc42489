//! Where cameras come from: a `CAMERAS.json` file, a COLMAP model's registered images, a trajectory CSV (the
//! simulator's `trajectories.csv` or any `t,x,y,z` table), or a fly-through interpolated between a model's images.
//!
//! `CAMERAS.json` (scene frame, metres):
//! ```json
//! { "cameras": [
//!   { "name": "uav0", "width": 256, "height": 144, "fov_deg": 90,
//!     "position": [0, -20, 10], "look_at": [0, 0, 0], "up": [0, 0, 1] },
//!   { "name": "colmap-style", "width": 640, "height": 480, "fx": 500, "fy": 500, "cx": 320, "cy": 240,
//!     "cam_from_world": { "rotation_wxyz": [1, 0, 0, 0], "translation": [0, 0, 5] } } ] }
//! ```
//! Intrinsics are either `fx, fy, cx, cy` (pixels) or `fov_deg` (horizontal, square pixels, centred); the pose is
//! either `cam_from_world` (COLMAP's camera-from-world, OpenCV axes) or `position` + `look_at` (+ optional `up`,
//! default +z).

use std::path::{Path, PathBuf};

use glam::{Quat, Vec3};
use serde::Deserialize;

use crate::camera::{Camera, Intrinsics};
use crate::error::RenderError;

/// A camera with the name its outputs are written under.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedCamera {
    pub name: String,
    pub camera: Camera,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CamerasFile {
    cameras: Vec<CameraEntry>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraEntry {
    name: Option<String>,
    width: u32,
    height: u32,
    fx: Option<f32>,
    fy: Option<f32>,
    cx: Option<f32>,
    cy: Option<f32>,
    fov_deg: Option<f32>,
    cam_from_world: Option<PoseEntry>,
    position: Option<[f32; 3]>,
    look_at: Option<[f32; 3]>,
    up: Option<[f32; 3]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PoseEntry {
    rotation_wxyz: [f32; 4],
    translation: [f32; 3],
}

fn file_error(path: &Path, detail: impl Into<String>) -> RenderError {
    RenderError::CameraFile {
        path: path.to_path_buf(),
        detail: detail.into(),
    }
}

/// Read a `CAMERAS.json` file (format in the module docs).
pub fn read_cameras_json(path: &Path) -> Result<Vec<NamedCamera>, RenderError> {
    let text = std::fs::read_to_string(path).map_err(|e| file_error(path, e.to_string()))?;
    parse_cameras_json(&text, path)
}

/// Cameras from `CAMERAS.json` text (format in the module docs); errors name `origin` (a file, or what the text
/// came from, e.g. `<cameras argument>`).
pub fn parse_cameras_json(text: &str, origin: &Path) -> Result<Vec<NamedCamera>, RenderError> {
    let path = origin;
    let file: CamerasFile = serde_json::from_str(text)
        .map_err(|e| file_error(path, format!("{e} (format: see `swarmtwin render --help`)")))?;
    if file.cameras.is_empty() {
        return Err(file_error(
            path,
            "\"cameras\" is empty; list at least one camera",
        ));
    }
    file.cameras
        .into_iter()
        .enumerate()
        .map(|(i, e)| {
            let at = |what: &str| file_error(path, format!("cameras[{i}]: {what}"));
            let intrinsics = match (e.fx, e.fy, e.cx, e.cy, e.fov_deg) {
                (Some(fx), Some(fy), Some(cx), Some(cy), None) => Intrinsics {
                    fx,
                    fy,
                    cx,
                    cy,
                    width: e.width,
                    height: e.height,
                },
                (None, None, None, None, Some(fov)) if fov > 0.0 && fov < 180.0 => {
                    Intrinsics::from_fov(e.width, e.height, fov)
                }
                (None, None, None, None, Some(fov)) => {
                    return Err(at(&format!("fov_deg {fov} must be between 0 and 180")));
                }
                _ => return Err(at("give either all of fx, fy, cx, cy or fov_deg")),
            };
            let camera = match (e.cam_from_world, e.position, e.look_at) {
                (Some(p), None, None) => {
                    let [w, x, y, z] = p.rotation_wxyz;
                    let q = Quat::from_xyzw(x, y, z, w);
                    if q.length().is_nan() || q.length() <= 1e-6 {
                        return Err(at(
                            "cam_from_world.rotation_wxyz is not a rotation (zero length)",
                        ));
                    }
                    Camera {
                        rot_cw: glam::Mat3::from_quat(q.normalize()),
                        t_cw: Vec3::from_array(p.translation),
                        fx: intrinsics.fx,
                        fy: intrinsics.fy,
                        cx: intrinsics.cx,
                        cy: intrinsics.cy,
                        width: e.width,
                        height: e.height,
                    }
                }
                (None, Some(pos), Some(target)) => {
                    let up = Vec3::from_array(e.up.unwrap_or([0.0, 0.0, 1.0]));
                    Camera::look_at(
                        Vec3::from_array(pos),
                        Vec3::from_array(target),
                        up,
                        intrinsics,
                    )
                    .ok_or_else(|| {
                        at("position equals look_at, or the view direction is parallel to up")
                    })?
                }
                _ => return Err(at("give either cam_from_world or position + look_at")),
            };
            camera.validate(i).map_err(|err| at(&err.to_string()))?;
            Ok(NamedCamera {
                name: e.name.unwrap_or_else(|| format!("camera_{i:04}")),
                camera,
            })
        })
        .collect()
}

/// The registered images of a COLMAP model folder (e.g. `SITE/sparse/0`), sorted by image name, at their own size
/// or, when `max_width` is given and smaller, scaled down to it. Distortion is dropped (render undistorted views).
pub fn read_colmap_cameras(
    dir: &Path,
    max_width: Option<u32>,
) -> Result<Vec<NamedCamera>, RenderError> {
    let model = sparse_model::SparseModel::read(dir).map_err(|e| file_error(dir, e.to_string()))?;
    let images = model.images_by_name();
    if images.is_empty() {
        return Err(file_error(dir, "the model has no registered images"));
    }
    Ok(images
        .into_iter()
        .map(|img| {
            let cam = model.camera_of(img);
            let (w, h) = (cam.width as u32, cam.height as u32);
            let (w, h) = match max_width {
                Some(mw) if mw < w => (
                    mw,
                    ((h as u64 * mw as u64) as f64 / w as f64).round().max(1.0) as u32,
                ),
                _ => (w, h),
            };
            NamedCamera {
                name: Path::new(&img.name)
                    .file_stem()
                    .map_or_else(|| img.name.clone(), |s| s.to_string_lossy().into_owned()),
                camera: Camera::from_colmap(img, cam, w, h),
            }
        })
        .collect())
}

/// How trajectory points become cameras.
#[derive(Debug, Clone, Copy)]
pub struct TrajectoryCameras {
    pub intrinsics: Intrinsics,
    /// Downward tilt of the optical axis below the horizontal heading, degrees.
    pub pitch_deg: f32,
    /// In a simulator `trajectories.csv`, the UAV id to follow (default: the first UAV listed).
    pub uav: Option<u32>,
    /// Keep every `stride`-th point.
    pub stride: usize,
}

/// Cameras along a trajectory CSV with a header. Needs columns `x, y, z` (scene frame); uses `t` for names, `vx, vy`
/// for the heading when present (else the direction to the next point), and in the simulator's format (`kind`,
/// `id` columns) follows one UAV.
pub fn read_trajectory(
    path: &Path,
    opts: &TrajectoryCameras,
) -> Result<Vec<NamedCamera>, RenderError> {
    let text = std::fs::read_to_string(path).map_err(|e| file_error(path, e.to_string()))?;
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header: Vec<&str> = lines
        .next()
        .ok_or_else(|| file_error(path, "empty file"))?
        .split(',')
        .map(str::trim)
        .collect();
    let col = |name: &str| header.iter().position(|h| *h == name);
    let (Some(cx), Some(cy), Some(cz)) = (col("x"), col("y"), col("z")) else {
        return Err(file_error(
            path,
            format!("needs columns x, y, z; the header has {}", header.join(",")),
        ));
    };
    let (ct, cvx, cvy, ckind, cid) = (col("t"), col("vx"), col("vy"), col("kind"), col("id"));
    let mut rows: Vec<(String, Vec3, Option<Vec3>)> = Vec::new();
    let mut follow = opts.uav;
    for (n, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let num = |c: usize| -> Result<f32, RenderError> {
            f.get(c)
                .and_then(|v| v.parse::<f32>().ok())
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    file_error(
                        path,
                        format!(
                            "line {}: column {} is not a finite number",
                            n + 2,
                            header[c]
                        ),
                    )
                })
        };
        if let Some(k) = ckind
            && f.get(k) != Some(&"uav")
        {
            continue;
        }
        if let Some(c) = cid {
            let id = num(c)? as u32;
            match follow {
                None => follow = Some(id),
                Some(want) if want != id => continue,
                _ => {}
            }
        }
        let p = Vec3::new(num(cx)?, num(cy)?, num(cz)?);
        let v = match (cvx, cvy) {
            (Some(a), Some(b)) => Some(Vec3::new(num(a)?, num(b)?, 0.0)),
            _ => None,
        };
        let name = match ct {
            Some(c) => format!("t{:09.3}", num(c)?),
            None => format!("frame_{:05}", rows.len()),
        };
        rows.push((name, p, v));
    }
    if rows.is_empty() {
        return Err(file_error(
            path,
            match opts.uav {
                Some(id) => format!("no rows for UAV {id}"),
                None => "no trajectory rows".into(),
            },
        ));
    }
    let mut heading = Vec3::Y;
    let mut out = Vec::new();
    for i in 0..rows.len() {
        let (name, p, v) = &rows[i];
        let towards_next = rows
            .get(i + 1)
            .map(|n| n.1 - *p)
            .map(|d| Vec3::new(d.x, d.y, 0.0));
        if let Some(h) = v
            .filter(|v| v.length() > 1e-3)
            .or(towards_next.filter(|d| d.length() > 1e-4))
        {
            heading = h.normalize();
        }
        if i % opts.stride.max(1) != 0 {
            continue;
        }
        let pitch = opts.pitch_deg.to_radians();
        let dir = heading * pitch.cos() - Vec3::Z * pitch.sin();
        let camera = Camera::look_at(*p, *p + dir, Vec3::Z, opts.intrinsics)
            .ok_or_else(|| file_error(path, "pitch_deg must stay between -90 and 90"))?;
        out.push(NamedCamera {
            name: name.clone(),
            camera,
        });
    }
    Ok(out)
}

/// A smooth fly-through: `frames` cameras interpolated (position linearly, rotation by slerp) along the model's
/// registered images in name order, with the first image's intrinsics scaled to `width`.
pub fn fly_through(cameras: &[NamedCamera], frames: usize) -> Vec<NamedCamera> {
    if cameras.len() < 2 || frames < 2 {
        return cameras.iter().take(frames.max(1)).cloned().collect();
    }
    let first = cameras[0].camera;
    let segments = (cameras.len() - 1) as f32;
    (0..frames)
        .map(|k| {
            let s = k as f32 / (frames - 1) as f32 * segments;
            let i = (s.floor() as usize).min(cameras.len() - 2);
            let u = s - i as f32;
            let (a, b) = (&cameras[i].camera, &cameras[i + 1].camera);
            let qa = Quat::from_mat3(&a.rot_cw);
            let mut qb = Quat::from_mat3(&b.rot_cw);
            if qa.dot(qb) < 0.0 {
                qb = -qb;
            }
            let rot_cw = glam::Mat3::from_quat(qa.slerp(qb, u).normalize());
            let centre = a.centre().lerp(b.centre(), u);
            NamedCamera {
                name: format!("flythrough_{k:04}"),
                camera: Camera {
                    rot_cw,
                    t_cw: -(rot_cw * centre),
                    ..first
                },
            }
        })
        .collect()
}

/// What `--cameras` points at, recognised from the path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CameraSource {
    Json(PathBuf),
    Colmap(PathBuf),
    Trajectory(PathBuf),
}

impl CameraSource {
    pub fn detect(path: &Path) -> Result<Self, RenderError> {
        if path.is_dir() {
            return Ok(Self::Colmap(path.to_path_buf()));
        }
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("json") => Ok(Self::Json(path.to_path_buf())),
            Some("csv") => Ok(Self::Trajectory(path.to_path_buf())),
            _ if !path.exists() => Err(file_error(path, "does not exist")),
            _ => Err(file_error(
                path,
                "expected a CAMERAS.json file, a COLMAP model folder (e.g. SITE/sparse/0) or a trajectory .csv",
            )),
        }
    }
}
