//! Training views: a site's registered images, undistorted to pinhole and downscaled so that the longest side is at
//! most `max_resolution`, with their cameras; every `holdout_every`-th image (by name) held out for evaluation.

use std::path::{Path, PathBuf};

use glam::Vec3;
use image::imageops::FilterType;
use rayon::prelude::*;
use sparse_model::{CameraModel, SparseModel};
use splat_render::Camera;

use crate::error::TrainError;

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
    /// 1.1 × the largest distance of a camera centre from their mean (multiplies the position LR and 3-D sizes).
    pub scene_scale: f32,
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

/// Load every registered image of `model` from `images_dir` (in parallel), split into train and eval.
pub fn load(
    images_dir: &Path,
    model: &SparseModel,
    max_resolution: u32,
    holdout_every: usize,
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
    let views: Vec<View> = images
        .par_iter()
        .map(|im| load_view(images_dir, model, im, max_resolution))
        .collect::<Result<_, _>>()?;
    let centres: Vec<Vec3> = views.iter().map(|v| v.camera.centre()).collect();
    let mean = centres.iter().copied().sum::<Vec3>() / centres.len() as f32;
    let radius = centres
        .iter()
        .map(|c| (*c - mean).length())
        .fold(0.0, f32::max);
    let scene_scale = (1.1 * radius).max(1e-3);
    let (mut train, mut eval) = (Vec::new(), Vec::new());
    for (i, v) in views.into_iter().enumerate() {
        if holdout_every > 0 && i % holdout_every == 0 {
            eval.push(v);
        } else {
            train.push(v);
        }
    }
    if train.is_empty() {
        return Err(TrainError::TooFewImages { count: 0 });
    }
    Ok(Dataset {
        train,
        eval,
        scene_scale,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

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
