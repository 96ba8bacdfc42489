//! A scene with known poses, rendered by our own renderer: spheres on a checker disk (the setup of the Brush
//! comparison in `shared/design/splatting.md` §7), `views` cameras on a ring, and an initialisation of
//! `init_points` points drawn from the true surface with their colours (what SfM would give).

use gaussians::{Gaussians, sh};
use glam::{Quat, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use splat_render::{Camera, Intrinsics, RenderSettings};

use crate::data::{Dataset, View};
use crate::error::TrainError;

/// The true scene: a checker disk of radius 2 in z = 0 and three coloured spheres standing on it.
pub fn ground_truth(seed: u64) -> Gaussians {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut g = Gaussians::with_degree(0);
    let flat = Quat::IDENTITY;
    let step = 0.05f32;
    let mut y = -2.0f32;
    while y <= 2.0 {
        let mut x = -2.0f32;
        while x <= 2.0 {
            if x * x + y * y <= 4.0 {
                let cell = ((x / 0.5).floor() as i32 + (y / 0.5).floor() as i32).rem_euclid(2);
                let c = if cell == 0 {
                    Vec3::splat(0.9)
                } else {
                    Vec3::new(0.15, 0.2, 0.35)
                };
                g.push(
                    Vec3::new(x, y, 0.0),
                    Vec3::new(-3.3, -3.3, -5.5),
                    flat,
                    4.0,
                    &[sh::rgb_to_dc(c).to_array()],
                );
            }
            x += step;
        }
        y += step;
    }
    for (centre, colour) in [
        (Vec3::new(-0.8, 0.3, 0.45), Vec3::new(0.9, 0.2, 0.1)),
        (Vec3::new(0.7, -0.5, 0.35), Vec3::new(0.1, 0.8, 0.2)),
        (Vec3::new(0.3, 0.9, 0.55), Vec3::new(0.95, 0.85, 0.1)),
    ] {
        let r = centre.z;
        for _ in 0..1500 {
            let d = Vec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            let Some(d) = d.try_normalize() else { continue };
            let shade = 0.6 + 0.4 * d.z.max(0.0);
            g.push(
                centre + d * r,
                Vec3::splat(-3.4),
                flat,
                4.0,
                &[sh::rgb_to_dc(colour * shade).to_array()],
            );
        }
    }
    g
}

/// `count` cameras on a ring of radius 5 at height 3, looking at the disk centre.
pub fn ring_cameras(count: usize, size: u32) -> Vec<Camera> {
    (0..count)
        .map(|i| {
            let a = i as f32 / count as f32 * std::f32::consts::TAU;
            let c = Vec3::new(5.0 * a.cos(), 5.0 * a.sin(), 3.0);
            Camera::look_at(
                c,
                Vec3::new(0.0, 0.0, 0.3),
                Vec3::Z,
                Intrinsics::from_fov(size, size, 50.0),
            )
            .expect("ring camera")
        })
        .collect()
}

/// Render the true scene from `views` ring cameras at `size`², hold out every `holdout_every`-th view, and draw
/// `init_points` initial points from it (SH degree `sh_degree`, opacity 0.1, nearest-neighbour scales).
pub fn dataset(
    device: crate::trainer::Device<'_>,
    views: usize,
    size: u32,
    holdout_every: usize,
    init_points: usize,
    sh_degree: u32,
    seed: u64,
) -> Result<(Dataset, Gaussians), TrainError> {
    let gt = ground_truth(seed);
    let cams = ring_cameras(views, size);
    let frames =
        crate::trainer::Raster::new(device).render(&gt, &cams, &RenderSettings::default())?;
    let mut train = Vec::new();
    let mut eval = Vec::new();
    for (i, (cam, f)) in cams.iter().zip(frames).enumerate() {
        let v = View {
            name: format!("view_{i:03}.png"),
            camera: *cam,
            pixels: f
                .rgb
                .iter()
                .map(|c| c.clamp(Vec3::ZERO, Vec3::ONE))
                .collect(),
        };
        if holdout_every > 0 && i % holdout_every == 0 {
            eval.push(v);
        } else {
            train.push(v);
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xfeed);
    let mut points = Vec::new();
    let mut colours = Vec::new();
    for _ in 0..init_points {
        let i = rng.random_range(0..gt.len());
        let jitter = Vec3::new(
            rng.random_range(-0.02..0.02),
            rng.random_range(-0.02..0.02),
            rng.random_range(-0.02..0.02),
        );
        points.push(gt.means[i] + jitter);
        colours.push(sh::eval_colour(0, gt.sh_of(i), Vec3::Z));
    }
    let init = gaussians::init::from_points(
        &points,
        &colours,
        &gaussians::init::InitSettings {
            sh_degree,
            ..Default::default()
        },
    );
    let eval_interior = crate::data::interior(&train, &eval);
    Ok((
        Dataset {
            train,
            eval,
            scene_scale: 5.5,
            eval_interior,
            ignored_cameras: Vec::new(),
        },
        init,
    ))
}
