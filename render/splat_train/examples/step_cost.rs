//! Where a training step's time goes on the current adapter, on a trained site: upload, forward (render for
//! backward), the CPU loss, backward. `cargo run --release -p splat_train --example step_cost -- SITE [PX] [cpu]`
//! (`cpu`: the CPU loss and an uploaded gradient instead of the GPU loss)
use std::path::PathBuf;
use std::time::Instant;

use splat_render::{GpuContext, RenderSettings, SplatBackward, SplatRenderer};

fn main() {
    let mut args = std::env::args().skip(1);
    let site = PathBuf::from(args.next().expect("SITE"));
    let px: u32 = args.next().map(|s| s.parse().expect("PX")).unwrap_or(320);
    let cpu_loss = args.next().is_some_and(|s| s == "cpu");
    let model = sparse_model::SparseModel::read(&site.join("sparse/0")).expect("model");
    let data = splat_train::data::load(&site.join("images"), &model, px, 8).expect("images");
    let g = gaussians::read_ply(&site.join("splats.ply")).expect("splats.ply");
    let g = splat_train::model::Model::new(g).at_degree(0);
    let ctx = GpuContext::new().expect("adapter");
    let mut r = SplatRenderer::new(&ctx);
    let b = SplatBackward::new(&r);
    let mut loss = splat_render::PhotometricLoss::new(&r);
    let s = RenderSettings::default();
    let mut t = [0.0f64; 4];
    let n = 30;
    for k in 0..n + 3 {
        let v = &data.train[k % data.train.len()];
        let t0 = Instant::now();
        let scene = r.upload(&g).expect("upload");
        let t1 = Instant::now();
        let (f, out) = r
            .render_for_backward(&scene, &v.camera, &s)
            .expect("render");
        let t2 = Instant::now();
        let (_, dl) = if cpu_loss {
            let l = splat_train::loss::photometric(
                &f.rgb,
                &v.pixels,
                f.width as usize,
                f.height as usize,
                0.2,
            );
            let dl = splat_render::ImageGradient::from_pixels(&r, f.width, f.height, &l.grad)
                .expect("upload");
            (l.value, dl)
        } else {
            let (l, dl) = loss.compute(&out, &v.pixels, 0.2).expect("loss");
            (l.value, dl)
        };
        let t3 = Instant::now();
        b.backward(&scene, &out, &dl).expect("backward");
        r.reclaim(out);
        let t4 = Instant::now();
        if k >= 3 {
            for (a, d) in t.iter_mut().zip([t1 - t0, t2 - t1, t3 - t2, t4 - t3]) {
                *a += d.as_secs_f64() / n as f64;
            }
        }
    }
    let total: f64 = t.iter().sum();
    println!(
        "{} splats, {}x{}, {} loss: upload {:.1} ms, forward {:.1} ms, loss {:.1} ms, backward {:.1} ms, total {:.1} ms ({:.2} steps/s)",
        g.len(),
        data.train[0].camera.width,
        data.train[0].camera.height,
        if cpu_loss { "CPU" } else { "GPU" },
        t[0] * 1e3,
        t[1] * 1e3,
        t[2] * 1e3,
        t[3] * 1e3,
        total * 1e3,
        1.0 / total
    );
}
