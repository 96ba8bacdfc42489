//! The native CPU renderer gives the f32 reference's frames (same projection and cut-offs; only its polynomial
//! `exp` differs, by < 3e-7 relative), on random scenes, a trained scene and the demo site, with meshes and several
//! camera sizes in one batch; its frames do not depend on the thread count; it agrees with the GPU passes.

mod common;

use std::path::Path;

use common::*;
use glam::Vec3;
use splat_render::cpu::{CpuRenderer, mesh_layer};
use splat_render::reference::render_reference_with_mesh;
use splat_render::{
    Camera, Frame, MeshScene, RenderError, RenderSettings, SplatRenderer, TriangleMesh, bench,
};

/// Per-pixel agreement: colour and opacity within `tol`, depth within `tol` relative, the median depth equal on
/// all but `median_share` of the pixels (a pixel whose opacity crosses ½ within rounding may pick the next splat).
fn assert_close(got: &Frame, want: &Frame, tol: f32, what: &str) {
    assert_eq!((got.width, got.height), (want.width, want.height), "{what}");
    let flat = |f: &Frame| f.rgb.iter().flat_map(|c| c.to_array()).collect::<Vec<_>>();
    let rgb = max_abs(&flat(got), &flat(want));
    let alpha = max_abs(&got.alpha, &want.alpha);
    let depth = got
        .depth
        .iter()
        .zip(&want.depth)
        .map(|(a, b)| (a - b).abs() / b.abs().max(1.0))
        .fold(0.0, f32::max);
    let median_off = got
        .depth_median
        .iter()
        .zip(&want.depth_median)
        .filter(|(a, b)| (*a - *b).abs() > 1e-5 * b.abs().max(1.0))
        .count();
    let n = want.rgb.len();
    assert!(
        rgb <= tol && alpha <= tol && depth <= tol && median_off * 1000 <= n,
        "{what}: rgb {rgb}, alpha {alpha}, depth {depth}, median differs at {median_off} of {n} pixels"
    );
}

fn settings() -> RenderSettings {
    RenderSettings {
        background: Vec3::new(0.2, 0.3, 0.4),
        ..Default::default()
    }
}

/// Cameras of several sizes (tile multiples and not) around the 2 m cube of `random_scene`.
fn mixed_cameras() -> Vec<Camera> {
    vec![
        look_at(Vec3::new(0.0, -4.0, 0.5), Vec3::ZERO, 64, 48, 60.0),
        look_at(Vec3::new(3.0, -3.0, 1.0), Vec3::ZERO, 100, 37, 80.0),
        look_at(Vec3::new(-2.5, 2.0, -1.0), Vec3::ZERO, 256, 144, 200.0),
        look_at(Vec3::new(0.3, 0.2, 3.5), Vec3::ZERO, 17, 129, 40.0),
    ]
}

#[test]
fn random_scenes_match_the_reference_per_pixel() {
    let cams = mixed_cameras();
    let s = settings();
    for (seed, degree) in [(1, 0), (2, 1), (3, 3)] {
        let g = random_scene(3000, degree, seed);
        let frames = CpuRenderer::new().render(&g, &cams, &s, &[]).unwrap();
        assert_eq!(frames.len(), cams.len());
        for (k, (f, cam)) in frames.iter().zip(&cams).enumerate() {
            let want = render_reference_with_mesh(&g, cam, &s, None);
            assert_close(f, &want, 2e-5, &format!("seed {seed}, camera {k}"));
        }
    }
}

fn bodies() -> Vec<TriangleMesh> {
    vec![
        TriangleMesh::octahedron(Vec3::new(0.2, -0.3, 0.1), 0.4, Vec3::new(0.9, 0.1, 0.1)),
        TriangleMesh::cuboid(
            Vec3::new(-1.5, 0.5, -0.4),
            Vec3::new(-0.5, 1.2, 0.6),
            Vec3::new(0.1, 0.2, 0.8),
        ),
    ]
}

#[test]
fn meshes_match_the_reference_given_the_same_mesh_layer() {
    let g = random_scene(2000, 2, 7);
    let cams = mixed_cameras();
    let s = settings();
    let meshes = bodies();
    let frames = CpuRenderer::new().render(&g, &cams, &s, &meshes).unwrap();
    let mut covered = 0;
    for (k, (f, cam)) in frames.iter().zip(&cams).enumerate() {
        let layer = mesh_layer(cam, &meshes, s.near);
        covered += layer.as_ref().map_or(0, |l| l.iter().flatten().count());
        let want = render_reference_with_mesh(&g, cam, &s, layer.as_deref());
        assert_close(f, &want, 2e-5, &format!("camera {k}"));
    }
    assert!(covered > 500, "the meshes are in view ({covered} pixels)");
}

#[test]
fn prior_frames_are_the_renders_without_meshes() {
    let g = random_scene(2000, 1, 8);
    let cams = mixed_cameras();
    let s = settings();
    let r = CpuRenderer::new();
    let pairs = r.render_with_prior(&g, &cams, &s, &bodies()).unwrap();
    let with = r.render(&g, &cams, &s, &bodies()).unwrap();
    let without = r.render(&g, &cams, &s, &[]).unwrap();
    for (k, (a, b)) in pairs.iter().enumerate() {
        assert_eq!(a, &with[k], "camera {k} with meshes");
        assert_eq!(b, &without[k], "camera {k} without");
    }
    assert_ne!(pairs[0].0, pairs[0].1, "the meshes show");
}

#[test]
fn frames_are_bit_identical_across_reruns_and_thread_counts() {
    let g = random_scene(4000, 3, 9);
    let cams = mixed_cameras();
    let s = settings();
    let render = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| CpuRenderer::new().render_with_prior(&g, &cams, &s, &bodies()))
            .unwrap()
    };
    let one = render(1);
    assert_eq!(one, render(1), "rerun");
    assert_eq!(one, render(3), "3 threads");
    assert_eq!(one, render(8), "8 threads");
}

#[test]
fn the_cpu_and_gpu_paths_agree() {
    let ctx = gpu();
    let g = random_scene(3000, 3, 10);
    let cams = mixed_cameras();
    let s = settings();
    let meshes = bodies();
    let mut gpu_r = SplatRenderer::new(&ctx);
    let scene = gpu_r.upload(&g).unwrap();
    let gpu_frames = gpu_r
        .render(&scene, &cams, &s, Some(&MeshScene::new(&ctx, &meshes)))
        .unwrap();
    let cpu_frames = CpuRenderer::new().render(&g, &cams, &s, &meshes).unwrap();
    for (k, (c, w)) in cpu_frames.iter().zip(&gpu_frames).enumerate() {
        // Pixels on mesh edges may fall to either side (rasterisation rules differ); elsewhere the frames agree to
        // f32 rounding (the GPU projects in f32, the CPU through the f64 reference projection).
        let differing = c
            .rgb
            .iter()
            .zip(&w.rgb)
            .filter(|(a, b)| (**a - **b).abs().max_element() > 2e-3)
            .count();
        assert!(
            differing * 100 <= c.rgb.len(),
            "camera {k}: {differing} of {} pixels differ",
            c.rgb.len()
        );
        let mean = mean_abs(
            &c.rgb.iter().flat_map(|v| v.to_array()).collect::<Vec<_>>(),
            &w.rgb.iter().flat_map(|v| v.to_array()).collect::<Vec<_>>(),
        );
        assert!(mean < 2e-3, "camera {k}: mean difference {mean}");
    }
}

#[test]
fn a_trained_scene_matches_the_reference() {
    // Brush's banana splats (a real trained scene, shared/datasets), from its COLMAP cameras at 200 px.
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/datasets/banana_brush");
    let g = gaussians::read_ply(&root.join("splats.ply"))
        .expect("shared datasets beside the repository");
    let model = sparse_model::SparseModel::read(&root.join("sparse/0")).unwrap();
    let cams: Vec<Camera> = model
        .images_by_name()
        .into_iter()
        .step_by(7)
        .take(3)
        .map(|im| {
            let c = model.camera_of(im);
            let h = (200.0 * c.height as f64 / c.width as f64).round() as u32;
            Camera::from_colmap(im, c, 200, h)
        })
        .collect();
    let s = RenderSettings::default();
    let frames = CpuRenderer::new().render(&g, &cams, &s, &[]).unwrap();
    for (k, (f, cam)) in frames.iter().zip(&cams).enumerate() {
        let want = render_reference_with_mesh(&g, cam, &s, None);
        assert_close(f, &want, 1e-4, &format!("banana view {k}"));
    }
}

#[test]
fn the_demo_site_matches_the_reference_when_built() {
    // `make demo` builds it; a fresh clone's `make test` runs before any demo, so this one says so and passes.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../out/demo/site/splats.ply");
    if !path.exists() {
        eprintln!(
            "no demo site at {} (run `make demo`): skipped",
            path.display()
        );
        return;
    }
    let g = gaussians::read_ply(&path).unwrap();
    let cams = bench::site_cameras(&g, 4, 256, 144);
    let s = RenderSettings::default();
    let frames = CpuRenderer::new().render(&g, &cams, &s, &[]).unwrap();
    for (k, (f, cam)) in frames.iter().zip(&cams).enumerate() {
        let want = render_reference_with_mesh(&g, cam, &s, None);
        assert_close(f, &want, 1e-4, &format!("demo site camera {k}"));
    }
}

#[test]
fn bad_input_is_refused_with_the_gpu_paths_errors() {
    let g = random_scene(10, 0, 1);
    let r = CpuRenderer::new();
    let mut cam = mixed_cameras()[0];
    cam.width = 0;
    assert!(matches!(
        r.render(&g, &[cam], &settings(), &[]),
        Err(RenderError::BadCameraSize { index: 0, .. })
    ));
    let mut cam = mixed_cameras()[0];
    cam.fx = f32::NAN;
    assert!(matches!(
        r.render(&g, &[cam], &settings(), &[]),
        Err(RenderError::BadCamera { field: "fx", .. })
    ));
    let empty = gaussians::Gaussians::with_degree(0);
    assert!(matches!(
        r.render(&empty, &mixed_cameras(), &settings(), &[]),
        Err(RenderError::EmptyScene)
    ));
}

#[test]
fn auto_takes_the_cpu_path_on_a_cpu_adapter_and_both_paths_draw_the_same() {
    use splat_render::select::{RenderPath, RendererKind, SceneRenderer, resolve};
    let ctx = gpu();
    let (picked, why) = resolve(RendererKind::Auto).unwrap();
    let path = if picked.is_some() {
        RenderPath::Gpu
    } else {
        RenderPath::Cpu
    };
    let expected = if ctx.is_cpu() {
        RenderPath::Cpu
    } else {
        RenderPath::Gpu
    };
    assert_eq!(
        path,
        expected,
        "{why} (adapter {})",
        ctx.adapter_description()
    );
    assert!(why.contains("auto"), "{why}");
    let g = random_scene(2000, 2, 11);
    let cams = mixed_cameras();
    let s = settings();
    let fixed = vec![bodies().remove(1)];
    let mut frames = Vec::new();
    for kind in [RendererKind::Cpu, RendererKind::Gpu] {
        let mut r = SceneRenderer::new(kind, &g, fixed.clone()).unwrap();
        assert_eq!(r.path().to_string(), kind.to_string());
        frames.push(r.render_with_prior(&cams, &s, &bodies()[..1]).unwrap());
    }
    for (k, ((cw, cp), (gw, gp))) in frames[0].iter().zip(&frames[1]).enumerate() {
        for (c, g) in [(cw, gw), (cp, gp)] {
            let mean = mean_abs(
                &c.rgb.iter().flat_map(|v| v.to_array()).collect::<Vec<_>>(),
                &g.rgb.iter().flat_map(|v| v.to_array()).collect::<Vec<_>>(),
            );
            assert!(mean < 2e-3, "camera {k}: mean difference {mean}");
        }
        assert_ne!(
            cw, cp,
            "camera {k}: the meshes show in the observed frame only"
        );
    }
}
