//! `swarmtwin bench render`: frames per second on synthetic scenes (what users compare against the reference
//! 3DGS and Brush). Scenes are random splats in a 20 m cube, sized to their spacing so that the whole cube is
//! covered about once, seen from cameras on a circle 30 m out.

use std::time::Instant;

use gaussians::{Gaussians, sh};
use glam::{Quat, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::camera::{Camera, Intrinsics};
use crate::context::GpuContext;
use crate::error::RenderError;
use crate::forward::SplatRenderer;
use crate::reference::RenderSettings;

/// `n` random degree-`degree` splats in a 20 m cube centred on the origin (seeded).
pub fn synthetic_scene(n: usize, degree: u32, seed: u64) -> Gaussians {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut g = Gaussians::with_degree(degree);
    let spacing = 20.0 / (n as f32).cbrt();
    let k = sh::num_coeffs(degree);
    for _ in 0..n {
        let mean = Vec3::new(
            rng.random_range(-10.0..10.0),
            rng.random_range(-10.0..10.0),
            rng.random_range(-10.0..10.0),
        );
        let s = spacing * 0.35;
        let log_scale = Vec3::new(
            (s * rng.random_range(0.3..1.5f32)).ln(),
            (s * rng.random_range(0.3..1.5f32)).ln(),
            (s * rng.random_range(0.3..1.5f32)).ln(),
        );
        let q = Quat::from_xyzw(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let coeffs: Vec<[f32; 3]> = (0..k)
            .map(|i| {
                let a = if i == 0 { 1.5 } else { 0.2 };
                [0, 1, 2].map(|_| rng.random_range(-a..a))
            })
            .collect();
        g.push(mean, log_scale, q, rng.random_range(-1.0..3.0), &coeffs);
    }
    g
}

/// `count` cameras of `width` x `height` (90° horizontal FOV) on a circle of radius 30 m around the cube.
pub fn orbit_cameras(count: usize, width: u32, height: u32) -> Vec<Camera> {
    (0..count)
        .map(|i| {
            let a = i as f32 / count as f32 * std::f32::consts::TAU;
            let c = Vec3::new(30.0 * a.cos(), 30.0 * a.sin(), 8.0);
            Camera::look_at(
                c,
                Vec3::ZERO,
                Vec3::Z,
                Intrinsics::from_fov(width, height, 60.0),
            )
            .expect("orbit camera")
        })
        .collect()
}

#[derive(Debug, Clone, Serialize)]
pub struct RenderBench {
    pub splats: usize,
    pub width: u32,
    pub height: u32,
    pub cameras: usize,
    pub frames_per_second: f64,
    pub adapter: String,
    pub sh_degree: u32,
    /// Timed batches (after one warm-up batch).
    pub repeats: usize,
    pub seconds: f64,
}

/// Render `cameras` cameras per batch, once to warm up and then until `min_seconds` have passed (at least once).
pub fn bench_render(
    ctx: &GpuContext,
    splats: usize,
    width: u32,
    height: u32,
    cameras: usize,
    min_seconds: f64,
) -> Result<RenderBench, RenderError> {
    let g = synthetic_scene(splats, 3, 42);
    let mut r = SplatRenderer::new(ctx);
    let scene = r.upload(&g)?;
    let cams = orbit_cameras(cameras, width, height);
    let s = RenderSettings::default();
    r.render(&scene, &cams, &s, None)?;
    let t = Instant::now();
    let mut repeats = 0;
    while repeats == 0 || t.elapsed().as_secs_f64() < min_seconds {
        r.render(&scene, &cams, &s, None)?;
        repeats += 1;
    }
    let seconds = t.elapsed().as_secs_f64();
    Ok(RenderBench {
        splats,
        width,
        height,
        cameras,
        frames_per_second: (repeats * cameras) as f64 / seconds,
        adapter: ctx.adapter_description(),
        sh_degree: 3,
        repeats,
        seconds,
    })
}
