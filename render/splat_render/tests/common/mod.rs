//! Shared fixtures: random splat scenes and cameras looking at them.
#![allow(dead_code)]

use gaussians::{Gaussians, sh};
use glam::{Mat3, Quat, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use splat_render::{Camera, GpuContext};

/// A camera at `centre` looking at `target` with the world's +z as up (OpenCV axes: y down in the image).
pub fn look_at(centre: Vec3, target: Vec3, w: u32, h: u32, f: f32) -> Camera {
    let z = (target - centre).normalize();
    let x = z.cross(Vec3::Z).normalize();
    let y = z.cross(x);
    let rot_cw = Mat3::from_cols(x, y, z).transpose();
    Camera {
        rot_cw,
        t_cw: -(rot_cw * centre),
        fx: f,
        fy: f,
        cx: w as f32 / 2.0,
        cy: h as f32 / 2.0,
        width: w,
        height: h,
    }
}

/// `n` random splats in a 2 m cube around the origin, SH degree `degree`.
pub fn random_scene(n: usize, degree: u32, seed: u64) -> Gaussians {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut g = Gaussians::with_degree(degree);
    let k = sh::num_coeffs(degree);
    for _ in 0..n {
        let mean = Vec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let log_scale = Vec3::new(
            rng.random_range(-4.0..-1.5),
            rng.random_range(-4.0..-1.5),
            rng.random_range(-4.0..-1.5),
        );
        let rotation = Quat::from_xyzw(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(0.1..1.0),
        );
        let coeffs: Vec<[f32; 3]> = (0..k)
            .map(|i| {
                let s = if i == 0 { 1.5 } else { 0.3 };
                [0, 1, 2].map(|_| rng.random_range(-s..s))
            })
            .collect();
        g.push(
            mean,
            log_scale,
            rotation,
            rng.random_range(-2.0..4.0),
            &coeffs,
        );
    }
    g
}

/// The adapter the environment picks (lavapipe in CI). Tests fail, not skip, without one: CI installs it.
pub fn gpu() -> GpuContext {
    GpuContext::new().expect("a wgpu adapter (install mesa-vulkan-drivers for lavapipe)")
}

/// Largest absolute difference between two slices.
pub fn max_abs(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

/// Mean absolute difference.
pub fn mean_abs(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f32>() / a.len().max(1) as f32
}
