//! Densification strategies (gsplat's `Strategy` pattern): hooks around the optimiser step, hyper-parameters in
//! [`crate::config`], running state inside the strategy (saved in checkpoints).
//!
//! A step runs, in this order: the strategy's [`Regularisers`] added to the loss gradients, Adam, the densification
//! statistics ([`GradStats`], where [`Strategy::accumulates`]), [`Strategy::refine`] where [`Strategy::refines_at`],
//! then position noise of [`Strategy::noise_scale`] drawn after the refine. [`after_optimizer_step`] is that order
//! on the CPU; the GPU-resident step (`trainer.rs`) runs the same stages on the GPU and reads the model back only
//! for a refine.

mod default;
mod mcmc;

pub use default::DefaultStrategy;
pub use mcmc::McmcStrategy;

use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use splat_render::backward::SplatGrads;
use splat_render::reference_optim::Regularisers;

use crate::model::Model;

/// What a hook may need about the current step.
#[derive(Debug, Clone, Copy)]
pub struct StepInfo {
    /// 1-based step.
    pub step: u32,
    /// The run's last step.
    pub steps: u32,
    pub scene_scale: f32,
    /// The current position learning rate (scene-scaled).
    pub lr_position: f32,
}

/// What a refine did (for logs and the progress bar).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RefineReport {
    pub duplicated: usize,
    pub split: usize,
    pub pruned: usize,
    pub relocated: usize,
    pub added: usize,
    pub opacity_reset: bool,
}

/// Per-splat densification statistics: the sum of |dL/d mean2d| over the steps where it was positive (the splat
/// was seen), and the number of those steps.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GradStats {
    pub grad2d: Vec<f32>,
    pub count: Vec<u32>,
}

impl GradStats {
    pub fn zeros(n: usize) -> Self {
        Self {
            grad2d: vec![0.0; n],
            count: vec![0; n],
        }
    }

    /// Add one step's gradients (statistics of another splat count start again from zero).
    pub fn accumulate(&mut self, grads: &SplatGrads) {
        let n = grads.log_scales_grad2d.len();
        if self.grad2d.len() != n {
            *self = Self::zeros(n);
        }
        for (i, gr) in grads.log_scales_grad2d.iter().enumerate() {
            if gr[3] > 0.0 {
                self.grad2d[i] += gr[3];
                self.count[i] += 1;
            }
        }
    }

    /// As the GPU step keeps them: `(sum, count)` per splat, zeros unless they are for `n` splats.
    pub fn to_gpu(&self, n: usize) -> Vec<[f32; 2]> {
        if self.grad2d.len() != n {
            return vec![[0.0; 2]; n];
        }
        self.grad2d
            .iter()
            .zip(&self.count)
            .map(|(g, c)| [*g, *c as f32])
            .collect()
    }

    pub fn from_gpu(stats: &[[f32; 2]]) -> Self {
        Self {
            grad2d: stats.iter().map(|s| s[0]).collect(),
            count: stats.iter().map(|s| s[1] as u32).collect(),
        }
    }
}

pub trait Strategy: Send {
    fn name(&self) -> &'static str;

    /// Regularisers this strategy adds to the loss (their gradients join the loss gradients before Adam).
    fn regularisers(&self) -> Regularisers {
        Regularisers::default()
    }

    /// Whether this step's |dL/d mean2d| joins the statistics ([`Strategy::stats_mut`]).
    fn accumulates(&self, _info: &StepInfo) -> bool {
        false
    }

    /// The densification statistics, for strategies that keep them.
    fn stats_mut(&mut self) -> Option<&mut GradStats> {
        None
    }

    /// Whether [`Strategy::refine`] changes the model at this step.
    fn refines_at(&self, info: &StepInfo) -> bool;

    /// Grow, prune, move splats or reset opacities (with their optimiser state), after the optimiser step.
    fn refine(&mut self, info: &StepInfo, model: &mut Model, rng: &mut ChaCha8Rng) -> RefineReport;

    /// The position noise's scale at this step (0: none); see `reference_optim::position_noise`.
    fn noise_scale(&self, _info: &StepInfo) -> f32 {
        0.0
    }

    /// Running state for checkpoints.
    fn state(&self) -> serde_json::Value;
    fn restore(&mut self, state: &serde_json::Value) -> Result<(), String>;
}

/// Add the regularisers' gradients (from the parameters before the step) to `grads`.
pub fn regularise(r: &Regularisers, model: &Model, grads: &mut SplatGrads) {
    if r.opacity == 0.0 && r.scale == 0.0 {
        return;
    }
    let n = model.len().max(1) as f32;
    let g = &model.splats;
    for i in 0..model.len() {
        grads.means_opacity[i][3] += r.opacity_grad(g.opacity_logits[i], n);
        let ds = r.scale_grad(g.log_scales[i], n);
        for a in 0..3 {
            grads.log_scales_grad2d[i][a] += ds[a];
        }
    }
}

/// One standard normal draw (xyz, w = 0) per splat, in splat order.
pub fn noise_draws(n: usize, rng: &mut ChaCha8Rng) -> Vec<[f32; 4]> {
    (0..n)
        .map(|_| {
            [
                StandardNormal.sample(rng),
                StandardNormal.sample(rng),
                StandardNormal.sample(rng),
                0.0,
            ]
        })
        .collect()
}

/// The stages after Adam on the CPU: statistics, refine, position noise (drawn after the refine).
pub fn after_optimizer_step(
    s: &mut dyn Strategy,
    info: &StepInfo,
    model: &mut Model,
    grads: &SplatGrads,
    rng: &mut ChaCha8Rng,
) -> RefineReport {
    if s.accumulates(info)
        && let Some(stats) = s.stats_mut()
    {
        stats.accumulate(grads);
    }
    let report = if s.refines_at(info) {
        s.refine(info, model, rng)
    } else {
        RefineReport::default()
    };
    add_noise(s, info, model, rng);
    report
}

/// The position noise of [`Strategy::noise_scale`] on the CPU.
pub fn add_noise(s: &dyn Strategy, info: &StepInfo, model: &mut Model, rng: &mut ChaCha8Rng) {
    let scale = s.noise_scale(info);
    if scale > 0.0 {
        let eps = noise_draws(model.len(), rng);
        model.add_position_noise(&eps, scale);
    }
}

pub(crate) use splat_render::reference_optim::sigmoid;

pub(crate) fn logit(p: f32) -> f32 {
    (p / (1.0 - p)).ln()
}
