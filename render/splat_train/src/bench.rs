//! `swarmtwin bench train`: fixed-budget training runs whose figures compare with Brush on the same machine
//! (`shared/design/splatting.md` §7): the synthetic ring scene at 128×128 (24 views, 21 train / 3 held out, a
//! 1 600-point init, 600 steps) and the banana photos at ~200 px (1000 steps, seed 42).

use serde::Serialize;

use crate::config::TrainConfig;
use crate::error::TrainError;
use crate::synthetic;
use crate::trainer::{RunFiles, train};

#[derive(Debug, Clone, Serialize)]
pub struct TrainBench {
    pub scene: String,
    pub width: u32,
    pub height: u32,
    pub steps: u32,
    pub splats: usize,
    pub steps_per_second: f64,
    pub psnr_eval: f32,
    pub ssim_eval: f32,
    pub adapter: String,
    pub seconds: f64,
}

/// The synthetic scene at `size`² for `steps` steps (default densification: from step 100 every 100 steps, as
/// Brush's `--refine-every 100` run).
pub fn synthetic_run(
    device: crate::trainer::Device<'_>,
    size: u32,
    steps: u32,
    seed: u64,
) -> Result<TrainBench, TrainError> {
    let (data, init) = synthetic::dataset(device, 24, size, 8, 1600, 3, seed)?;
    let cfg = TrainConfig {
        steps,
        max_resolution: size,
        seed,
        sh_degree_interval: 200,
        ..Default::default()
    };
    let r = train(
        device,
        &cfg,
        &data,
        init,
        RunFiles {
            checkpoint: None,
            resume: None,
            stop_after: None,
            stop: None,
        },
        &mut |_| {},
    )?;
    let last = r.evaluations.last().cloned();
    Ok(TrainBench {
        scene: format!("synthetic ring {size}x{size}"),
        width: size,
        height: size,
        steps,
        splats: r.model.len(),
        steps_per_second: r.steps_run as f64 / r.seconds,
        psnr_eval: last.as_ref().map_or(f32::NAN, |e| e.held_out.psnr),
        ssim_eval: last.as_ref().map_or(f32::NAN, |e| e.held_out.ssim),
        adapter: r.adapter,
        seconds: r.seconds,
    })
}
