//! Every hyper-parameter of a training run, with the INRIA / gsplat defaults (`shared/design/splatting.md` §2).
//! Kept apart from running state; saved beside the output (`train.json`).

use serde::{Deserialize, Serialize};

use crate::error::TrainError;

/// Which densification strategy runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum StrategyKind {
    /// Gradient-threshold clone/split, opacity and size pruning, periodic opacity reset (3DGS).
    Default,
    /// MCMC-style relocation and growth under a splat budget (Kheradmand et al.).
    Mcmc,
}

/// A training budget: steps and resolution. Held-out figures on brighton are in the README.
/// Where the photometric loss and its gradient image are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum LossDevice {
    /// The GPU on a GPU adapter; the CPU on a CPU adapter (lavapipe), where the CPU version is about 8x faster
    /// (29 vs 235 ms at 320x180: the window passes' gathers from storage are slow there).
    Auto,
    /// `splat_render::loss`: the gradient image stays on the GPU.
    Gpu,
    /// `splat_render::reference_loss`, the gradient uploaded.
    Cpu,
}

impl LossDevice {
    pub fn on_gpu(self, cpu_adapter: bool) -> bool {
        match self {
            LossDevice::Auto => !cpu_adapter,
            LossDevice::Gpu => true,
            LossDevice::Cpu => false,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum OptimizerDevice {
    /// The GPU on a GPU adapter, the CPU on a CPU adapter: on lavapipe every storage access of a kernel is a
    /// per-lane gather, and the resident step's Adam takes 97 ms per step against 27 ms on the CPU plus a 5 ms
    /// upload (33.7k splats at SH degree 3, `examples/step_cost`; equal at degree 0).
    Auto,
    /// `splat_render::optim`: parameters and moments stay in GPU buffers.
    Gpu,
    /// `Model::adam_step`: the model on the CPU, uploaded every step.
    Cpu,
}

impl OptimizerDevice {
    pub fn on_gpu(self, cpu_adapter: bool) -> bool {
        match self {
            OptimizerDevice::Auto => !cpu_adapter,
            OptimizerDevice::Gpu => true,
            OptimizerDevice::Cpu => false,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// 600 steps at 320 px: what `make demo` trains (minutes on a CPU adapter).
    Demo,
    /// 1 500 steps at 320 px: `demo`'s MCMC with less position noise and less D-SSIM, which generalise on sparse
    /// surveys (about 1.5 min on brighton on a 2-core CPU adapter).
    Default,
    /// 3 000 steps at 320 px: `default`'s recipe for twice the steps at half the position learning rate, the
    /// held-out guard keeping the peak (about 4.5 min on brighton here). Not the published 3DGS budget (30 000 steps
    /// at 1 600 px): on a 15-photo survey that overfits (`--steps` and `--max-resolution` still give it).
    Quality,
}

impl Preset {
    pub const ALL: [Preset; 3] = [Preset::Demo, Preset::Default, Preset::Quality];

    pub fn name(self) -> &'static str {
        match self {
            Preset::Demo => "demo",
            Preset::Default => "default",
            Preset::Quality => "quality",
        }
    }

    /// (steps, max_resolution)
    pub fn budget(self) -> (u32, u32) {
        match self {
            Preset::Demo => (600, 320),
            Preset::Default => (1_500, 320),
            Preset::Quality => (3_000, 320),
        }
    }

    /// Set the preset's steps and resolution, and for every preset its densification: MCMC refining from step 100
    /// (gsplat's 500 would leave one refinement in 600 steps) without the opacity and scale regularisers (meant
    /// to keep long runs compact; in 600 steps they cost 0.9 dB). Every other field stays. Measured on brighton at
    /// the demo budget (README, Stage 2): 17.19 dB held out with the default strategy, 18.59 dB with MCMC and its
    /// regularisers, 19.45 dB with this.
    pub fn apply(self, cfg: &mut TrainConfig) {
        (cfg.steps, cfg.max_resolution) = self.budget();
        cfg.eval_max_resolution = 320;
        // A held-out curve every 100 steps (six, fifteen and thirty points): the guard's choices.
        cfg.eval_every = 100;
        cfg.strategy = StrategyKind::Mcmc;
        cfg.mcmc.refine_start = 100;
        cfg.mcmc.opacity_reg = 0.0;
        cfg.mcmc.scale_reg = 0.0;
        if matches!(self, Preset::Default | Preset::Quality) {
            // What makes more steps generalise on a sparse survey (issue 39; brighton, 15 training views, seeds 0-2,
            // held out at 320 px): MCMC's position noise at a tenth of gsplat's 5e5 (it kept moving splats the
            // few views do not pin: +0.4 dB at 1 000 steps, seed 0), and D-SSIM at 0.05 of the loss instead of 0.2
            // (+0.7 dB PSNR with SSIM unchanged, 0.550 against 0.548). 3 000 steps at 640 px with the default
            // strategy gave 0.98 dB less than `demo` held out; this gives 0.9 dB more (0.7 at the last step).
            cfg.lambda_dssim = 0.05;
            cfg.mcmc.noise_lr = 5.0e4;
        }
        if self == Preset::Quality {
            // `default` for twice the steps, with the position learning rate halved (8e-5 x the scene scale): on 15
            // views more steps overfit (brighton peaks at 1 100-1 300 steps), and the slower splats hold the peak
            // and the interior views longer (seed 0, last step 19.52 dB against 19.31 at the full rate). The guard
            // keeps the peak. Tried and worse, scored at 320 px: 640 px (3 000 steps peaked at 19.21 dB on seed 0,
            // against 19.80 at 320 px, with three times the splats, in 16 min), less position noise (1e4: 19.73),
            // a budget of 25 000 splats (the same peak, 19.80).
            cfg.lr_position = 8.0e-5;
        }
    }
}

impl std::str::FromStr for Preset {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Preset::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| format!("unknown preset {s:?}: use demo, default or quality"))
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Optimisation steps (one view per step).
    pub steps: u32,
    /// Longest image side in pixels for training (images are undistorted, then downscaled to it).
    pub max_resolution: u32,
    /// Seed of the view order and every random draw of training.
    pub seed: u64,
    /// Every `holdout_every`-th image (by name, index mod n = 0) is held out for evaluation; 0 keeps all for
    /// training.
    pub holdout_every: usize,
    /// Evaluate on the held-out views every this many steps (0: only at the end): the held-out curve in
    /// `train.json` (`evaluations`) and `train/heldout.png`. The presets set it (100 each).
    pub eval_every: u32,
    /// Longest side (px) of the held-out views the evaluations score, 0: the training resolution. The presets
    /// score at 320 px, the UAV cameras' scale, so that their held-out figures compare (a blur costs more PSNR at
    /// 640 px than at 320, so scores at each preset's own resolution would rank a sharper site lower).
    pub eval_max_resolution: u32,
    /// The held-out guard: when the best evaluation beats the last by more than `keep_best_margin_db`, the run
    /// keeps the best model as `splats.ply` (the last goes to `train/splats_last.ply`), says so, and reports both.
    pub keep_best: bool,
    /// How much better (dB of held-out PSNR) the best evaluation must be than the last to be kept instead.
    pub keep_best_margin_db: f32,
    /// Write a resumable checkpoint every this many steps.
    pub checkpoint_every: u32,
    /// Highest SH degree; the active degree grows by one every `sh_degree_interval` steps.
    pub sh_degree: u32,
    /// Steps between increases of the active SH degree.
    pub sh_degree_interval: u32,
    /// Weight of D-SSIM in `(1 − λ) L1 + λ (1 − SSIM)`.
    pub lambda_dssim: f32,
    /// Background colour the renders are composited on (black, as the photos' losses assume).
    pub background: [f32; 3],
    /// Position learning rate at the start and end, times the scene scale (exponential decay over `steps`).
    pub lr_position: f32,
    /// Final position learning rate, times the scene scale.
    pub lr_position_final: f32,
    /// Steps over which the position LR decays from `lr_position` to `lr_position_final` (INRIA
    /// `position_lr_max_steps` is 30 000); 0, the default, ties it to `steps` (gsplat).
    pub lr_position_steps: u32,
    /// Learning rate of the base colour (SH band 0).
    pub lr_sh0: f32,
    /// Higher SH bands (INRIA: sh0 / 20).
    pub lr_sh_rest: f32,
    /// Learning rate of the opacity logits.
    pub lr_opacity: f32,
    /// Learning rate of the log-scales.
    pub lr_scale: f32,
    /// Learning rate of the rotation quaternions.
    pub lr_rotation: f32,
    /// Adam's β1.
    pub adam_beta1: f32,
    /// Adam's β2.
    pub adam_beta2: f32,
    /// Adam's ε.
    pub adam_eps: f32,
    /// Initialisation: opacity and the multiplier of the nearest-neighbour scale.
    pub init_opacity: f32,
    /// Multiplier of the nearest-neighbour distance for the initial scales.
    pub init_scale: f32,
    /// Extra initial points where the sparse points leave holes (`depth_init`): cell size in training pixels
    /// (0: none) and the most points added over all views.
    pub init_fill_grid_px: u32,
    /// Most extra initial points added over all views (`init_fill_grid_px`).
    pub init_fill_max_points: usize,
    /// Densification: `default` (gsplat's DefaultStrategy: clone, split, prune) or `mcmc` (3DGS-MCMC: relocate and grow up to a cap).
    pub strategy: StrategyKind,
    /// Where the loss runs: auto (the GPU unless the adapter is a CPU one), gpu or cpu. Same loss either way
    /// (tested against each other); training with appearance compensation always uses the CPU loss.
    pub loss_device: LossDevice,
    /// Where the optimiser step runs: auto, gpu (`splat_render::optim`: parameters and Adam moments stay on the
    /// GPU, read back only to refine, evaluate or checkpoint) or cpu (the model on the CPU, uploaded every step).
    /// Same step either way (tested against each other).
    pub optimizer_device: OptimizerDevice,
    /// Per-training-view affine colour compensation (`appearance.rs`), left out when rendering novel views.
    pub appearance: crate::appearance::AppearanceConfig,
    /// The default strategy's settings (`strategy = "default"`).
    pub densify: DefaultStrategyConfig,
    /// The MCMC strategy's settings (`strategy = "mcmc"`).
    pub mcmc: McmcConfig,
}

/// gsplat `DefaultStrategy`, with two defaults changed after measurement: refinement starts at step 100 (gsplat: 500)
/// and the growth threshold is 0.0006 (gsplat: 0.0002). On the banana reference run (1 000 steps at 200 px, seed
/// 42) gsplat's values gave 26.3 dB held-out PSNR with 30.6k splats; these give 28.9 dB with 14.2k (0.0003: 27.7 dB
/// with 33k; 0.0004: 28.1 dB with 23.5k).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct DefaultStrategyConfig {
    /// First step at which splats are refined.
    pub refine_start: u32,
    /// Step after which refinement stops.
    pub refine_stop: u32,
    /// Steps between refinements.
    pub refine_every: u32,
    /// Mean ‖dL/d mean2d‖ (NDC) over the views that saw a splat above which it grows.
    pub grow_grad2d: f32,
    /// Max scale (× scene scale) at or below which a growing splat is duplicated, above which it is split.
    pub grow_scale3d: f32,
    /// Splats with opacity below this are pruned.
    pub prune_opacity: f32,
    /// After the first opacity reset, splats larger than this (× scene scale) are pruned.
    pub prune_scale3d: f32,
    /// Steps between opacity resets (0: never).
    pub reset_every: u32,
}

/// gsplat `MCMCStrategy`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct McmcConfig {
    /// Most splats (the MCMC budget).
    pub cap_max: usize,
    /// First step at which splats are refined.
    pub refine_start: u32,
    /// Step after which refinement stops.
    pub refine_stop: u32,
    /// Steps between refinements.
    pub refine_every: u32,
    /// Splats below this opacity are relocated onto live ones.
    pub min_opacity: f32,
    /// Growth factor per refine, up to `cap_max`.
    pub grow_rate: f32,
    /// Scale of the position noise MCMC adds each step (times the learning rate).
    pub noise_lr: f32,
    /// Weight of the L1 opacity regulariser (3DGS-MCMC).
    pub opacity_reg: f32,
    /// Weight of the L1 scale regulariser (3DGS-MCMC).
    pub scale_reg: f32,
}

impl Default for DefaultStrategyConfig {
    fn default() -> Self {
        Self {
            refine_start: 100,
            refine_stop: 15_000,
            refine_every: 100,
            grow_grad2d: 0.0006,
            grow_scale3d: 0.01,
            prune_opacity: 0.005,
            prune_scale3d: 0.1,
            reset_every: 3000,
        }
    }
}

impl Default for McmcConfig {
    fn default() -> Self {
        Self {
            cap_max: 1_000_000,
            refine_start: 500,
            refine_stop: 25_000,
            refine_every: 100,
            min_opacity: 0.005,
            grow_rate: 1.05,
            noise_lr: 5e5,
            opacity_reg: 0.01,
            scale_reg: 0.01,
        }
    }
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            steps: 30_000,
            max_resolution: 1600,
            seed: 0,
            holdout_every: 8,
            eval_every: 0,
            eval_max_resolution: 0,
            keep_best: true,
            keep_best_margin_db: 0.05,
            checkpoint_every: 500,
            sh_degree: 3,
            sh_degree_interval: 1000,
            lambda_dssim: 0.2,
            background: [0.0; 3],
            lr_position: 1.6e-4,
            lr_position_final: 1.6e-6,
            lr_position_steps: 0,
            lr_sh0: 2.5e-3,
            lr_sh_rest: 2.5e-3 / 20.0,
            lr_opacity: 5e-2,
            lr_scale: 5e-3,
            lr_rotation: 1e-3,
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            adam_eps: 1e-15,
            init_opacity: 0.1,
            init_scale: 1.0,
            init_fill_grid_px: 8,
            init_fill_max_points: 60_000,
            strategy: StrategyKind::Default,
            loss_device: LossDevice::Auto,
            optimizer_device: OptimizerDevice::Auto,
            appearance: Default::default(),
            densify: DefaultStrategyConfig::default(),
            mcmc: McmcConfig::default(),
        }
    }
}

impl TrainConfig {
    /// Reject impossible values, naming the field and its allowed range.
    pub fn validate(&self) -> Result<(), TrainError> {
        self.validate_into(&mut ranges::Ranges::default())
    }

    /// The allowed range of every field [`validate`](Self::validate) checks, as its error states it (checked on the
    /// defaults, where every check is made): what the config reference prints.
    pub fn allowed_ranges() -> Vec<(String, String)> {
        let mut ranges = ranges::Ranges::default();
        TrainConfig::default()
            .validate_into(&mut ranges)
            .expect("the default training config is valid");
        ranges.into_vec()
    }

    fn validate_into(&self, ck: &mut ranges::Ranges) -> Result<(), TrainError> {
        ck.check("steps", self.steps.to_string(), self.steps >= 1, ">= 1")?;
        ck.check(
            "max_resolution",
            self.max_resolution.to_string(),
            (8..=16_384).contains(&self.max_resolution),
            "8..=16384 pixels",
        )?;
        ck.check(
            "sh_degree",
            self.sh_degree.to_string(),
            self.sh_degree <= 3,
            "0..=3",
        )?;
        ck.check(
            "lambda_dssim",
            self.lambda_dssim.to_string(),
            (0.0..=1.0).contains(&self.lambda_dssim),
            "0..=1",
        )?;
        ck.check(
            "init_opacity",
            self.init_opacity.to_string(),
            self.init_opacity > 0.0 && self.init_opacity < 1.0,
            "(0, 1)",
        )?;
        for (field, v) in [
            ("lr_position", self.lr_position),
            ("lr_position_final", self.lr_position_final),
            ("lr_sh0", self.lr_sh0),
            ("lr_sh_rest", self.lr_sh_rest),
            ("lr_opacity", self.lr_opacity),
            ("lr_scale", self.lr_scale),
            ("lr_rotation", self.lr_rotation),
            ("init_scale", self.init_scale),
            ("appearance.lr", self.appearance.lr),
        ] {
            ck.check(field, v.to_string(), v.is_finite() && v > 0.0, "> 0")?;
        }
        for (field, v) in [
            ("adam_beta1", self.adam_beta1),
            ("adam_beta2", self.adam_beta2),
        ] {
            ck.check(field, v.to_string(), (0.0..1.0).contains(&v), "[0, 1)")?;
        }
        ck.check(
            "eval_max_resolution",
            self.eval_max_resolution.to_string(),
            self.eval_max_resolution == 0 || (8..=16_384).contains(&self.eval_max_resolution),
            "0 (the training resolution) or 8..=16384 pixels",
        )?;
        ck.check(
            "keep_best_margin_db",
            self.keep_best_margin_db.to_string(),
            self.keep_best_margin_db.is_finite() && self.keep_best_margin_db >= 0.0,
            ">= 0 dB",
        )?;
        ck.check(
            "checkpoint_every",
            self.checkpoint_every.to_string(),
            self.checkpoint_every >= 1,
            ">= 1",
        )?;
        for (field, v) in [
            ("densify.refine_every", self.densify.refine_every),
            ("mcmc.refine_every", self.mcmc.refine_every),
        ] {
            ck.check(field, v.to_string(), v >= 1, ">= 1")?;
        }
        ck.check(
            "appearance.reg",
            self.appearance.reg.to_string(),
            self.appearance.reg.is_finite() && self.appearance.reg >= 0.0,
            ">= 0",
        )?;
        ck.check(
            "mcmc.grow_rate",
            self.mcmc.grow_rate.to_string(),
            self.mcmc.grow_rate >= 1.0,
            ">= 1",
        )?;
        Ok(())
    }
}
