//! Training views: a site's registered images, undistorted to pinhole and downscaled so that the longest side is at
//! most `max_resolution`, with their cameras; every `holdout_every`-th image (by name) held out for evaluation.

use std::path::{Path, PathBuf};

use glam::Vec3;
use image::imageops::FilterType;
use rayon::prelude::*;
use sparse_model::{CameraModel, SparseModel};
use splat_render::Camera;

use crate::error::TrainError;
use crate::robust::{self, IgnoredCamera};

/// One photo at training resolution (linear RGB in 0..1, row-major) and its camera.
#[derive(Debug, Clone)]
pub struct View {
    pub name: String,
    pub camera: Camera,
    pub pixels: Vec<Vec3>,
}

#[derive(Debug, Clone)]
pub struct Dataset {
    pub train: Vec<View>,
    pub eval: Vec<View>,
    /// 1.1 × the largest distance of a trusted camera centre from their mean (multiplies the position LR and 3-D
    /// sizes; see [`crate::robust`]).
    pub scene_scale: f32,
    /// Per held-out view: whether it lies inside the training cameras' footprint ([`interior`]).
    pub eval_interior: Vec<bool>,
    /// Cameras of the model left out of training and evaluation (no support, outlying centre), with the reason.
    pub ignored_cameras: Vec<IgnoredCamera>,
}

/// Pinhole size for a model camera of `w` x `h` with the longest side capped at `max`.
pub fn training_size(w: u32, h: u32, max: u32) -> (u32, u32) {
    let long = w.max(h);
    if long <= max {
        return (w, h);
    }
    let s = max as f64 / long as f64;
    (
        ((w as f64 * s).round() as u32).max(1),
        ((h as f64 * s).round() as u32).max(1),
    )
}

/// Distort normalised pinhole coordinates with the model's parameters (after the pinhole ones).
fn distort(model: CameraModel, k: &[f64], x: f64, y: f64) -> (f64, f64) {
    let r2 = x * x + y * y;
    match model {
        CameraModel::SimpleRadial => (x * (1.0 + k[0] * r2), y * (1.0 + k[0] * r2)),
        CameraModel::Radial => {
            let f = 1.0 + k[0] * r2 + k[1] * r2 * r2;
            (x * f, y * f)
        }
        CameraModel::Opencv => {
            let f = 1.0 + k[0] * r2 + k[1] * r2 * r2;
            let (p1, p2) = (k[2], k[3]);
            (
                x * f + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
                y * f + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
            )
        }
        _ => (x, y),
    }
}

fn bilinear(src: &image::Rgb32FImage, u: f64, v: f64) -> Vec3 {
    let (w, h) = (src.width() as i64, src.height() as i64);
    let (x, y) = (u - 0.5, v - 0.5);
    let (x0, y0) = (x.floor() as i64, y.floor() as i64);
    let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
    let px = |xx: i64, yy: i64| {
        let p = src
            .get_pixel(xx.clamp(0, w - 1) as u32, yy.clamp(0, h - 1) as u32)
            .0;
        Vec3::new(p[0], p[1], p[2])
    };
    let a = px(x0, y0).lerp(px(x0 + 1, y0), fx);
    let b = px(x0, y0 + 1).lerp(px(x0 + 1, y0 + 1), fx);
    a.lerp(b, fy)
}

fn load_view(
    images_dir: &Path,
    model: &SparseModel,
    image: &sparse_model::Image,
    max_resolution: u32,
) -> Result<View, TrainError> {
    let cam = model.camera_of(image);
    let path: PathBuf = images_dir.join(&image.name);
    let err = |detail: String| TrainError::Image {
        path: path.clone(),
        detail,
    };
    let photo = image::open(&path).map_err(|e| {
        err(format!(
            "cannot read it ({e}); the model lists it, so restore the photo or reconstruct again"
        ))
    })?;
    let (mw, mh) = (cam.width as u32, cam.height as u32);
    let aspect = |w: u32, h: u32| w as f64 / h as f64;
    if (aspect(photo.width(), photo.height()) / aspect(mw, mh) - 1.0).abs() > 0.01 {
        return Err(err(format!(
            "is {}x{} but the model's camera is {mw}x{mh} (a different shape): use the photos the model was \
             reconstructed from",
            photo.width(),
            photo.height()
        )));
    }
    let (w, h) = training_size(mw, mh, max_resolution);
    let small = photo.resize_exact(w, h, FilterType::Triangle).to_rgb32f();
    let pin = cam.pinhole().scaled_to(w, h);
    let dist = cam.distortion().to_vec();
    let pixels: Vec<Vec3> = if dist.iter().all(|k| *k == 0.0) {
        small
            .pixels()
            .map(|p| Vec3::new(p.0[0], p.0[1], p.0[2]))
            .collect()
    } else {
        (0..h)
            .flat_map(|j| (0..w).map(move |i| (i, j)))
            .map(|(i, j)| {
                let x = (i as f64 + 0.5 - pin.cx) / pin.fx;
                let y = (j as f64 + 0.5 - pin.cy) / pin.fy;
                let (xd, yd) = distort(cam.model, &dist, x, y);
                bilinear(&small, pin.fx * xd + pin.cx, pin.fy * yd + pin.cy)
            })
            .collect()
    };
    Ok(View {
        name: image.name.clone(),
        camera: Camera::from_colmap(image, cam, w, h),
        pixels,
    })
}

/// Load every registered image of `model` that it supports from `images_dir` (in parallel), split into train and
/// eval. The split is by position in the name order of all the model's images, so ignoring a camera does not move
/// the others between the sets.
/// Load the views: training views at `max_resolution`, held-out views at `eval_max_resolution` (0: the same), so
/// that runs at different training resolutions are scored on the same images.
pub fn load(
    images_dir: &Path,
    model: &SparseModel,
    max_resolution: u32,
    holdout_every: usize,
    eval_max_resolution: u32,
) -> Result<Dataset, TrainError> {
    for cam in model.cameras.values() {
        if !matches!(
            cam.model,
            CameraModel::SimplePinhole
                | CameraModel::Pinhole
                | CameraModel::SimpleRadial
                | CameraModel::Radial
                | CameraModel::Opencv
        ) {
            return Err(TrainError::UnsupportedCamera {
                camera_id: cam.id,
                model: cam.model.name().to_string(),
            });
        }
    }
    let images = model.images_by_name();
    if images.len() < 2 {
        return Err(TrainError::TooFewImages {
            count: images.len(),
        });
    }
    let names: Vec<String> = images.iter().map(|im| im.name.clone()).collect();
    let centres: Vec<Vec3> = images
        .iter()
        .map(|im| im.cam_from_world.centre().as_vec3())
        .collect();
    let observations: Vec<usize> = images
        .iter()
        .map(|im| {
            im.points2d
                .iter()
                .filter(|p| p.point3d_id.is_some())
                .count()
        })
        .collect();
    let (kept, ignored_cameras) = robust::screen_cameras(&names, &centres, &observations);
    for c in &ignored_cameras {
        tracing::warn!(
            "camera {} ignored: {} (its pose is not backed by the model; reconstruct again or remove it)",
            c.name,
            c.reason
        );
    }
    if kept.len() < 2 {
        return Err(TrainError::TooFewImages { count: kept.len() });
    }
    let held_out = |i: usize| holdout_every > 0 && i.is_multiple_of(holdout_every);
    let eval_res = if eval_max_resolution == 0 {
        max_resolution
    } else {
        eval_max_resolution
    };
    let views: Vec<(usize, View)> = kept
        .par_iter()
        .map(|&i| {
            let res = if held_out(i) {
                eval_res
            } else {
                max_resolution
            };
            load_view(images_dir, model, images[i], res).map(|v| (i, v))
        })
        .collect::<Result<_, _>>()?;
    let kept_centres: Vec<Vec3> = kept.iter().map(|&i| centres[i]).collect();
    let scene_scale = robust::scene_scale(&kept_centres);
    let (mut train, mut eval) = (Vec::new(), Vec::new());
    for (i, v) in views {
        if held_out(i) {
            eval.push(v);
        } else {
            train.push(v);
        }
    }
    if train.is_empty() {
        return Err(TrainError::TooFewImages { count: 0 });
    }
    let eval_interior = interior(&train, &eval);
    Ok(Dataset {
        eval_interior,
        train,
        eval,
        scene_scale,
        ignored_cameras,
    })
}

/// Which held-out views interpolate rather than extrapolate: a view is interior when its camera centre, seen from
/// above (x, y of the site frame, which is z-up), lies inside the convex hull of the training centres; when those
/// lie on a line (one strip), when it projects between the line's ends. The first photo of a strip is not
/// interior: nothing was trained beyond it.
pub fn interior(train: &[View], eval: &[View]) -> Vec<bool> {
    let pts: Vec<glam::Vec2> = train.iter().map(|v| v.camera.centre().truncate()).collect();
    let footprint = Footprint::new(&pts);
    eval.iter()
        .map(|v| footprint.contains(v.camera.centre().truncate()))
        .collect()
}

/// The training cameras' footprint seen from above: their convex hull, or a segment when they lie on a line.
enum Footprint {
    Empty,
    Strip(glam::Vec2, glam::Vec2),
    Hull { hull: Vec<glam::Vec2>, tol: f32 },
}

impl Footprint {
    fn new(pts: &[glam::Vec2]) -> Self {
        use glam::Vec2;
        if pts.len() < 2 {
            return Footprint::Empty;
        }
        let cross = |o: Vec2, a: Vec2, b: Vec2| (a - o).perp_dot(b - o);
        // Andrew's monotone chain.
        let mut p: Vec<Vec2> = pts.to_vec();
        p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
        let mut hull: Vec<Vec2> = Vec::new();
        for pass in 0..2 {
            let start = hull.len();
            let iter: Box<dyn Iterator<Item = &Vec2>> = if pass == 0 {
                Box::new(p.iter())
            } else {
                Box::new(p.iter().rev())
            };
            for &c in iter {
                while hull.len() >= start + 2
                    && cross(hull[hull.len() - 2], hull[hull.len() - 1], c) <= 0.0
                {
                    hull.pop();
                }
                hull.push(c);
            }
            hull.pop();
        }
        let extent = p.iter().fold(0.0f32, |m, a| m.max((*a - p[0]).length()));
        let area: f32 = (0..hull.len())
            .map(|i| hull[i].perp_dot(hull[(i + 1) % hull.len()]))
            .sum::<f32>()
            * 0.5;
        if hull.len() < 3 || area.abs() < 1e-3 * extent * extent {
            // A strip: the two extreme centres of the sorted order bound it.
            return Footprint::Strip(p[0], p[p.len() - 1]);
        }
        Footprint::Hull {
            hull,
            tol: 1e-4 * extent,
        }
    }

    fn contains(&self, q: glam::Vec2) -> bool {
        match self {
            Footprint::Empty => false,
            Footprint::Strip(a, b) => {
                let d = *b - *a;
                let t = (q - *a).dot(d) / d.length_squared().max(1e-12);
                t > 0.0 && t < 1.0
            }
            Footprint::Hull { hull, tol } => (0..hull.len()).all(|i| {
                let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
                (b - a).perp_dot(q - a) >= -tol * (b - a).length()
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn footprint_interior_for_a_grid_and_a_strip() {
        use glam::Vec2;
        let grid: Vec<Vec2> = (0..3)
            .flat_map(|j| (0..6).map(move |i| Vec2::new(i as f32 * 10.0, j as f32 * 20.0)))
            .collect();
        let grid = Footprint::new(&grid);
        assert!(grid.contains(Vec2::new(25.0, 15.0)));
        assert!(
            !grid.contains(Vec2::new(-5.0, 0.0)),
            "before the first photo"
        );
        assert!(!grid.contains(Vec2::new(25.0, 45.0)));
        let strip: Vec<Vec2> = (1..8).map(|i| Vec2::new(i as f32 * 5.0, 0.0)).collect();
        let strip = Footprint::new(&strip);
        assert!(strip.contains(Vec2::new(12.0, 0.5)));
        assert!(!strip.contains(Vec2::new(0.0, 0.0)), "a strip's end");
        assert!(!Footprint::new(&[Vec2::ZERO]).contains(Vec2::ZERO));
    }

    #[test]
    fn training_size_caps_the_long_side() {
        assert_eq!(training_size(800, 532, 200), (200, 133));
        assert_eq!(training_size(100, 300, 200), (67, 200));
        assert_eq!(training_size(64, 48, 200), (64, 48));
    }

    #[test]
    fn opencv_distortion_reduces_to_radial() {
        let (a, b) = distort(CameraModel::Opencv, &[0.1, 0.01, 0.0, 0.0], 0.3, -0.2);
        let (c, d) = distort(CameraModel::Radial, &[0.1, 0.01], 0.3, -0.2);
        assert!((a - c).abs() < 1e-12 && (b - d).abs() < 1e-12);
    }
}
