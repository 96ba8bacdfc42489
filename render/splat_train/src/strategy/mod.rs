//! Densification strategies (gsplat's `Strategy` pattern): hooks around the backward pass, hyper-parameters in
//! [`crate::config`], running state inside the strategy (saved in checkpoints).

mod default;
mod mcmc;

pub use default::DefaultStrategy;
pub use mcmc::McmcStrategy;

use rand_chacha::ChaCha8Rng;
use splat_render::backward::SplatGrads;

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

pub trait Strategy: Send {
    fn name(&self) -> &'static str;

    /// Before the optimiser step: add regulariser gradients (terms of the loss) to `grads`.
    fn before_optimizer_step(&mut self, _info: &StepInfo, _model: &Model, _grads: &mut SplatGrads) {
    }

    /// After the optimiser step: accumulate statistics and grow, prune or move splats (with their optimiser state).
    fn after_optimizer_step(
        &mut self,
        info: &StepInfo,
        model: &mut Model,
        grads: &SplatGrads,
        rng: &mut ChaCha8Rng,
    ) -> RefineReport;

    /// Running state for checkpoints.
    fn state(&self) -> serde_json::Value;
    fn restore(&mut self, state: &serde_json::Value) -> Result<(), String>;
}

pub(crate) fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

pub(crate) fn logit(p: f32) -> f32 {
    (p / (1.0 - p)).ln()
}
