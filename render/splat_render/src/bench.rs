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
use crate::cpu::{CpuRenderer, CpuStats};
use crate::error::RenderError;
use crate::select::{RenderPath, RendererKind, SceneRenderer};
use crate::types::RenderSettings;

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

/// `count` UAV-like cameras of `width` x `height` (90° horizontal FOV, 15° down) over a trained site: on a circle
/// of a quarter of the splats' horizontal extent around their centre, 10 m above their median height, each looking
/// along the circle (what a swarm's cameras see in `sim/perception`).
pub fn site_cameras(g: &Gaussians, count: usize, width: u32, height: u32) -> Vec<Camera> {
    let sorted = |axis: fn(&Vec3) -> f32| {
        let mut v: Vec<f32> = g.means.iter().map(axis).collect();
        v.sort_by(f32::total_cmp);
        v
    };
    let (xs, ys, zs) = (sorted(|p| p.x), sorted(|p| p.y), sorted(|p| p.z));
    let q = |v: &[f32], f: f32| {
        v.get((v.len().saturating_sub(1) as f32 * f) as usize)
            .copied()
            .unwrap_or(0.0)
    };
    let centre = Vec3::new(q(&xs, 0.5), q(&ys, 0.5), q(&zs, 0.5) + 10.0);
    let radius = 0.25 * (q(&xs, 0.95) - q(&xs, 0.05)).max(q(&ys, 0.95) - q(&ys, 0.05));
    (0..count)
        .map(|i| {
            let a = i as f32 / count as f32 * std::f32::consts::TAU;
            let eye = centre + radius * Vec3::new(a.cos(), a.sin(), 0.0);
            let ahead = Vec3::new(-a.sin(), a.cos(), -15f32.to_radians().tan());
            Camera::look_at(
                eye,
                eye + ahead,
                Vec3::Z,
                Intrinsics::from_fov(width, height, 90.0),
            )
            .expect("site camera")
        })
        .collect()
}

#[derive(Debug, Clone, Serialize)]
pub struct RenderBench {
    /// `random` (the synthetic cube) or the site's splat file.
    pub scene: String,
    pub splats: usize,
    pub width: u32,
    pub height: u32,
    pub cameras: usize,
    pub frames_per_second: f64,
    /// The path that rendered: `gpu` (wgpu passes) or `cpu` (the native renderer).
    pub renderer: String,
    /// Which path and why (the adapter on the GPU path).
    pub adapter: String,
    pub sh_degree: u32,
    /// Timed batches (after one warm-up batch).
    pub repeats: usize,
    pub seconds: f64,
    /// CPU path: the work of one batch (visible splats, splat-tile pairs, rows, splat-pixel blends).
    pub work: Option<CpuStats>,
}

/// Render `cameras` cameras per batch of the random cube scene on `renderer`, once to warm up and then until
/// `min_seconds` have passed (at least once).
pub fn bench_render(
    renderer: RendererKind,
    splats: usize,
    width: u32,
    height: u32,
    cameras: usize,
    min_seconds: f64,
) -> Result<RenderBench, RenderError> {
    let g = synthetic_scene(splats, 3, 42);
    let cams = orbit_cameras(cameras, width, height);
    bench_scene(renderer, "random", &g, &cams, min_seconds)
}

/// Render the batch `cams` of `g` on `renderer`, once to warm up and then until `min_seconds` have passed (at
/// least once).
pub fn bench_scene(
    renderer: RendererKind,
    scene: &str,
    g: &Gaussians,
    cams: &[Camera],
    min_seconds: f64,
) -> Result<RenderBench, RenderError> {
    let mut r = SceneRenderer::new(renderer, g, Vec::new())?;
    let s = RenderSettings::default();
    r.render(cams, &s, &[])?;
    let t = Instant::now();
    let mut repeats = 0;
    while repeats == 0 || t.elapsed().as_secs_f64() < min_seconds {
        r.render(cams, &s, &[])?;
        repeats += 1;
    }
    let seconds = t.elapsed().as_secs_f64();
    let work = match r.path() {
        RenderPath::Cpu => Some(CpuRenderer::new().render_counted(g, cams, &s)?.1),
        RenderPath::Gpu => None,
    };
    Ok(RenderBench {
        scene: scene.to_string(),
        splats: g.len(),
        width: cams.first().map_or(0, |c| c.width),
        height: cams.first().map_or(0, |c| c.height),
        cameras: cams.len(),
        frames_per_second: (repeats * cams.len()) as f64 / seconds,
        renderer: r.path().to_string(),
        adapter: r.description().to_string(),
        sh_degree: g.sh_degree,
        repeats,
        seconds,
        work,
    })
}
