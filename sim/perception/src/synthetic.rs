//! A tiny synthetic site for tests and benches: a textured ground plane of splats (z = 0), with known geometry.

use glam::Vec3;
use rand::{Rng, SeedableRng};

/// Opaque splats on a square grid of `spacing` over `[-half, half]²` at z = 0, each a random grass-to-sand colour.
pub fn ground(half: f32, spacing: f32, seed: u64) -> gaussians::Gaussians {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let n = (2.0 * half / spacing).round() as i32;
    let mut points = Vec::new();
    let mut colours = Vec::new();
    for i in 0..=n {
        for j in 0..=n {
            points.push(Vec3::new(
                -half + i as f32 * spacing,
                -half + j as f32 * spacing,
                0.0,
            ));
            let t: f32 = rng.random();
            colours.push(Vec3::new(0.25 + 0.45 * t, 0.45 + 0.2 * t, 0.2 + 0.3 * t));
        }
    }
    let settings = gaussians::init::InitSettings {
        init_opacity: 0.95,
        sh_degree: 0,
        ..Default::default()
    };
    gaussians::init::from_points(&points, &colours, &settings)
}
