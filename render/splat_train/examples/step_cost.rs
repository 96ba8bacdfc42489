//! Where a training step's time goes on the current adapter, on a trained site, for both optimiser paths:
//! the CPU step (upload the model, forward, loss, backward with its read-back, Adam on the CPU) and the
//! GPU-resident step (forward, loss, backward left on the GPU, `splat_render::optim`).
//! `cargo run --release -p splat_train --example step_cost -- SITE [PX] [cpu|gpu] [DEGREE]`
//! (`cpu`: the CPU loss and an uploaded gradient instead of the GPU loss; DEGREE: the active SH degree, default
//! the splats' own)
use std::path::PathBuf;
use std::time::Instant;

use splat_render::optim::{LearningRates, OptimStep, Optimizer};
use splat_render::reference_optim::{AdamConsts, Regularisers};
use splat_render::{
    GpuContext, ImageGradient, PhotometricLoss, RenderOutput, RenderSettings, SplatBackward,
    SplatRenderer,
};
use splat_train::TrainConfig;
use splat_train::data::View;
use splat_train::model::Model;

const STEPS: usize = 30;
const WARM_UP: usize = 3;

/// The loss and its gradient image, on the GPU or the CPU.
fn loss(
    r: &SplatRenderer,
    l: &mut PhotometricLoss,
    out: &RenderOutput,
    v: &View,
    cpu: bool,
) -> ImageGradient {
    if cpu {
        let f = out.frame(r.context()).expect("frame");
        let w = (f.width as usize, f.height as usize);
        let l = splat_train::loss::photometric(&f.rgb, &v.pixels, w.0, w.1, 0.2);
        ImageGradient::from_pixels(r, f.width, f.height, &l.grad).expect("upload")
    } else {
        l.compute(out, &v.pixels, 0.2).expect("loss").1
    }
}

fn report(what: &str, names: &[&str], t: &[f64]) {
    let total: f64 = t.iter().sum();
    let parts: Vec<String> = names
        .iter()
        .zip(t)
        .map(|(n, v)| format!("{n} {:.1} ms", v * 1e3))
        .collect();
    println!(
        "{what}: {}, total {:.1} ms ({:.2} steps/s)",
        parts.join(", "),
        total * 1e3,
        1.0 / total
    );
}

fn main() {
    let mut args = std::env::args().skip(1);
    let site = PathBuf::from(args.next().expect("SITE"));
    let px: u32 = args.next().map(|s| s.parse().expect("PX")).unwrap_or(320);
    let cpu_loss = args.next().is_some_and(|s| s == "cpu");
    let degree: Option<u32> = args.next().map(|s| s.parse().expect("DEGREE"));
    let model = sparse_model::SparseModel::read(&site.join("sparse/0")).expect("model");
    let data = splat_train::data::load(&site.join("images"), &model, px, 8, 0).expect("images");
    let g = gaussians::read_ply(&site.join("splats.ply")).expect("splats.ply");
    let mut model = Model::new(g);
    let cfg = TrainConfig::default();
    let ctx = GpuContext::new().expect("adapter");
    let mut r = SplatRenderer::new(&ctx);
    let b = SplatBackward::new(&r);
    let opt = Optimizer::new(&r, &b);
    let mut l = PhotometricLoss::new(&r);
    let s = RenderSettings::default();
    let view = |k: usize| &data.train[k % data.train.len()];
    let add = |t: &mut [f64], k: usize, d: &[std::time::Duration]| {
        if k >= WARM_UP {
            for (a, d) in t.iter_mut().zip(d) {
                *a += d.as_secs_f64() / STEPS as f64;
            }
        }
    };
    println!(
        "{} splats (SH degree {} stored, {} active), {}x{}, {} loss",
        model.len(),
        model.splats.sh_degree,
        degree.unwrap_or(model.splats.sh_degree),
        data.train[0].camera.width,
        data.train[0].camera.height,
        if cpu_loss { "CPU" } else { "GPU" }
    );

    // The CPU step: the model uploaded at the active degree, gradients read back, Adam on the CPU.
    let degree = degree.unwrap_or(model.splats.sh_degree);
    let mut t = [0.0f64; 5];
    for k in 0..STEPS + WARM_UP {
        let v = view(k);
        let t0 = Instant::now();
        let scene = r.upload(&model.at_degree(degree)).expect("upload");
        let t1 = Instant::now();
        let out = r
            .render_for_backward_on_gpu(&scene, &v.camera, &s)
            .expect("render");
        let t2 = Instant::now();
        let dl = loss(&r, &mut l, &out, v, cpu_loss);
        let t3 = Instant::now();
        let grads = b.backward(&scene, &out, &dl).expect("backward");
        r.reclaim(out);
        let t4 = Instant::now();
        model.adam_step(&grads, degree, 1e-5, &cfg, k as u32 + 1);
        let t5 = Instant::now();
        add(&mut t, k, &[t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4]);
    }
    report(
        "CPU step",
        &["upload", "forward", "loss", "backward + read-back", "Adam"],
        &t,
    );

    // The GPU-resident step: uploaded once, Adam in place.
    let scene = r.upload(&model.splats).expect("upload");
    scene.set_active_degree(&ctx, degree).expect("degree");
    let n = model.len();
    let state = opt
        .state(&scene, &model.moments(), &vec![[0.0; 2]; n])
        .expect("state");
    let mut t = [0.0f64; 4];
    for k in 0..STEPS + WARM_UP {
        let v = view(k);
        let t1 = Instant::now();
        let out = r
            .render_for_backward_on_gpu(&scene, &v.camera, &s)
            .expect("render");
        let t2 = Instant::now();
        let dl = loss(&r, &mut l, &out, v, cpu_loss);
        let t3 = Instant::now();
        let grads = b.backward_on_gpu(&scene, &out, &dl).expect("backward");
        r.reclaim(out);
        // Wait for it here, so that its time is not counted in the optimiser step's.
        ctx.wait().expect("backward");
        let t4 = Instant::now();
        let step = OptimStep {
            lr: LearningRates {
                position: 1e-5,
                opacity: cfg.lr_opacity,
                scale: cfg.lr_scale,
                rotation: cfg.lr_rotation,
                sh0: cfg.lr_sh0,
                sh_rest: cfg.lr_sh_rest,
            },
            adam: AdamConsts::new(cfg.adam_beta1, cfg.adam_beta2, cfg.adam_eps, k as u32 + 1),
            regularisers: Regularisers::default(),
            accumulate_stats: true,
            noise_scale: 0.0,
        };
        opt.step(&scene, &state, &grads, &step, None).expect("step");
        let t5 = Instant::now();
        add(&mut t, k, &[t2 - t1, t3 - t2, t4 - t3, t5 - t4]);
    }
    report(
        "GPU step",
        &["forward", "loss", "backward", "Adam (GPU)"],
        &t,
    );
}
