//! The GPU-resident optimiser step against `reference_optim` applied on the CPU: Adam on every group with the
//! regularisers, the densification statistics and the position noise, on a chunked scene at an active SH degree
//! below its stored one; bit-identical reruns; the first non-finite parameter named.

mod common;

use common::*;
use glam::{Quat, Vec3, Vec4};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use splat_render::optim::{AdamMoments, LearningRates, OptimStep, Optimizer};
use splat_render::reference_optim::{AdamConsts, Regularisers, adam_update, position_noise};
use splat_render::{
    GpuScene, ImageGradient, RenderSettings, SplatBackward, SplatRenderer, backward::SplatGrads,
};

const N: usize = 2500;

struct Fixture {
    g: gaussians::Gaussians,
    moments: AdamMoments,
    stats: Vec<[f32; 2]>,
    noise: Vec<[f32; 4]>,
    step: OptimStep,
}

fn fixture() -> Fixture {
    let mut g = random_scene(N, 3, 31);
    let mut rng = ChaCha8Rng::seed_from_u64(32);
    for s in &mut g.log_scales {
        *s += Vec3::splat(0.5);
    }
    // Half the splats nearly transparent, so the position noise moves them.
    for (i, o) in g.opacity_logits.iter_mut().enumerate() {
        if i % 2 == 0 {
            *o = -7.0;
        }
    }
    let k = g.coeffs_per_splat();
    let mut r = |s: f32| rng.random_range(-s..s);
    let mut moments = AdamMoments::zeros(N, k);
    for row in &mut moments.splat {
        for (j, v) in row.iter_mut().enumerate() {
            // m anywhere, v positive; the log-scale rows' fourth value is unused (0).
            *v = if j % 2 == 0 {
                [r(1e-3), r(1e-3), r(1e-3), r(1e-3)]
            } else {
                [r(1e-6).abs(), r(1e-6).abs(), r(1e-6).abs(), r(1e-6).abs()]
            };
            if j == 2 || j == 3 {
                v[3] = 0.0;
            }
        }
    }
    for (j, mv) in moments.sh.iter_mut().enumerate() {
        // Coefficients above degree 2 (inactive here) have never had a gradient: zero moments.
        if (j / 3) % k < 9 {
            *mv = [r(1e-3), r(1e-6).abs()];
        }
    }
    let stats = (0..N).map(|_| [r(1.0).abs(), 3.0]).collect();
    let noise = (0..N).map(|_| [r(2.0), r(2.0), r(2.0), 0.0]).collect();
    let step = OptimStep {
        lr: LearningRates {
            position: 1.6e-4,
            opacity: 5e-2,
            scale: 5e-3,
            rotation: 1e-3,
            sh0: 2.5e-3,
            sh_rest: 1.25e-4,
        },
        adam: AdamConsts::new(0.9, 0.999, 1e-15, 7),
        // Strong enough to be seen next to the loss gradients.
        regularisers: Regularisers {
            opacity: 50.0,
            scale: 50.0,
        },
        accumulate_stats: true,
        noise_scale: 1.0,
    };
    Fixture {
        g,
        moments,
        stats,
        noise,
        step,
    }
}

/// A scene in 3 chunks at active degree 2, its gradients on the GPU and read back.
fn scene_and_grads(
    r: &mut SplatRenderer,
    back: &SplatBackward,
    g: &gaussians::Gaussians,
) -> (GpuScene, splat_render::backward::GpuGrads, SplatGrads) {
    let ctx = r.context().clone();
    let scene = r.upload(g).unwrap();
    assert_eq!(scene.num_chunks(), 3);
    scene.set_active_degree(&ctx, 2).unwrap();
    let cam = look_at(Vec3::new(0.4, -3.5, 0.9), Vec3::ZERO, 48, 32, 40.0);
    let mut rng = ChaCha8Rng::seed_from_u64(33);
    let dl: Vec<Vec3> = (0..48 * 32)
        .map(|_| Vec3::new(rng.random(), rng.random(), rng.random()) - 0.5)
        .collect();
    let (_, out) = r
        .render_for_backward(&scene, &cam, &RenderSettings::default())
        .unwrap();
    let dl = ImageGradient::from_pixels(r, cam.width, cam.height, &dl).unwrap();
    let gpu = back.backward_on_gpu(&scene, &out, &dl).unwrap();
    let cpu = gpu.read(&ctx).unwrap();
    r.reclaim(out);
    (scene, gpu, cpu)
}

/// The step on the CPU: `reference_optim` in the kernel's order.
#[allow(clippy::needless_range_loop)] // one splat's rows of several arrays
fn reference_step(
    f: &Fixture,
    grads: &SplatGrads,
) -> (gaussians::Gaussians, AdamMoments, Vec<[f32; 2]>) {
    let (mut g, mut m, mut stats) = (f.g.clone(), f.moments.clone(), f.stats.clone());
    let s = &f.step;
    let (c, lr) = (&s.adam, &s.lr);
    let count = N as f32;
    let k = g.coeffs_per_splat();
    for i in 0..N {
        let mut gm = grads.means_opacity[i];
        let gs = grads.log_scales_grad2d[i];
        gm[3] += s.regularisers.opacity_grad(g.opacity_logits[i], count);
        let gls =
            Vec3::new(gs[0], gs[1], gs[2]) + s.regularisers.scale_grad(g.log_scales[i], count);
        let row = &mut m.splat[i];
        let mut p = [
            g.means[i].x,
            g.means[i].y,
            g.means[i].z,
            g.opacity_logits[i],
        ];
        let lrs = [lr.position, lr.position, lr.position, lr.opacity];
        for a in 0..4 {
            let (mm, vv) = row.split_at_mut(1);
            adam_update(&mut p[a], &mut mm[0][a], &mut vv[0][a], gm[a], lrs[a], c);
        }
        let mut ls = g.log_scales[i].to_array();
        for a in 0..3 {
            let (mm, vv) = row.split_at_mut(3);
            adam_update(
                &mut ls[a],
                &mut mm[2][a],
                &mut vv[0][a],
                gls[a],
                lr.scale,
                c,
            );
        }
        let q0 = g.rotations[i];
        let mut q = [q0.w, q0.x, q0.y, q0.z];
        for a in 0..4 {
            let (mm, vv) = row.split_at_mut(5);
            adam_update(
                &mut q[a],
                &mut mm[4][a],
                &mut vv[0][a],
                grads.rotations[i][a],
                lr.rotation,
                c,
            );
        }
        for j in 0..k * 3 {
            let at = i * k * 3 + j;
            let lr_j = if j < 3 { lr.sh0 } else { lr.sh_rest };
            let [mut mm, mut vv] = m.sh[at];
            adam_update(
                &mut g.sh[i * k + j / 3][j % 3],
                &mut mm,
                &mut vv,
                grads.sh[at],
                lr_j,
                c,
            );
            m.sh[at] = [mm, vv];
        }
        if gs[3] > 0.0 {
            stats[i][0] += gs[3];
            stats[i][1] += 1.0;
        }
        let rot = Quat::from_xyzw(q[1], q[2], q[3], q[0]);
        let eps = Vec4::from(f.noise[i]).truncate();
        let offset = position_noise(Vec3::from(ls), rot, p[3], eps, s.noise_scale);
        g.means[i] = Vec3::new(p[0], p[1], p[2]) + offset;
        g.opacity_logits[i] = p[3];
        g.log_scales[i] = Vec3::from(ls);
        g.rotations[i] = rot;
    }
    (g, m, stats)
}

fn flat(g: &gaussians::Gaussians) -> Vec<(&'static str, f32)> {
    let mut v = Vec::new();
    for i in 0..g.len() {
        v.extend(g.means[i].to_array().map(|x| ("means", x)));
        v.push(("opacities", g.opacity_logits[i]));
        v.extend(g.log_scales[i].to_array().map(|x| ("log_scales", x)));
        let q = g.rotations[i];
        v.extend([q.w, q.x, q.y, q.z].map(|x| ("rotations", x)));
    }
    v.extend(g.sh.iter().flatten().map(|x| ("sh", *x)));
    v
}

/// |GPU − CPU| within `rel` of the CPU value plus `abs` (f32 rounding of the same expressions).
fn assert_close(what: &str, gpu: &[f32], cpu: &[f32], rel: f32, abs: f32) {
    assert_eq!(gpu.len(), cpu.len(), "{what}: lengths");
    for (i, (a, b)) in gpu.iter().zip(cpu).enumerate() {
        assert!(
            (a - b).abs() <= rel * b.abs() + abs,
            "{what}[{i}]: GPU {a} vs CPU {b}"
        );
    }
}

#[test]
fn the_gpu_step_matches_the_reference_step() {
    let ctx = gpu();
    let mut r = SplatRenderer::new(&ctx);
    // Degree 3 is 192 B of SH per splat: 192 KiB bindings hold 1024 splats, so 2500 splats take 3 chunks.
    r.set_binding_limit(192 << 10);
    let back = SplatBackward::new(&r);
    let opt = Optimizer::new(&r, &back);
    let f = fixture();
    let (scene, gpu_grads, grads) = scene_and_grads(&mut r, &back, &f.g);
    // At active degree 2 the coefficients 9..16 get no gradient; the lower ones do.
    let k = 16;
    assert!((0..N).all(|i| {
        grads.sh[i * k * 3 + 27..(i + 1) * k * 3]
            .iter()
            .all(|v| *v == 0.0)
    }));
    assert!(grads.sh.iter().any(|v| *v != 0.0));

    let state = opt.state(&scene, &f.moments, &f.stats).unwrap();
    let bad = opt
        .step(&scene, &state, &gpu_grads, &f.step, Some(&f.noise))
        .unwrap();
    assert_eq!(bad, None);
    let got = scene.download(&ctx).unwrap();
    let (got_m, got_stats) = state.download(&ctx).unwrap();
    let (want, want_m, want_stats) = reference_step(&f, &grads);

    let (gv, wv) = (flat(&got), flat(&want));
    for group in ["means", "opacities", "log_scales", "rotations", "sh"] {
        let pick = |v: &[(&str, f32)]| -> Vec<f32> {
            v.iter()
                .filter(|(g, _)| *g == group)
                .map(|(_, x)| *x)
                .collect()
        };
        // The noise (in the means) goes through exp(100 x) in its gate: GPU exp is good to a few ulp of its
        // argument, so the means get an absolute allowance of the noise's size (~6e-3) times 3e-4.
        let abs = if group == "means" { 2e-6 } else { 1e-7 };
        assert_close(group, &pick(&gv), &pick(&wv), 1e-5, abs);
    }
    let rows =
        |m: &AdamMoments| -> Vec<f32> { m.splat.iter().flatten().flatten().copied().collect() };
    // The scale regulariser's gradient goes through exp on the GPU too (a few ulp): 1e-4 relative.
    assert_close("moments", &rows(&got_m), &rows(&want_m), 1e-4, 1e-12);
    let sh = |m: &AdamMoments| -> Vec<f32> { m.sh.iter().flatten().copied().collect() };
    assert_close("SH moments", &sh(&got_m), &sh(&want_m), 1e-5, 1e-12);
    let st = |s: &[[f32; 2]]| -> Vec<f32> { s.iter().flatten().copied().collect() };
    assert_close("statistics", &st(&got_stats), &st(&want_stats), 1e-6, 0.0);
    // The noise moved the transparent splats and left the opaque ones.
    let moved = |i: usize| (got.means[i] - f.g.means[i]).length();
    let noisy = (0..N).step_by(2).filter(|&i| moved(i) > 1e-4).count();
    assert!(noisy > N / 4, "{noisy} transparent splats moved");

    // The same inputs again: bit-identical.
    let (scene2, gpu_grads2, _) = scene_and_grads(&mut r, &back, &f.g);
    let state2 = opt.state(&scene2, &f.moments, &f.stats).unwrap();
    opt.step(&scene2, &state2, &gpu_grads2, &f.step, Some(&f.noise))
        .unwrap();
    assert_eq!(scene2.download(&ctx).unwrap(), got);
    assert_eq!(state2.download(&ctx).unwrap(), (got_m, got_stats));
}

#[test]
fn a_non_finite_result_is_named_and_misfits_are_refused() {
    let ctx = gpu();
    let mut r = SplatRenderer::new(&ctx);
    r.set_binding_limit(192 << 10);
    let back = SplatBackward::new(&r);
    let opt = Optimizer::new(&r, &back);
    let mut f = fixture();
    f.step.noise_scale = 0.0;
    // A negative second moment makes sqrt(v) NaN: splat 1234's log-scale, and (later) splat 2000's mean.
    f.moments.splat[1234][3] = [-1.0; 4];
    f.moments.splat[2000][1] = [-1.0; 4];
    let (scene, gpu_grads, _) = scene_and_grads(&mut r, &back, &f.g);
    let state = opt.state(&scene, &f.moments, &f.stats).unwrap();
    let bad = opt
        .step(&scene, &state, &gpu_grads, &f.step, Some(&f.noise))
        .unwrap();
    assert_eq!(bad, Some((1234, "log_scales")));
    // An SH value (from the per-value kernel) of an earlier splat comes first.
    f.moments.sh[77 * 48 + 5] = [0.0, -1.0];
    let (scene, gpu_grads, _) = scene_and_grads(&mut r, &back, &f.g);
    let state = opt.state(&scene, &f.moments, &f.stats).unwrap();
    let bad = opt
        .step(&scene, &state, &gpu_grads, &f.step, Some(&f.noise))
        .unwrap();
    assert_eq!(bad, Some((77, "sh")));
    // Noise without draws, or state of another size, is refused.
    f.step.noise_scale = 1.0;
    assert!(opt.step(&scene, &state, &gpu_grads, &f.step, None).is_err());
    assert!(
        opt.state(&scene, &AdamMoments::zeros(N - 1, 16), &f.stats)
            .is_err()
    );
}
