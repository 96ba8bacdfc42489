//! The GPU photometric loss against the CPU reference (`reference_loss`): value, L1, SSIM, MSE and the gradient
//! image within a stated tolerance, on renders of random scenes at sizes that do not fill whole workgroups; reruns
//! bit-identical; and the backward pass fed the GPU gradient equals the backward fed the reference's.

mod common;

use common::*;
use glam::Vec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use splat_render::reference_loss;
use splat_render::{ImageGradient, PhotometricLoss, RenderSettings, SplatBackward, SplatRenderer};

fn photo(w: u32, h: u32, seed: u64) -> Vec<Vec3> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..w * h)
        .map(|_| Vec3::new(rng.random(), rng.random(), rng.random()))
        .collect()
}

/// Read a gradient image back (through a backward pass would mix in other maths, so copy it directly).
fn gradient_pixels(r: &SplatRenderer, g: &ImageGradient) -> Vec<Vec3> {
    g.read(r.context())
        .unwrap()
        .iter()
        .map(|p| Vec3::new(p[0], p[1], p[2]))
        .collect()
}

#[test]
fn gpu_loss_matches_the_reference() {
    let ctx = gpu();
    let mut r = SplatRenderer::new(&ctx);
    let mut loss = PhotometricLoss::new(&r);
    for (w, h, lambda, seed) in [
        (37u32, 23u32, 0.2f32, 1u64),
        (64, 48, 0.0, 2),
        (50, 81, 1.0, 3),
    ] {
        let g = random_scene(400, 1, seed);
        let cam = look_at(Vec3::new(0.3, -3.5, 0.8), Vec3::ZERO, w, h, 40.0);
        let scene = r.upload(&g).unwrap();
        let settings = RenderSettings {
            background: Vec3::new(0.2, 0.3, 0.4),
            ..Default::default()
        };
        let (frame, out) = r.render_for_backward(&scene, &cam, &settings).unwrap();
        let y = photo(w, h, seed + 10);
        let (gpu, image) = loss.compute(&out, &y, lambda).unwrap();
        let cpu = reference_loss::photometric(&frame.rgb, &y, w as usize, h as usize, lambda);
        let at = format!("{w}x{h}, lambda {lambda}");
        assert!(
            (gpu.value - cpu.value).abs() < 1e-5,
            "{at}: value {} vs {}",
            gpu.value,
            cpu.value
        );
        assert!(
            (gpu.l1 - cpu.l1).abs() < 1e-5,
            "{at}: l1 {} vs {}",
            gpu.l1,
            cpu.l1
        );
        assert!(
            (gpu.ssim - cpu.ssim).abs() < 1e-5,
            "{at}: ssim {} vs {}",
            gpu.ssim,
            cpu.ssim
        );
        let psnr = reference_loss::psnr(&frame.rgb, &y);
        assert!(
            (gpu.psnr() - psnr).abs() < 1e-3,
            "{at}: psnr {} vs {psnr}",
            gpu.psnr()
        );
        // Gradient entries are O(1 / pixels): compare against the largest.
        let dl = gradient_pixels(&r, &image);
        let scale = cpu
            .grad
            .iter()
            .map(|v| v.abs().max_element())
            .fold(0.0, f32::max);
        let worst = dl
            .iter()
            .zip(&cpu.grad)
            .map(|(a, b)| (*a - *b).abs().max_element())
            .fold(0.0, f32::max);
        assert!(
            worst <= 1e-4 * scale,
            "{at}: gradient worst {worst:e} vs scale {scale:e}"
        );
        // Reruns are bit-identical.
        let (again, image2) = loss.compute(&out, &y, lambda).unwrap();
        assert_eq!(gpu, again);
        assert_eq!(dl, gradient_pixels(&r, &image2));
        r.reclaim(out);
    }
}

#[test]
fn backward_from_the_gpu_loss_equals_backward_from_the_reference_gradient() {
    let ctx = gpu();
    let mut r = SplatRenderer::new(&ctx);
    let back = SplatBackward::new(&r);
    let mut loss = PhotometricLoss::new(&r);
    let g = random_scene(500, 2, 7);
    let cam = look_at(Vec3::new(0.3, -3.5, 0.8), Vec3::ZERO, 48, 40, 40.0);
    let scene = r.upload(&g).unwrap();
    let (frame, out) = r
        .render_for_backward(&scene, &cam, &RenderSettings::default())
        .unwrap();
    let y = photo(48, 40, 8);
    let (_, image) = loss.compute(&out, &y, 0.2).unwrap();
    let on_gpu = back.backward(&scene, &out, &image).unwrap();
    let cpu = reference_loss::photometric(&frame.rgb, &y, 48, 40, 0.2);
    let uploaded = ImageGradient::from_pixels(&r, 48, 40, &cpu.grad).unwrap();
    let from_cpu = back.backward(&scene, &out, &uploaded).unwrap();
    let flat = |v: &[[f32; 4]]| v.iter().flatten().copied().collect::<Vec<f32>>();
    let (a, b) = (flat(&on_gpu.means_opacity), flat(&from_cpu.means_opacity));
    let scale = b.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max);
    assert!(
        worst <= 1e-3 * scale,
        "means/opacity gradients: worst {worst:e} vs scale {scale:e}"
    );
}

#[test]
fn the_loss_refuses_a_photo_of_another_size_or_a_bad_weight() {
    let ctx = gpu();
    let mut r = SplatRenderer::new(&ctx);
    let mut loss = PhotometricLoss::new(&r);
    let scene = r.upload(&random_scene(50, 0, 9)).unwrap();
    let cam = look_at(Vec3::new(0.3, -3.5, 0.8), Vec3::ZERO, 20, 10, 40.0);
    let (_, out) = r
        .render_for_backward(&scene, &cam, &RenderSettings::default())
        .unwrap();
    assert!(loss.compute(&out, &photo(10, 20, 1)[1..], 0.2).is_err());
    assert!(loss.compute(&out, &photo(20, 10, 1), 1.5).is_err());
}
