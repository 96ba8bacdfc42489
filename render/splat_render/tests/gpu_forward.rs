//! The GPU rasteriser against the plain-Rust reference on random scenes, batches of cameras, and edge cases.
//! Runs on whatever adapter the environment gives (lavapipe in CI).

mod common;

use common::*;
use glam::Vec3;
use splat_render::{RenderSettings, SplatRenderer, render_reference};

fn flat(f: &splat_render::Frame) -> Vec<f32> {
    f.rgb.iter().flat_map(|c| c.to_array()).collect()
}

/// Tolerance: f32 on both sides with different operation order; a handful of pixels may differ where a splat
/// sits right at the 1/255 or 1e-4 thresholds, so the bulk must match tightly and the worst pixel loosely.
fn assert_close(gpu: &splat_render::Frame, cpu: &splat_render::Frame, what: &str) {
    let (g, c) = (flat(gpu), flat(cpu));
    let mean = mean_abs(&g, &c);
    let off = g
        .iter()
        .zip(&c)
        .filter(|(a, b)| (*a - *b).abs() > 1e-3)
        .count();
    assert!(mean < 2e-5, "{what}: mean |rgb diff| {mean}");
    assert!(
        off * 1000 <= g.len(),
        "{what}: {off} of {} channels differ by > 1e-3",
        g.len()
    );
    let ma = mean_abs(&gpu.alpha, &cpu.alpha);
    assert!(ma < 2e-5, "{what}: mean |alpha diff| {ma}");
    let md = mean_abs(&gpu.depth, &cpu.depth);
    assert!(md < 2e-3, "{what}: mean |depth diff| {md}");
    let mm = gpu
        .depth_median
        .iter()
        .zip(&cpu.depth_median)
        .filter(|(a, b)| (*a - *b).abs() > 1e-3)
        .count();
    assert!(
        mm * 200 <= gpu.depth_median.len(),
        "{what}: {mm} median depths differ"
    );
}

#[test]
fn gpu_matches_reference_on_random_scenes() {
    let ctx = gpu();
    let mut r = SplatRenderer::new(&ctx);
    for (seed, degree, n) in [(1u64, 0u32, 300usize), (2, 1, 2000), (3, 3, 5000)] {
        let g = random_scene(n, degree, seed);
        let scene = r.upload(&g).unwrap();
        let cams = [
            look_at(Vec3::new(0.0, -4.0, 1.0), Vec3::ZERO, 96, 64, 80.0),
            look_at(
                Vec3::new(3.0, 2.5, 2.0),
                Vec3::new(0.2, 0.0, 0.0),
                50,
                37,
                45.0,
            ),
        ];
        let s = RenderSettings {
            background: Vec3::new(0.1, 0.2, 0.3),
            ..Default::default()
        };
        let frames = r.render(&scene, &cams, &s, None).unwrap();
        for (cam, f) in cams.iter().zip(&frames) {
            let cpu = render_reference(&g, cam, &s);
            assert_close(
                f,
                &cpu,
                &format!("seed {seed} degree {degree} {}x{}", cam.width, cam.height),
            );
        }
    }
}

#[test]
fn a_batch_equals_one_camera_at_a_time_and_repeats_bit_identically() {
    let ctx = gpu();
    let mut r = SplatRenderer::new(&ctx);
    let g = random_scene(3000, 2, 7);
    let scene = r.upload(&g).unwrap();
    // 20 UAV cameras at AirSim's default size, circling the scene.
    let cams: Vec<_> = (0..20)
        .map(|i| {
            let a = i as f32 * std::f32::consts::TAU / 20.0;
            look_at(
                Vec3::new(4.0 * a.cos(), 4.0 * a.sin(), 1.5),
                Vec3::ZERO,
                256,
                144,
                128.0,
            )
        })
        .collect();
    let s = RenderSettings::default();
    let batch = r.render(&scene, &cams, &s, None).unwrap();
    assert_eq!(batch.len(), 20);
    for i in [0usize, 7, 19] {
        let single = r.render(&scene, &cams[i..=i], &s, None).unwrap();
        assert_eq!(
            single[0], batch[i],
            "camera {i}: batch and single render differ"
        );
    }
    let again = r.render(&scene, &cams, &s, None).unwrap();
    assert_eq!(again, batch, "repeat render is not bit-identical");
    assert_close(
        &batch[3],
        &render_reference(&g, &cams[3], &s),
        "batch camera 3",
    );
}

#[test]
fn cameras_of_different_sizes_share_a_batch() {
    // Tile grids of different shapes in one batch (each camera's tiles at its own offset, the raster grid the
    // largest one): every frame equals its single-camera render bit for bit.
    let ctx = gpu();
    let mut r = SplatRenderer::new(&ctx);
    let g = random_scene(1500, 1, 11);
    let scene = r.upload(&g).unwrap();
    let cams: Vec<_> = [(256u32, 144u32), (33, 17), (100, 200), (16, 16), (1, 1)]
        .iter()
        .enumerate()
        .map(|(i, &(w, h))| {
            let a = i as f32 * 1.3;
            look_at(
                Vec3::new(3.5 * a.cos(), 3.5 * a.sin(), 1.0),
                Vec3::ZERO,
                w,
                h,
                0.6 * w.max(h) as f32,
            )
        })
        .collect();
    let s = RenderSettings::default();
    let batch = r.render(&scene, &cams, &s, None).unwrap();
    for (i, cam) in cams.iter().enumerate() {
        let single = r
            .render(&scene, std::slice::from_ref(cam), &s, None)
            .unwrap();
        assert_eq!(
            single[0], batch[i],
            "camera {i} ({}x{})",
            cam.width, cam.height
        );
    }
    assert_close(
        &batch[2],
        &render_reference(&g, &cams[2], &s),
        "100x200 camera",
    );
}

#[test]
fn pixels_per_invocation_change_nothing_but_speed() {
    let ctx = gpu();
    let g = random_scene(2000, 2, 12);
    let cams: Vec<_> = (0..3)
        .map(|i| {
            let a = i as f32 * 2.0;
            look_at(
                Vec3::new(3.5 * a.cos(), 3.5 * a.sin(), 1.0),
                Vec3::ZERO,
                70,
                45,
                60.0,
            )
        })
        .collect();
    let s = RenderSettings::default();
    let frames = |rows| {
        let mut r = SplatRenderer::with_raster_rows(&ctx, rows);
        let scene = r.upload(&g).unwrap();
        r.render(&scene, &cams, &s, None).unwrap()
    };
    let one = frames(1);
    for rows in [2, 8, 16] {
        assert_eq!(frames(rows), one, "{rows} pixels per invocation");
    }
}

#[test]
fn a_batch_whose_intersections_overflow_a_binding_is_split() {
    // Large splats seen by four cameras: the batch's intersections exceed a lowered binding limit that each camera
    // alone (and the batch's per-pair buffers) still fits, so the batch is rendered in parts; frames do not change.
    let ctx = gpu();
    let mut g = random_scene(1000, 1, 13);
    for s in &mut g.log_scales {
        *s += Vec3::splat(1.5);
    }
    let cams: Vec<_> = (0..4)
        .map(|i| {
            let a = i as f32 * 1.6;
            look_at(
                Vec3::new(3.0 * a.cos(), 3.0 * a.sin(), 0.5),
                Vec3::ZERO,
                96,
                64,
                80.0,
            )
        })
        .collect();
    let s = RenderSettings::default();
    let mut whole = SplatRenderer::new(&ctx);
    let scene = whole.upload(&g).unwrap();
    let reference = whole.render(&scene, &cams, &s, None).unwrap();
    let per_camera: Vec<usize> = cams
        .iter()
        .map(|c| {
            let p = whole.inspect(&scene, std::slice::from_ref(c), &s).unwrap();
            p.intersections.len()
        })
        .collect();
    let total: usize = per_camera.iter().sum();
    let largest = *per_camera.iter().max().unwrap();
    // Key-value slots between the largest camera's and the batch's, in a limit that holds all pairs.
    let slots = (largest + total) / 2;
    let limit = (slots * 8) as u64;
    assert!(largest < slots && slots < total, "{per_camera:?}");
    assert!(
        limit >= (g.len() * cams.len() * 48) as u64,
        "the pairs must fit: {limit}"
    );
    let mut split = SplatRenderer::new(&ctx);
    split.set_binding_limit(limit);
    let scene = split.upload(&g).unwrap();
    assert_eq!(split.render(&scene, &cams, &s, None).unwrap(), reference);
}

#[test]
fn intersection_buffers_grow_when_a_frame_needs_more() {
    let ctx = gpu();
    let mut r = SplatRenderer::new(&ctx);
    // Big splats close to the camera cover many tiles each: far more than the first guess of 4 per splat.
    let mut g = random_scene(400, 0, 11);
    for s in &mut g.log_scales {
        *s = Vec3::splat(-0.7);
    }
    let scene = r.upload(&g).unwrap();
    let cam = look_at(Vec3::new(0.0, -2.5, 0.0), Vec3::ZERO, 320, 240, 200.0);
    let s = RenderSettings::default();
    let f = r.render(&scene, &[cam], &s, None).unwrap();
    assert_close(&f[0], &render_reference(&g, &cam, &s), "large splats");
}

#[test]
fn cameras_inside_or_facing_away_render_background() {
    let ctx = gpu();
    let mut r = SplatRenderer::new(&ctx);
    let g = random_scene(500, 0, 5);
    let scene = r.upload(&g).unwrap();
    let s = RenderSettings {
        background: Vec3::new(0.0, 1.0, 0.0),
        ..Default::default()
    };
    let away = look_at(
        Vec3::new(0.0, -5.0, 0.0),
        Vec3::new(0.0, -10.0, 0.0),
        40,
        30,
        30.0,
    );
    let f = r.render(&scene, &[away], &s, None).unwrap();
    assert!(f[0].rgb.iter().all(|c| *c == Vec3::new(0.0, 1.0, 0.0)));
    assert!(f[0].alpha.iter().all(|a| *a == 0.0));
    assert!(f[0].depth.iter().all(|d| *d == 0.0));
}

#[test]
fn bad_cameras_and_empty_scenes_are_errors() {
    let ctx = gpu();
    let mut r = SplatRenderer::new(&ctx);
    assert!(matches!(
        r.upload(&gaussians::Gaussians::with_degree(0)),
        Err(splat_render::RenderError::EmptyScene)
    ));
    let scene = r.upload(&random_scene(10, 0, 1)).unwrap();
    let mut cam = look_at(Vec3::new(0.0, -5.0, 0.0), Vec3::ZERO, 40, 30, 30.0);
    cam.fx = f32::NAN;
    let e = r
        .render(&scene, &[cam], &RenderSettings::default(), None)
        .unwrap_err();
    assert!(e.to_string().contains("fx"), "{e}");
    cam.fx = 30.0;
    cam.width = 0;
    let e = r
        .render(&scene, &[cam], &RenderSettings::default(), None)
        .unwrap_err();
    assert!(e.to_string().contains("0x30"), "{e}");
}

#[test]
fn chunked_splat_parameters_render_the_same() {
    let ctx = gpu();
    let g = random_scene(5000, 3, 21);
    let cam = look_at(Vec3::new(1.0, -4.0, 1.0), Vec3::ZERO, 64, 48, 60.0);
    let s = RenderSettings::default();
    let mut whole = SplatRenderer::new(&ctx);
    let scene = whole.upload(&g).unwrap();
    assert_eq!(scene.num_chunks(), 1);
    let a = whole.render(&scene, &[cam], &s, None).unwrap();
    let mut chunked = SplatRenderer::new(&ctx);
    // Degree 3 is 192 B of SH per splat: 192 KiB bindings hold 1024 splats, so 5000 splats take 5 chunks.
    chunked.set_binding_limit(192 << 10);
    let scene = chunked.upload(&g).unwrap();
    assert_eq!(scene.num_chunks(), 5);
    let b = chunked.render(&scene, &[cam], &s, None).unwrap();
    assert_eq!(a, b);
}

#[test]
fn a_render_for_backward_left_on_the_gpu_holds_the_same_frame() {
    let ctx = gpu();
    let g = random_scene(400, 1, 23);
    let cam = look_at(Vec3::new(1.0, -4.0, 1.0), Vec3::ZERO, 40, 30, 60.0);
    let s = RenderSettings::default();
    let mut r = SplatRenderer::new(&ctx);
    let scene = r.upload(&g).unwrap();
    let (frame, out) = r.render_for_backward(&scene, &cam, &s).unwrap();
    r.reclaim(out);
    let out = r.render_for_backward_on_gpu(&scene, &cam, &s).unwrap();
    assert_eq!(out.frame(&ctx).unwrap(), frame);
    assert!(frame.alpha.iter().any(|a| *a > 0.1));
}
