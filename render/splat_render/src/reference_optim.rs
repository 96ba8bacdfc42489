//! The optimiser's per-value formulas on the CPU: the Adam update, the MCMC regularisers' gradients and MCMC's
//! position noise. The CPU training path calls these; `optim/shaders/adam_step.wgsl` writes the same expressions
//! in the same order, and `tests/gpu_optim.rs` holds the two to a tolerance.

use glam::{Mat3, Quat, Vec3};

/// Adam's constants for one step `t` (1-based): β₁, β₂, ε and the bias corrections `1 − βᵗ`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdamConsts {
    pub beta1: f32,
    pub beta2: f32,
    pub epsilon: f32,
    pub bias1: f32,
    pub bias2: f32,
}

impl AdamConsts {
    pub fn new(beta1: f32, beta2: f32, epsilon: f32, t: u32) -> Self {
        Self {
            beta1,
            beta2,
            epsilon,
            bias1: 1.0 - beta1.powi(t as i32),
            bias2: 1.0 - beta2.powi(t as i32),
        }
    }
}

/// One Adam update of a value `p` with moments `m`, `v` and gradient `g` at learning rate `lr`.
pub fn adam_update(p: &mut f32, m: &mut f32, v: &mut f32, g: f32, lr: f32, c: &AdamConsts) {
    *m = c.beta1 * *m + (1.0 - c.beta1) * g;
    *v = c.beta2 * *v + (1.0 - c.beta2) * g * g;
    *p -= lr * (*m / c.bias1) / ((*v / c.bias2).sqrt() + c.epsilon);
}

/// MCMC's regularisers (terms of the loss, as gradients): `opacity · mean σ(logit)` and `scale · mean exp(s)`
/// over the `count` splats of the scene.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Regularisers {
    pub opacity: f32,
    pub scale: f32,
}

impl Regularisers {
    /// d(opacity term)/d logit of one splat.
    pub fn opacity_grad(&self, logit: f32, count: f32) -> f32 {
        let o = sigmoid(logit);
        self.opacity * o * (1.0 - o) / count
    }

    /// d(scale term)/d log-scale of one splat.
    pub fn scale_grad(&self, log_scale: Vec3, count: f32) -> Vec3 {
        self.scale * log_scale.exp() / (3.0 * count)
    }
}

/// MCMC's position noise for one splat: `Σ ε · gate(opacity) · scale`, with Σ its covariance, ε a standard
/// normal draw and `gate = σ(100 (1 − o − 0.995))`, which is ~1 for transparent splats and ~0 for opaque ones
/// (below 1e-6 the splat does not move).
pub fn position_noise(
    log_scale: Vec3,
    rotation: Quat,
    opacity_logit: f32,
    eps: Vec3,
    scale: f32,
) -> Vec3 {
    let o = sigmoid(opacity_logit);
    let gate = 1.0 / (1.0 + (-100.0 * ((1.0 - o) - 0.995)).exp());
    if gate < 1e-6 {
        return Vec3::ZERO;
    }
    let r = Mat3::from_quat(rotation.normalize());
    let s = log_scale.exp();
    let cov = r * Mat3::from_diagonal(s * s) * r.transpose();
    cov * eps * (gate * scale)
}

pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}
