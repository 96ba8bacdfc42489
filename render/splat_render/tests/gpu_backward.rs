//! The GPU backward pass against the f64 reference backward (with the renderer's thresholds), and determinism.

mod common;

use common::*;
use glam::{DVec3, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use splat_render::RenderSettings;
use splat_render::backward::SplatGrads;
use splat_render::reference_backward::{Grads, Thresholds, backward_f64};
use splat_render::{Camera, ImageGradient, SplatBackward, SplatRenderer};

fn setup(n: usize, degree: u32, seed: u64) -> (gaussians::Gaussians, Camera, Vec<Vec3>) {
    let mut g = random_scene(n, degree, seed);
    for s in &mut g.log_scales {
        *s += Vec3::splat(0.5);
    }
    let cam = look_at(Vec3::new(0.4, -3.5, 0.9), Vec3::ZERO, 56, 40, 40.0);
    let mut rng = ChaCha8Rng::seed_from_u64(seed + 100);
    let dl = (0..56 * 40)
        .map(|_| {
            Vec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            )
        })
        .collect();
    (g, cam, dl)
}

/// |a − b| within `rel` of the group's largest magnitude (per-group scale, so tiny entries compare loosely).
fn close(name: &str, gpu: &[f64], cpu: &[f64], rel: f64) {
    let scale = cpu.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-12);
    let worst = gpu
        .iter()
        .zip(cpu)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let mean = gpu.iter().zip(cpu).map(|(a, b)| (a - b).abs()).sum::<f64>() / gpu.len() as f64;
    assert!(
        worst <= rel * scale,
        "{name}: worst |gpu - cpu| {worst:.3e} vs scale {scale:.3e} (mean {mean:.3e})"
    );
}

/// The NDC screen-gradient norm densification uses, per splat, for the 56 x 40 camera of `setup`.
fn ndc_norms(g: &Grads) -> Vec<f64> {
    g.mean2d
        .iter()
        .map(|m| (m * glam::DVec2::new(28.0, 20.0)).length())
        .collect()
}

/// Columns `range` of each vec4, as f64.
fn flat4(v: &[[f32; 4]], range: std::ops::Range<usize>) -> Vec<f64> {
    v.iter()
        .flat_map(|x| {
            x[range.clone()]
                .iter()
                .map(|&y| y as f64)
                .collect::<Vec<_>>()
        })
        .collect()
}

/// Every parameter group of the GPU's gradients against a reference's, within `rel` of each group's largest.
fn close_grads(what: &str, gg: &SplatGrads, cpu: &Grads, rel: f64) {
    let group = |name: &str| format!("{what}: {name}");
    let v3 = |v: &[DVec3]| v.iter().flat_map(|x| x.to_array()).collect::<Vec<_>>();
    close(
        &group("means"),
        &flat4(&gg.means_opacity, 0..3),
        &v3(&cpu.means),
        rel,
    );
    close(
        &group("opacity"),
        &flat4(&gg.means_opacity, 3..4),
        &cpu.opacity_logits,
        rel,
    );
    close(
        &group("log_scales"),
        &flat4(&gg.log_scales_grad2d, 0..3),
        &v3(&cpu.log_scales),
        rel,
    );
    let q: Vec<f64> = cpu
        .rotations
        .iter()
        .flat_map(|q| [q.w, q.x, q.y, q.z])
        .collect();
    close(&group("rotations"), &flat4(&gg.rotations, 0..4), &q, rel);
    let sh: Vec<f64> = gg.sh.iter().map(|&v| v as f64).collect();
    close(
        &group("sh"),
        &sh,
        &cpu.sh.iter().flat_map(|c| *c).collect::<Vec<_>>(),
        rel,
    );
}

#[test]
fn gpu_gradients_match_the_reference_backward() {
    let ctx = gpu();
    let mut r = SplatRenderer::new(&ctx);
    let back = SplatBackward::new(&r);
    for (n, degree, seed) in [(200usize, 0u32, 1u64), (600, 1, 2), (300, 3, 3)] {
        let (g, cam, dl) = setup(n, degree, seed);
        let s = RenderSettings {
            background: Vec3::new(0.3, 0.2, 0.1),
            ..Default::default()
        };
        let scene = r.upload(&g).unwrap();
        let (_, out) = r.render_for_backward(&scene, &cam, &s).unwrap();
        let image = ImageGradient::from_pixels(&r, cam.width, cam.height, &dl).unwrap();
        let gg = back.backward(&scene, &out, &image).unwrap();
        r.reclaim(out);
        let dl64: Vec<DVec3> = dl.iter().map(|v| v.as_dvec3()).collect();
        let cpu = backward_f64(&g, &cam, &s, &Thresholds::RENDER, &dl64);
        let what = |w: &str| format!("{w} (n {n}, degree {degree})");
        close_grads(&what("backward"), &gg, &cpu, 2e-3);
        // The NDC screen gradient norm densification uses.
        let ndc = ndc_norms(&cpu);
        close(
            &what("grad2d"),
            &flat4(&gg.log_scales_grad2d, 3..4),
            &ndc,
            2e-3,
        );
    }
}

#[test]
fn gradients_repeat_bit_identically_and_check_their_render() {
    let ctx = gpu();
    let mut r = SplatRenderer::new(&ctx);
    let back = SplatBackward::new(&r);
    let (g, cam, dl) = setup(800, 2, 5);
    let s = RenderSettings::default();
    let scene = r.upload(&g).unwrap();
    let (_, first) = r.render_for_backward(&scene, &cam, &s).unwrap();
    let dl_image = ImageGradient::from_pixels(&r, cam.width, cam.height, &dl).unwrap();
    let a = back.backward(&scene, &first, &dl_image).unwrap();
    // A render in between (other cameras, other buffers) leaves `first` intact.
    r.render(&scene, &[cam, cam], &s, None).unwrap();
    let again = back.backward(&scene, &first, &dl_image).unwrap();
    r.reclaim(first);
    let (_, second) = r.render_for_backward(&scene, &cam, &s).unwrap();
    let b = back.backward(&scene, &second, &dl_image).unwrap();
    assert_eq!(a, again);
    assert_eq!(a, b);
    // A gradient image of the wrong size, or another scene, is refused.
    assert!(ImageGradient::from_pixels(&r, cam.width, cam.height, &dl[1..]).is_err());
    let narrow =
        ImageGradient::from_pixels(&r, cam.width - 1, cam.height, &dl[cam.height as usize..])
            .unwrap();
    assert!(back.backward(&scene, &second, &narrow).is_err());
    let other = r.upload(&setup(20, 2, 6).0).unwrap();
    assert!(back.backward(&other, &second, &dl_image).is_err());
}

#[test]
fn each_backward_pass_matches_its_reference() {
    // rasterize_backward + reduce_grads against the reference rasteriser's backward (per splat, screen space);
    // project_backward against the reference projection backward fed the GPU's own screen gradients, so each
    // pass is checked on its own inputs.
    use splat_render::reference_backward::{
        ScreenGrads, project_backward_f64, rasterize_backward_f64,
    };
    let ctx = gpu();
    let mut r = SplatRenderer::new(&ctx);
    let back = SplatBackward::new(&r);
    for (n, degree, seed) in [(300usize, 0u32, 11u64), (500, 2, 12)] {
        let (g, cam, dl) = setup(n, degree, seed);
        let s = RenderSettings {
            background: Vec3::new(0.1, 0.3, 0.2),
            ..Default::default()
        };
        let scene = r.upload(&g).unwrap();
        let (_, out) = r.render_for_backward(&scene, &cam, &s).unwrap();
        let image = ImageGradient::from_pixels(&r, cam.width, cam.height, &dl).unwrap();
        let (gg, screen) = back
            .backward_with_screen_grads(&scene, &out, &image)
            .unwrap();
        r.reclaim(out);
        let dl64: Vec<DVec3> = dl.iter().map(|v| v.as_dvec3()).collect();
        let cpu = rasterize_backward_f64(&g, &cam, &s, &Thresholds::RENDER, &dl64);
        let what = |w: &str| format!("{w} (n {n}, degree {degree})");
        let gpu_of = |f: &dyn Fn(&[[f32; 4]; 3]) -> Vec<f32>| -> Vec<f64> {
            screen.iter().flat_map(f).map(|v| v as f64).collect()
        };
        close(
            &what("rasterize_backward: mean2d"),
            &gpu_of(&|p| vec![p[0][0], p[0][1]]),
            &cpu.mean2d
                .iter()
                .flat_map(|v| v.to_array())
                .collect::<Vec<_>>(),
            2e-3,
        );
        close(
            &what("rasterize_backward: conic"),
            &gpu_of(&|p| vec![p[0][2], p[0][3], p[1][0]]),
            &cpu.conic
                .iter()
                .flat_map(|v| v.to_array())
                .collect::<Vec<_>>(),
            2e-3,
        );
        close(
            &what("rasterize_backward: opacity"),
            &gpu_of(&|p| vec![p[1][1]]),
            &cpu.opacity,
            2e-3,
        );
        close(
            &what("rasterize_backward: colour"),
            &gpu_of(&|p| vec![p[2][0], p[2][1], p[2][2]]),
            &cpu.colour
                .iter()
                .flat_map(|v| v.to_array())
                .collect::<Vec<_>>(),
            2e-3,
        );
        // project_backward on the GPU's screen gradients.
        let fed = ScreenGrads {
            mean2d: screen
                .iter()
                .map(|p| glam::DVec2::new(p[0][0] as f64, p[0][1] as f64))
                .collect(),
            conic: screen
                .iter()
                .map(|p| DVec3::new(p[0][2] as f64, p[0][3] as f64, p[1][0] as f64))
                .collect(),
            opacity: screen.iter().map(|p| p[1][1] as f64).collect(),
            colour: screen
                .iter()
                .map(|p| DVec3::new(p[2][0] as f64, p[2][1] as f64, p[2][2] as f64))
                .collect(),
        };
        let proj = project_backward_f64(&g, &cam, &s, &fed);
        close_grads(&what("project_backward"), &gg, &proj, 1e-4);
    }
}

#[test]
fn chunked_parameters_give_the_same_gradients() {
    // SH gradients are chunked like the SH parameters, so the backward pass has no splat limit of its own below
    // the forward's: a scene split into chunks gets exactly the gradients of the same scene in one chunk.
    let ctx = gpu();
    let (g, cam, dl) = setup(3000, 3, 9);
    let s = RenderSettings::default();
    let mut whole = SplatRenderer::new(&ctx);
    let back = SplatBackward::new(&whole);
    let scene = whole.upload(&g).unwrap();
    assert_eq!(scene.num_chunks(), 1);
    let (_, out) = whole.render_for_backward(&scene, &cam, &s).unwrap();
    let dl_image = ImageGradient::from_pixels(&whole, cam.width, cam.height, &dl).unwrap();
    let a = back.backward(&scene, &out, &dl_image).unwrap();

    let mut chunked = SplatRenderer::new(&ctx);
    // Degree 3 is 192 B of SH per splat: 192 KiB bindings hold 1024 splats, so 3000 splats take 3 chunks.
    chunked.set_binding_limit(192 << 10);
    let back = SplatBackward::new(&chunked);
    let scene = chunked.upload(&g).unwrap();
    assert_eq!(scene.num_chunks(), 3);
    let (_, out) = chunked.render_for_backward(&scene, &cam, &s).unwrap();
    let dl_image = ImageGradient::from_pixels(&chunked, cam.width, cam.height, &dl).unwrap();
    let b = back.backward(&scene, &out, &dl_image).unwrap();
    assert_eq!(a.sh.len(), 3000 * 16 * 3);
    assert!(a.sh.iter().any(|v| *v != 0.0));
    assert_eq!(a, b);
}

#[test]
fn cpu_gradients_match_the_reference_backward() {
    // The CPU path's training backward (f32 tiles, then the reference projection backward) against the f64
    // reference, screen space and every parameter, with the same tolerance as the GPU's.
    use splat_render::CpuRenderer;
    use splat_render::reference_backward::rasterize_backward_f64;
    let r = CpuRenderer::new();
    for (n, degree, seed) in [
        (200usize, 0u32, 1u64),
        (600, 1, 2),
        (300, 3, 3),
        (500, 2, 12),
    ] {
        let (g, cam, dl) = setup(n, degree, seed);
        let s = RenderSettings {
            background: Vec3::new(0.3, 0.2, 0.1),
            ..Default::default()
        };
        let (frame, fwd) = r.render_for_backward(&g, &cam, &s).unwrap();
        assert_eq!(
            frame,
            r.render(&g, &[cam], &s, &[]).unwrap()[0],
            "the forward is the render"
        );
        let dl64: Vec<DVec3> = dl.iter().map(|v| v.as_dvec3()).collect();
        let what = |w: &str| format!("{w} (n {n}, degree {degree})");
        let screen = r.screen_backward(&g, &fwd, &dl).unwrap();
        let want = rasterize_backward_f64(&g, &cam, &s, &Thresholds::RENDER, &dl64);
        let v2 = |v: &[glam::DVec2]| v.iter().flat_map(|x| x.to_array()).collect::<Vec<_>>();
        let v3 = |v: &[DVec3]| v.iter().flat_map(|x| x.to_array()).collect::<Vec<_>>();
        close(
            &what("screen mean2d"),
            &v2(&screen.mean2d),
            &v2(&want.mean2d),
            2e-3,
        );
        close(
            &what("screen conic"),
            &v3(&screen.conic),
            &v3(&want.conic),
            2e-3,
        );
        close(
            &what("screen opacity"),
            &screen.opacity,
            &want.opacity,
            2e-3,
        );
        close(
            &what("screen colour"),
            &v3(&screen.colour),
            &v3(&want.colour),
            2e-3,
        );
        let grads = r.backward(&g, &fwd, &dl).unwrap();
        let cpu = backward_f64(&g, &cam, &s, &Thresholds::RENDER, &dl64);
        close_grads(&what("backward"), &grads, &cpu, 2e-3);
        let ndc = ndc_norms(&cpu);
        close(
            &what("grad2d"),
            &flat4(&grads.log_scales_grad2d, 3..4),
            &ndc,
            2e-3,
        );
    }
}

#[test]
fn cpu_gradients_are_bit_identical_across_reruns_and_thread_counts() {
    use splat_render::CpuRenderer;
    let (g, cam, dl) = setup(800, 2, 5);
    let s = RenderSettings::default();
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let r = CpuRenderer::new();
                let (_, fwd) = r.render_for_backward(&g, &cam, &s).unwrap();
                r.backward(&g, &fwd, &dl).unwrap()
            })
    };
    let one = run(1);
    assert_eq!(one, run(1));
    assert_eq!(one, run(2));
    assert_eq!(one, run(5));
    // A gradient image of the wrong size, or another scene, is refused.
    let r = CpuRenderer::new();
    let (_, fwd) = r.render_for_backward(&g, &cam, &s).unwrap();
    assert!(r.backward(&g, &fwd, &dl[1..]).is_err());
    assert!(r.backward(&setup(20, 2, 6).0, &fwd, &dl).is_err());
}
