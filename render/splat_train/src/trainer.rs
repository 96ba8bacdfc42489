//! The training loop, top to bottom: pick a view, render it (wgpu, or the native CPU renderer on the CPU path), the
//! photometric loss (GPU or CPU), backward (GPU, or the CPU renderer's), the optimiser step with the strategy's stages (regularisers, Adam, statistics, refine, noise:
//! `strategy/mod.rs`), evaluation, checkpoints. The optimiser step runs on the CPU ([`Model::adam_step`], the
//! scene uploaded every step) or GPU-resident ([`splat_render::optim`]: parameters and moments stay in GPU
//! buffers, the model is read back only for a refine, an evaluation or a checkpoint). Every random draw comes from a ChaCha stream
//! seeded by `(seed, step)` or `(seed, epoch)`, so a run resumed from a checkpoint continues exactly as the
//! uninterrupted run would.

use std::path::PathBuf;
use std::time::Instant;

use gaussians::Gaussians;
use glam::Vec3;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use splat_render::optim::{LearningRates, OptimState, OptimStep, Optimizer};
use splat_render::reference_optim::AdamConsts;
use splat_render::{
    CpuRenderer, Frame, GpuContext, GpuScene, ImageGradient, LossValue, PhotometricLoss,
    RenderError, RenderSettings, SplatBackward, SplatRenderer,
};

use crate::appearance::Appearance;
use crate::checkpoint;
use crate::config::{StrategyKind, TrainConfig};
use crate::data::{Dataset, View};
use crate::error::TrainError;
use crate::loss;
use crate::model::Model;
use crate::strategy::{
    self, DefaultStrategy, GradStats, McmcStrategy, RefineReport, StepInfo, Strategy,
};

/// Shown after every step (the CLI draws it as a progress bar).
#[derive(Debug, Clone, Copy)]
pub struct StepReport {
    pub step: u32,
    pub steps: u32,
    pub loss: f32,
    /// PSNR of this step's training view, dB.
    pub psnr: f32,
    pub splats: usize,
    pub steps_per_second: f32,
    pub refine: RefineReport,
}

/// Held-out quality at one step.
#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    pub step: u32,
    pub splats: usize,
    #[serde(flatten)]
    pub held_out: HeldOut,
}

/// Scores on the held-out views: the means over all of them and each view's.
#[derive(Debug, Clone, Serialize)]
pub struct HeldOut {
    pub psnr: f32,
    pub ssim: f32,
    pub views: Vec<ViewScore>,
}

/// One held-out view's scores; `interior`: inside the training cameras' footprint ([`crate::data::interior`]).
#[derive(Debug, Clone, Serialize)]
pub struct ViewScore {
    pub name: String,
    pub psnr: f32,
    pub ssim: f32,
    pub interior: bool,
}

impl HeldOut {
    /// Mean PSNR and SSIM over the interior views; `None` when there is none.
    pub fn interior(&self) -> Option<(f32, f32)> {
        let v: Vec<&ViewScore> = self.views.iter().filter(|v| v.interior).collect();
        (!v.is_empty()).then(|| {
            let n = v.len() as f32;
            (
                v.iter().map(|s| s.psnr).sum::<f32>() / n,
                v.iter().map(|s| s.ssim).sum::<f32>() / n,
            )
        })
    }
}

pub struct TrainResult {
    pub model: Model,
    pub evaluations: Vec<Evaluation>,
    /// Steps run in this process (a resumed run counts from its checkpoint).
    pub steps_run: u32,
    pub seconds: f64,
    pub adapter: String,
    pub final_loss: f32,
    /// The held-out renders of the last evaluation (same order as the dataset's eval views).
    pub eval_renders: Vec<Vec<Vec3>>,
    /// The model at the evaluation with the best held-out PSNR, when `keep_best` is on and it is not the last.
    pub best: Option<Best>,
}

/// The model at the best held-out evaluation, and its renders.
pub struct Best {
    pub step: u32,
    pub psnr: f32,
    pub splats: gaussians::Gaussians,
    pub renders: Vec<Vec<Vec3>>,
}

/// Where the loop saves checkpoints, and what it resumes from.
pub struct RunFiles {
    pub checkpoint: Option<PathBuf>,
    pub resume: Option<checkpoint::Checkpoint>,
    /// Stop after this step as if the process were killed there (tests of resuming).
    pub stop_after: Option<u32>,
    /// Asked after every step: `true` ends training with [`TrainError::Interrupted`] (Ctrl-C from the Python
    /// package); the last checkpoint stays for `--resume`.
    pub stop: Option<fn() -> bool>,
}

fn strategy(cfg: &TrainConfig) -> Box<dyn Strategy> {
    match cfg.strategy {
        StrategyKind::Default => Box::new(DefaultStrategy::new(cfg.densify.clone())),
        StrategyKind::Mcmc => Box::new(McmcStrategy::new(cfg.mcmc.clone())),
    }
}

fn settings(cfg: &TrainConfig) -> RenderSettings {
    RenderSettings {
        background: Vec3::from_array(cfg.background),
        ..Default::default()
    }
}

/// Where training rasterises: the wgpu passes on an adapter, or the native CPU renderer (its forward and backward;
/// the loss and the optimiser then run on the CPU too).
#[derive(Clone, Copy)]
pub enum Device<'a> {
    Gpu(&'a GpuContext),
    Cpu,
}

impl<'a> Device<'a> {
    /// The device of a resolved renderer (`splat_render::select::resolve`): its wgpu context, or the CPU path.
    pub fn of(ctx: Option<&'a GpuContext>) -> Self {
        ctx.map_or(Self::Cpu, Self::Gpu)
    }

    pub fn path(&self) -> splat_render::RenderPath {
        match self {
            Self::Gpu(_) => splat_render::RenderPath::Gpu,
            Self::Cpu => splat_render::RenderPath::Cpu,
        }
    }

    /// Which path and where, for reports.
    pub fn description(&self) -> String {
        match self {
            Self::Gpu(ctx) => ctx.adapter_description(),
            Self::Cpu => format!(
                "cpu (native renderer, {} threads)",
                rayon::current_num_threads()
            ),
        }
    }
}

/// A renderer on one of the two paths.
pub enum Raster {
    Gpu(Box<SplatRenderer>),
    Cpu(CpuRenderer),
}

impl Raster {
    pub fn new(device: Device<'_>) -> Self {
        match device {
            Device::Gpu(ctx) => Self::Gpu(Box::new(SplatRenderer::new(ctx))),
            Device::Cpu => Self::Cpu(CpuRenderer::new()),
        }
    }

    /// Render `g` from every camera.
    pub fn render(
        &mut self,
        g: &Gaussians,
        cameras: &[splat_render::Camera],
        settings: &RenderSettings,
    ) -> Result<Vec<Frame>, RenderError> {
        match self {
            Self::Gpu(r) => {
                let scene = r.upload(g)?;
                r.render(&scene, cameras, settings, None)
            }
            Self::Cpu(r) => r.render(g, cameras, settings, &[]),
        }
    }

    fn gpu(&mut self) -> &mut SplatRenderer {
        match self {
            Self::Gpu(r) => r,
            Self::Cpu(_) => unreachable!("GPU work on the CPU path"),
        }
    }
}

/// Render every eval view with the whole model and score it.
pub fn evaluate(
    renderer: &mut Raster,
    model: &Model,
    degree: u32,
    views: &[View],
    interior: &[bool],
    cfg: &TrainConfig,
) -> Result<(HeldOut, Vec<Vec<Vec3>>), TrainError> {
    if views.is_empty() {
        let none = HeldOut {
            psnr: f32::NAN,
            ssim: f32::NAN,
            views: Vec::new(),
        };
        return Ok((none, Vec::new()));
    }
    let cams: Vec<_> = views.iter().map(|v| v.camera).collect();
    let frames = renderer.render(&model.at_degree(degree), &cams, &settings(cfg))?;
    let mut scores = Vec::new();
    let mut renders = Vec::new();
    for (k, (v, f)) in views.iter().zip(frames).enumerate() {
        let clamped: Vec<Vec3> = f
            .rgb
            .iter()
            .map(|c| c.clamp(Vec3::ZERO, Vec3::ONE))
            .collect();
        scores.push(ViewScore {
            name: v.name.clone(),
            psnr: loss::psnr(&clamped, &v.pixels),
            ssim: loss::ssim(
                &clamped,
                &v.pixels,
                f.width as usize,
                f.height as usize,
                false,
            )
            .0,
            interior: interior.get(k).copied().unwrap_or(false),
        });
        renders.push(clamped);
    }
    let n = views.len() as f32;
    let held_out = HeldOut {
        psnr: scores.iter().map(|s| s.psnr).sum::<f32>() / n,
        ssim: scores.iter().map(|s| s.ssim).sum::<f32>() / n,
        views: scores,
    };
    Ok((held_out, renders))
}

fn active_degree(cfg: &TrainConfig, step: u32) -> u32 {
    ((step.saturating_sub(1)) / cfg.sh_degree_interval.max(1)).min(cfg.sh_degree)
}

/// The parameters of a GPU-resident run: the scene (SH at the model's full degree) and its optimiser state.
/// `synced`: the CPU [`Model`] equals them.
struct OnGpu {
    scene: GpuScene,
    state: OptimState,
    synced: bool,
}

impl OnGpu {
    fn upload(
        renderer: &SplatRenderer,
        optimizer: &Optimizer,
        model: &Model,
        strategy: &mut dyn Strategy,
    ) -> Result<Self, TrainError> {
        let scene = renderer.upload(&model.splats)?;
        let n = model.len();
        let stats = strategy
            .stats_mut()
            .map_or_else(|| vec![[0.0; 2]; n], |s| s.to_gpu(n));
        let state = optimizer.state(&scene, &model.moments(), &stats)?;
        Ok(Self {
            scene,
            state,
            synced: true,
        })
    }

    /// Read the parameters, moments and statistics back into `model` and `strategy` (if changed since).
    fn sync(
        &mut self,
        ctx: &GpuContext,
        model: &mut Model,
        strategy: &mut dyn Strategy,
    ) -> Result<(), TrainError> {
        if !self.synced {
            let splats = self.scene.download(ctx)?;
            let (moments, stats) = self.state.download(ctx)?;
            *model = Model::from_moments(splats, &moments);
            if let Some(s) = strategy.stats_mut() {
                *s = GradStats::from_gpu(&stats);
            }
            self.synced = true;
        }
        Ok(())
    }
}

fn optim_step(
    cfg: &TrainConfig,
    strategy: &dyn Strategy,
    info: &StepInfo,
    accumulate: bool,
    noise_scale: f32,
) -> OptimStep {
    OptimStep {
        lr: LearningRates {
            position: info.lr_position,
            opacity: cfg.lr_opacity,
            scale: cfg.lr_scale,
            rotation: cfg.lr_rotation,
            sh0: cfg.lr_sh0,
            sh_rest: cfg.lr_sh_rest,
        },
        adam: AdamConsts::new(cfg.adam_beta1, cfg.adam_beta2, cfg.adam_eps, info.step),
        regularisers: strategy.regularisers(),
        accumulate_stats: accumulate,
        noise_scale,
    }
}

/// The loss of a render on the CPU (through this photo's appearance transform when it is learnt, whose own step it
/// takes) and its gradient with respect to the render.
fn cpu_loss(
    frame: &Frame,
    view: &View,
    view_index: usize,
    appearance: &mut Appearance,
    learn_appearance: bool,
    cfg: &TrainConfig,
) -> (LossValue, Vec<Vec3>) {
    let (w, h) = (frame.width as usize, frame.height as usize);
    if !learn_appearance {
        let l = loss::photometric(&frame.rgb, &view.pixels, w, h, cfg.lambda_dssim);
        return (l.scores(), l.grad);
    }
    // The loss compares the render as this photo's camera recorded it, through the transform.
    let seen = appearance.apply(view_index, &frame.rgb);
    let l = loss::photometric(&seen, &view.pixels, w, h, cfg.lambda_dssim);
    let (g, gp) = appearance.backward(view_index, &frame.rgb, &l.grad, cfg.appearance.reg);
    appearance.adam_step(
        view_index,
        &gp,
        cfg.appearance.lr,
        cfg.adam_beta1,
        cfg.adam_beta2,
        cfg.adam_eps,
    );
    (l.scores(), g)
}

/// A step's backward still to run on the GPU, or its gradients from the CPU path.
enum Pending {
    Gpu(ImageGradient, Box<splat_render::RenderOutput>),
    Cpu(splat_render::backward::SplatGrads),
}

/// Train `init` on `data` for `cfg.steps` steps (from the checkpoint's step when resuming), rasterising on
/// `device`.
pub fn train(
    device: Device<'_>,
    cfg: &TrainConfig,
    data: &Dataset,
    init: Gaussians,
    files: RunFiles,
    progress: &mut dyn FnMut(&StepReport),
) -> Result<TrainResult, TrainError> {
    cfg.validate()?;
    let ctx = match device {
        Device::Gpu(ctx) => Some(ctx),
        Device::Cpu => None,
    };
    let mut raster = Raster::new(device);
    let mut gpu_parts = match &raster {
        Raster::Gpu(r) => Some((SplatBackward::new(r), PhotometricLoss::new(r))),
        Raster::Cpu(_) => None,
    };
    let loss_on_gpu = ctx.is_some_and(|c| cfg.loss_device.on_gpu(c.is_cpu()));
    let optimizer = match (&raster, &gpu_parts, ctx) {
        (Raster::Gpu(r), Some((backward, _)), Some(c))
            if cfg.optimizer_device.on_gpu(c.is_cpu()) =>
        {
            Some(Optimizer::new(r, backward))
        }
        _ => None,
    };
    let mut strategy = strategy(cfg);
    let (mut model, start, mut appearance) = match files.resume {
        Some(c) => {
            strategy
                .restore(&c.strategy_state)
                .map_err(|detail| TrainError::Checkpoint {
                    path: files.checkpoint.clone().unwrap_or_default(),
                    detail,
                })?;
            let app = c
                .appearance
                .filter(|a| a.params.len() == data.train.len())
                .unwrap_or_else(|| Appearance::new(data.train.len()));
            (c.model, c.step, app)
        }
        None => (Model::new(init), 0, Appearance::new(data.train.len())),
    };
    let mut on_gpu = match &optimizer {
        Some(o) => Some(OnGpu::upload(raster.gpu(), o, &model, strategy.as_mut())?),
        None => None,
    };
    let settings = settings(cfg);
    let n_train = data.train.len();
    let mut evaluations: Vec<Evaluation> = Vec::new();
    let mut eval_renders = Vec::new();
    let mut best: Option<Best> = None;
    let t0 = Instant::now();
    let mut final_loss = f32::NAN;
    let mut last_good = files
        .checkpoint
        .as_ref()
        .filter(|p| p.is_file())
        .map(|p| p.display().to_string())
        .unwrap_or_else(|| "(none yet)".into());
    let mut order: Vec<usize> = Vec::new();
    let mut order_epoch = u64::MAX;
    for step in start + 1..=cfg.steps {
        // The view: a fresh permutation of the training views every epoch.
        let epoch = (step as u64 - 1) / n_train as u64;
        if epoch != order_epoch {
            order = (0..n_train).collect();
            order.shuffle(&mut ChaCha8Rng::seed_from_u64(
                cfg.seed ^ (epoch << 20) ^ 0x5eed,
            ));
            order_epoch = epoch;
        }
        let view_index = order[(step as u64 - 1) as usize % n_train];
        let view = &data.train[view_index];
        let mut rng =
            ChaCha8Rng::seed_from_u64(cfg.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ step as u64);
        let degree = active_degree(cfg, step).min(model.splats.sh_degree);
        let decay_steps = if cfg.lr_position_steps == 0 {
            cfg.steps
        } else {
            cfg.lr_position_steps
        };
        let progress_lr = ((step - 1) as f32 / decay_steps as f32).min(1.0);
        let lr_position = data.scene_scale
            * cfg.lr_position
            * (cfg.lr_position_final / cfg.lr_position).powf(progress_lr);
        let info = StepInfo {
            step,
            steps: cfg.steps,
            scene_scale: data.scene_scale,
            lr_position,
        };

        // The CPU optimiser uploads the model at the active degree; the GPU-resident scene evaluates it; the CPU
        // renderer reads the model itself.
        let uploaded = match (&on_gpu, &mut raster) {
            (Some(p), _) => {
                p.scene
                    .set_active_degree(ctx.expect("GPU-resident on an adapter"), degree)?;
                None
            }
            (None, Raster::Gpu(r)) => Some(r.upload(&model.at_degree(degree))?),
            (None, Raster::Cpu(_)) => None,
        };
        let learn_appearance = cfg.appearance.enabled && step > cfg.appearance.start;
        let (l, pending) = match &mut raster {
            Raster::Cpu(cpu) => {
                let g = model.at_degree(degree);
                let (frame, fwd) = cpu.render_for_backward(&g, &view.camera, &settings)?;
                let (l, grad) = cpu_loss(
                    &frame,
                    view,
                    view_index,
                    &mut appearance,
                    learn_appearance,
                    cfg,
                );
                (l, Pending::Cpu(cpu.backward(&g, &fwd, &grad)?))
            }
            Raster::Gpu(renderer) => {
                let scene = uploaded
                    .as_ref()
                    .or(on_gpu.as_ref().map(|p| &p.scene))
                    .expect("a scene on one path");
                if loss_on_gpu && !learn_appearance {
                    // The render never leaves the GPU.
                    let gpu_loss = &mut gpu_parts.as_mut().expect("GPU parts").1;
                    let output =
                        renderer.render_for_backward_on_gpu(scene, &view.camera, &settings)?;
                    let (l, g) = gpu_loss.compute(&output, &view.pixels, cfg.lambda_dssim)?;
                    (l, Pending::Gpu(g, Box::new(output)))
                } else {
                    let (frame, output) =
                        renderer.render_for_backward(scene, &view.camera, &settings)?;
                    let (l, grad) = cpu_loss(
                        &frame,
                        view,
                        view_index,
                        &mut appearance,
                        learn_appearance,
                        cfg,
                    );
                    let g = ImageGradient::from_pixels(renderer, frame.width, frame.height, &grad)?;
                    (l, Pending::Gpu(g, Box::new(output)))
                }
            }
        };
        if !l.value.is_finite() {
            return Err(TrainError::NotFinite {
                step,
                what: "loss".into(),
                checkpoint: last_good.clone(),
            });
        }
        let not_finite = |(group, i): (&str, usize)| TrainError::NotFinite {
            step,
            what: format!("{group} of splat {i}"),
            checkpoint: last_good.clone(),
        };
        let refine = match (&optimizer, on_gpu.as_mut(), pending) {
            (Some(optimizer), Some(p), Pending::Gpu(grad_render, output)) => {
                // GPU-resident: Adam, statistics and (off refine steps) noise in one pass over the scene.
                let ctx = ctx.expect("GPU-resident on an adapter");
                let backward = &gpu_parts.as_ref().expect("GPU parts").0;
                let renderer = raster.gpu();
                let grads = backward.backward_on_gpu(&p.scene, &output, &grad_render)?;
                renderer.reclaim(*output);
                let refines = strategy.refines_at(&info);
                let accumulate = strategy.accumulates(&info) && strategy.stats_mut().is_some();
                let noise_scale = if refines {
                    0.0
                } else {
                    strategy.noise_scale(&info)
                };
                let noise = (noise_scale > 0.0)
                    .then(|| strategy::noise_draws(p.scene.len() as usize, &mut rng));
                let op = optim_step(cfg, strategy.as_ref(), &info, accumulate, noise_scale);
                let bad = optimizer.step(&p.scene, &p.state, &grads, &op, noise.as_deref())?;
                if let Some((i, group)) = bad {
                    return Err(not_finite((group, i)));
                }
                p.synced = false;
                if refines {
                    // A refine changes the splat set: on the CPU, then the result uploaded.
                    p.sync(ctx, &mut model, strategy.as_mut())?;
                    let report = strategy.refine(&info, &mut model, &mut rng);
                    strategy::add_noise(strategy.as_ref(), &info, &mut model, &mut rng);
                    if let Some(bad) = model.first_non_finite() {
                        return Err(not_finite(bad));
                    }
                    *p = OnGpu::upload(renderer, optimizer, &model, strategy.as_mut())?;
                    report
                } else {
                    RefineReport::default()
                }
            }
            (_, _, pending) => {
                let mut grads = match pending {
                    Pending::Cpu(grads) => grads,
                    Pending::Gpu(grad_render, output) => {
                        let scene = uploaded.as_ref().expect("uploaded on the CPU path");
                        let backward = &gpu_parts.as_ref().expect("GPU parts").0;
                        let grads = backward.backward(scene, &output, &grad_render)?;
                        raster.gpu().reclaim(*output);
                        grads
                    }
                };
                strategy::regularise(&strategy.regularisers(), &model, &mut grads);
                model.adam_step(&grads, degree, lr_position, cfg, step);
                let report = strategy::after_optimizer_step(
                    strategy.as_mut(),
                    &info,
                    &mut model,
                    &grads,
                    &mut rng,
                );
                if let Some(bad) = model.first_non_finite() {
                    return Err(not_finite(bad));
                }
                report
            }
        };
        final_loss = l.value;

        let evaluates = (cfg.eval_every > 0 && step % cfg.eval_every == 0) || step == cfg.steps;
        let checkpoints =
            files.checkpoint.is_some() && (step % cfg.checkpoint_every == 0 || step == cfg.steps);
        if let Some(p) = on_gpu.as_mut()
            && (evaluates || checkpoints || files.stop_after == Some(step))
        {
            p.sync(
                ctx.expect("GPU-resident on an adapter"),
                &mut model,
                strategy.as_mut(),
            )?;
        }
        if evaluates {
            let (held_out, renders) = evaluate(
                &mut raster,
                &model,
                degree,
                &data.eval,
                &data.eval_interior,
                cfg,
            )?;
            tracing::info!(
                step,
                psnr = held_out.psnr,
                ssim = held_out.ssim,
                splats = model.len(),
                "held-out evaluation"
            );
            if cfg.keep_best
                && step < cfg.steps
                && best.as_ref().is_none_or(|b| held_out.psnr > b.psnr)
            {
                best = Some(Best {
                    step,
                    psnr: held_out.psnr,
                    splats: model.splats.clone(),
                    renders: renders.clone(),
                });
            }
            evaluations.push(Evaluation {
                step,
                splats: model.len(),
                held_out,
            });
            eval_renders = renders;
        }
        if let Some(path) = &files.checkpoint
            && checkpoints
        {
            checkpoint::save(
                path,
                step,
                &model,
                strategy.name(),
                strategy.state(),
                cfg.appearance.enabled.then_some(&appearance),
                cfg,
            )?;
            last_good = path.display().to_string();
        }
        let elapsed = t0.elapsed().as_secs_f32().max(1e-6);
        progress(&StepReport {
            step,
            steps: cfg.steps,
            loss: l.value,
            psnr: l.psnr(),
            splats: model.len(),
            steps_per_second: (step - start) as f32 / elapsed,
            refine,
        });
        if files.stop_after == Some(step) {
            break;
        }
        if files.stop.is_some_and(|stop| stop()) {
            return Err(TrainError::Interrupted {
                step,
                checkpoint: last_good,
            });
        }
    }
    Ok(TrainResult {
        model,
        evaluations,
        steps_run: cfg.steps.saturating_sub(start),
        seconds: t0.elapsed().as_secs_f64(),
        adapter: device.description(),
        final_loss,
        eval_renders,
        best,
    })
}
