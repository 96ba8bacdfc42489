//! Rough cost split on the current adapter: a full frame vs. a camera facing away (projection, sorts and empty
//! tiles only). `cargo run --release -p splat_render --example stage_cost`
use glam::Vec3;
use splat_render::bench::{orbit_cameras, synthetic_scene};
use splat_render::{Camera, GpuContext, Intrinsics, RenderSettings, SplatRenderer};

fn main() {
    let ctx = GpuContext::new().expect("a wgpu adapter");
    for (n, w, h) in [
        (10_000usize, 1920u32, 1080u32),
        (100_000, 640, 480),
        (1_000_000, 640, 480),
    ] {
        let g = synthetic_scene(n, 3, 1);
        let mut r = SplatRenderer::new(&ctx);
        let scene = r.upload(&g).expect("upload");
        let cams = orbit_cameras(1, w, h);
        let away = Camera::look_at(
            Vec3::new(30.0, 0.0, 0.0),
            Vec3::new(60.0, 0.0, 0.0),
            Vec3::Z,
            Intrinsics::from_fov(w, h, 60.0),
        )
        .expect("camera");
        let s = RenderSettings::default();
        for (name, c) in [("full", cams[0]), ("facing away", away)] {
            r.render(&scene, &[c], &s, None).expect("render");
            let t = std::time::Instant::now();
            for _ in 0..3 {
                r.render(&scene, &[c], &s, None).expect("render");
            }
            println!(
                "{n} splats {w}x{h} {name}: {:.3} s/frame",
                t.elapsed().as_secs_f64() / 3.0
            );
        }
    }
}
