//! The f64 reference backward against central finite differences, per parameter group, on the smooth variant of the
//! rasteriser (no hard cuts).

mod common;

use common::*;
use glam::{DVec3, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use splat_render::RenderSettings;
use splat_render::reference_backward::{Thresholds, backward_f64, render_f64};

fn loss(
    g: &gaussians::Gaussians,
    cam: &splat_render::Camera,
    s: &RenderSettings,
    w: &[DVec3],
) -> f64 {
    render_f64(g, cam, s, &Thresholds::smooth())
        .iter()
        .zip(w)
        .map(|(c, w)| c.dot(*w))
        .sum()
}

/// Central difference of the loss in one f32 parameter, using the step actually representable in f32.
fn fd(
    g: &gaussians::Gaussians,
    cam: &splat_render::Camera,
    s: &RenderSettings,
    w: &[DVec3],
    h: f32,
    set: impl Fn(&mut gaussians::Gaussians, f32),
    get: impl Fn(&gaussians::Gaussians) -> f32,
) -> f64 {
    let x = get(g);
    let (mut a, mut b) = (g.clone(), g.clone());
    set(&mut a, x + h);
    set(&mut b, x - h);
    let step = (get(&a) as f64) - (get(&b) as f64);
    (loss(&a, cam, s, w) - loss(&b, cam, s, w)) / step
}

fn check(name: &str, analytic: f64, numeric: f64) {
    let tol = 2e-3 * numeric.abs().max(analytic.abs()) + 1e-6;
    assert!(
        (analytic - numeric).abs() <= tol,
        "{name}: analytic {analytic:.8e} vs finite difference {numeric:.8e}"
    );
}

/// Every parameter group at SH degree 0, 2 and 3 (with view-dependent colour the means also get the gradient
/// through the viewing direction).
#[test]
fn every_parameter_group_matches_finite_differences() {
    for degree in [0u32, 2, 3] {
        check_degree(degree);
    }
}

fn check_degree(degree: u32) {
    let mut g = random_scene(6, degree, 9);
    let k = gaussians::sh::num_coeffs(degree);
    // Keep the splats in view, mid-sized and not too opaque (gradients reach every splat).
    for (i, m) in g.means.iter_mut().enumerate() {
        *m *= 0.5;
        g.log_scales[i] = Vec3::new(-1.6, -1.9, -2.2) + Vec3::splat(0.1 * i as f32);
        g.opacity_logits[i] = -0.5 + 0.3 * i as f32;
    }
    for c in g.sh.iter_mut().step_by(k) {
        *c = [0.8, 0.3, 0.5]; // DC well above the clamp
    }
    let cam = look_at(Vec3::new(0.3, -3.0, 0.8), Vec3::ZERO, 24, 20, 22.0);
    let s = RenderSettings {
        background: Vec3::new(0.2, 0.1, 0.3),
        ..Default::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let w: Vec<DVec3> = (0..24 * 20)
        .map(|_| {
            DVec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            )
        })
        .collect();
    let grads = backward_f64(&g, &cam, &s, &Thresholds::smooth(), &w);
    let h = 1e-3;
    for i in 0..g.len() {
        for a in 0..3 {
            if degree == 0 {
                let n = fd(
                    &g,
                    &cam,
                    &s,
                    &w,
                    h,
                    |g, x| g.means[i][a] = x,
                    |g| g.means[i][a],
                );
                check(&format!("mean[{i}][{a}]"), grads.means[i][a], n);
            }
            let n = fd(
                &g,
                &cam,
                &s,
                &w,
                h,
                |g, x| g.log_scales[i][a] = x,
                |g| g.log_scales[i][a],
            );
            check(&format!("log_scale[{i}][{a}]"), grads.log_scales[i][a], n);
        }
        let q = grads.rotations[i];
        for (a, analytic) in [q.x, q.y, q.z, q.w].into_iter().enumerate() {
            let set = move |g: &mut gaussians::Gaussians, x: f32| match a {
                0 => g.rotations[i].x = x,
                1 => g.rotations[i].y = x,
                2 => g.rotations[i].z = x,
                _ => g.rotations[i].w = x,
            };
            let get = move |g: &gaussians::Gaussians| match a {
                0 => g.rotations[i].x,
                1 => g.rotations[i].y,
                2 => g.rotations[i].z,
                _ => g.rotations[i].w,
            };
            check(
                &format!("rotation[{i}][{a}]"),
                analytic,
                fd(&g, &cam, &s, &w, h, set, get),
            );
        }
        let n = fd(
            &g,
            &cam,
            &s,
            &w,
            h,
            |g, x| g.opacity_logits[i] = x,
            |g| g.opacity_logits[i],
        );
        check(&format!("opacity[{i}]"), grads.opacity_logits[i], n);
        for j in [0usize, 1, 3, 5, 8, 10, 15].into_iter().filter(|&j| j < k) {
            for ch in 0..3 {
                let idx = i * k + j;
                let n = fd(
                    &g,
                    &cam,
                    &s,
                    &w,
                    h,
                    |g, x| g.sh[idx][ch] = x,
                    |g| g.sh[idx][ch],
                );
                check(&format!("sh[{i}][{j}][{ch}]"), grads.sh[idx][ch], n);
            }
        }
    }
}

#[test]
fn the_f64_forward_matches_the_f32_reference_renderer() {
    let g = random_scene(400, 1, 4);
    let cam = look_at(Vec3::new(0.0, -4.0, 1.0), Vec3::ZERO, 40, 30, 35.0);
    let s = RenderSettings::default();
    let a = render_f64(&g, &cam, &s, &Thresholds::RENDER);
    let b = splat_render::render_reference(&g, &cam, &s);
    let worst = a
        .iter()
        .zip(&b.rgb)
        .map(|(x, y)| (*x - y.as_dvec3()).abs().max_element())
        .fold(0.0, f64::max);
    assert!(worst < 1e-4, "worst channel difference {worst}");
}
