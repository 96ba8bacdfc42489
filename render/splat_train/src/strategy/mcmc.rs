//! MCMC-style densification (Kheradmand et al. 2024, gsplat `MCMCStrategy`), simplified where noted: every
//! `refine_every` steps in `(refine_start, refine_stop)`, splats below `min_opacity` are moved onto live ones drawn in
//! proportion to opacity, and `grow_rate` × N splats (up to `cap_max`) are added the same way; a target and its
//! copies share its opacity as `1 − (1 − o)^(1/k)` (the paper's opacity rule; scales are kept, not re-fitted). Every
//! step, positions get noise shaped by each covariance, scaled by the position LR × `noise_lr`, concentrated on
//! low-opacity splats; opacity and scale regularisers add to the gradients.

use glam::{Mat3, Vec3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use splat_render::backward::SplatGrads;

use super::{RefineReport, StepInfo, Strategy, logit, sigmoid};
use crate::config::McmcConfig;
use crate::model::Model;

pub struct McmcStrategy {
    cfg: McmcConfig,
}

impl McmcStrategy {
    pub fn new(cfg: McmcConfig) -> Self {
        Self { cfg }
    }
}

/// Draw `count` indices in proportion to `weights` (cumulative sums and binary search).
fn sample(weights: &[f32], count: usize, rng: &mut ChaCha8Rng) -> Vec<usize> {
    let mut cum = Vec::with_capacity(weights.len());
    let mut total = 0.0f64;
    for w in weights {
        total += w.max(0.0) as f64;
        cum.push(total);
    }
    if total <= 0.0 {
        return Vec::new();
    }
    (0..count)
        .map(|_| {
            let u = rng.random::<f64>() * total;
            cum.partition_point(|c| *c <= u).min(weights.len() - 1)
        })
        .collect()
}

impl Strategy for McmcStrategy {
    fn name(&self) -> &'static str {
        "mcmc"
    }

    fn before_optimizer_step(&mut self, _info: &StepInfo, model: &Model, grads: &mut SplatGrads) {
        let n = model.len().max(1) as f32;
        let g = &model.splats;
        for i in 0..model.len() {
            let o = sigmoid(g.opacity_logits[i]);
            grads.means_opacity[i][3] += self.cfg.opacity_reg * o * (1.0 - o) / n;
            let s = g.scale(i);
            for a in 0..3 {
                grads.log_scales_grad2d[i][a] += self.cfg.scale_reg * s[a] / (3.0 * n);
            }
        }
    }

    fn after_optimizer_step(
        &mut self,
        info: &StepInfo,
        model: &mut Model,
        _grads: &SplatGrads,
        rng: &mut ChaCha8Rng,
    ) -> RefineReport {
        let c = self.cfg.clone();
        let mut report = RefineReport::default();
        if info.step > c.refine_start
            && info.step < c.refine_stop
            && info.step.is_multiple_of(c.refine_every)
        {
            let n = model.len();
            let opac: Vec<f32> = model
                .splats
                .opacity_logits
                .iter()
                .map(|l| sigmoid(*l))
                .collect();
            let dead: Vec<usize> = (0..n).filter(|&i| opac[i] <= c.min_opacity).collect();
            let live_w: Vec<f32> = (0..n)
                .map(|i| {
                    if opac[i] > c.min_opacity {
                        opac[i]
                    } else {
                        0.0
                    }
                })
                .collect();
            let target = ((n as f32 * c.grow_rate) as usize).min(c.cap_max).max(n);
            let add = target - n;
            // Dead splats are overwritten in place; new ones are appended; both copy a sampled live splat.
            let sources = sample(&live_w, dead.len() + add, rng);
            if !sources.is_empty() {
                let mut copies = vec![1usize; n];
                for &s in &sources {
                    copies[s] += 1;
                }
                let mut rows: Vec<usize> = (0..n).collect();
                for (slot, &src) in dead.iter().zip(&sources) {
                    rows[*slot] = src;
                }
                rows.extend(&sources[dead.len().min(sources.len())..]);
                let mut next = model.gather(&rows);
                // The opacity rule for every splat now shared by k copies.
                for (i, &src) in rows.iter().enumerate() {
                    let k = copies[src];
                    if k > 1 {
                        let o = 1.0 - (1.0 - opac[src]).powf(1.0 / k as f32);
                        next.splats.opacity_logits[i] = logit(o.clamp(1e-6, 1.0 - 1e-6));
                    }
                }
                let fresh: Vec<usize> = dead.iter().copied().chain(n..rows.len()).collect();
                next.reset_state(&fresh);
                report.relocated = dead.len().min(sources.len());
                report.added = rows.len() - n;
                *model = next;
            }
        }
        // Position noise: Σ ε · lr · noise_lr · σ(100 (1 − o − 0.995))... concentrated on transparent splats.
        let scale = info.lr_position * c.noise_lr;
        let g = &mut model.splats;
        for i in 0..g.len() {
            let o = sigmoid(g.opacity_logits[i]);
            let gate = 1.0 / (1.0 + (-100.0 * ((1.0 - o) - 0.995)).exp());
            if gate < 1e-6 {
                continue;
            }
            let r = Mat3::from_quat(g.rotation(i));
            let s = g.scale(i);
            let cov = r * Mat3::from_diagonal(s * s) * r.transpose();
            let eps = Vec3::new(
                StandardNormal.sample(rng),
                StandardNormal.sample(rng),
                StandardNormal.sample(rng),
            );
            g.means[i] += cov * eps * (gate * scale);
        }
        report
    }

    fn state(&self) -> serde_json::Value {
        serde_json::Value::Null
    }

    fn restore(&mut self, _state: &serde_json::Value) -> Result<(), String> {
        Ok(())
    }
}
