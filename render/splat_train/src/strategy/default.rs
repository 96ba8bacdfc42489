//! The 3DGS densification (gsplat `DefaultStrategy`): accumulate ‖dL/d mean2d‖ over the views that saw each splat;
//! every `refine_every` steps in `(refine_start, refine_stop)`, duplicate small splats with a high mean gradient,
//! split large ones in two (positions drawn from the splat, scales / 1.6), prune transparent ones (and, after the
//! first opacity reset, huge ones); every `reset_every` steps clamp opacities to `2 · prune_opacity`.

use glam::{Mat3, Vec3};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::{GradStats, RefineReport, StepInfo, Strategy, logit, sigmoid};
use crate::config::DefaultStrategyConfig;
use crate::model::Model;

pub struct DefaultStrategy {
    cfg: DefaultStrategyConfig,
    stats: GradStats,
}

impl DefaultStrategy {
    pub fn new(cfg: DefaultStrategyConfig) -> Self {
        Self {
            cfg,
            stats: GradStats::default(),
        }
    }

    fn is_refine_step(&self, info: &StepInfo) -> bool {
        let c = &self.cfg;
        info.step < c.refine_stop
            && info.step > c.refine_start
            && info.step.is_multiple_of(c.refine_every)
    }

    /// An opacity reset needs steps to recover from: none in the last half interval of the run (the `default`
    /// preset's 3 000 steps ended on the reset at 3 000 and evaluated a transparent scene: 6.8 dB).
    fn is_reset_step(&self, info: &StepInfo) -> bool {
        let c = &self.cfg;
        info.step < c.refine_stop
            && info.step.is_multiple_of(c.reset_every)
            && info.step + c.reset_every / 2 <= info.steps
    }

    fn densify(
        &mut self,
        info: &StepInfo,
        model: &mut Model,
        rng: &mut ChaCha8Rng,
    ) -> RefineReport {
        let c = &self.cfg;
        let n = model.len();
        if self.stats.grad2d.len() != n {
            self.stats = GradStats::zeros(n);
        }
        let g = &model.splats;
        let max_scale = |i: usize| g.scale(i).max_element();
        let high = |i: usize| {
            self.stats.count[i] > 0
                && self.stats.grad2d[i] / self.stats.count[i] as f32 > c.grow_grad2d
        };
        let small = |i: usize| max_scale(i) <= c.grow_scale3d * info.scene_scale;
        let dup: Vec<usize> = (0..n).filter(|&i| high(i) && small(i)).collect();
        let split: Vec<usize> = (0..n).filter(|&i| high(i) && !small(i)).collect();
        let after_reset = info.step > c.reset_every;
        let prune = |i: usize| {
            sigmoid(g.opacity_logits[i]) < c.prune_opacity
                || (after_reset && max_scale(i) > c.prune_scale3d * info.scene_scale)
        };
        let is_split: Vec<bool> = {
            let mut v = vec![false; n];
            for &i in &split {
                v[i] = true;
            }
            v
        };
        // Survivors (not split, not pruned), then duplicates, then two samples per split splat.
        let mut rows: Vec<usize> = (0..n).filter(|&i| !is_split[i] && !prune(i)).collect();
        let kept = rows.len();
        rows.extend(&dup);
        let pruned = n - kept - split.len();
        for &i in &split {
            rows.push(i);
            rows.push(i);
        }
        let mut next = model.gather(&rows);
        let fresh: Vec<usize> = (kept..rows.len()).collect();
        next.reset_state(&fresh);
        // Split children: mean + R S ε, scale / 1.6.
        let shrink = 1.6f32.ln();
        for (j, &i) in split.iter().enumerate() {
            let r = Mat3::from_quat(g.rotation(i));
            let s = g.scale(i);
            for child in 0..2 {
                let at = kept + dup.len() + 2 * j + child;
                let eps = Vec3::new(
                    StandardNormal.sample(rng),
                    StandardNormal.sample(rng),
                    StandardNormal.sample(rng),
                );
                next.splats.means[at] = g.means[i] + r * (s * eps);
                next.splats.log_scales[at] = g.log_scales[i] - Vec3::splat(shrink);
            }
        }
        *model = next;
        self.stats = GradStats::zeros(model.len());
        RefineReport {
            duplicated: dup.len(),
            split: split.len(),
            pruned,
            ..Default::default()
        }
    }
}

impl Strategy for DefaultStrategy {
    fn name(&self) -> &'static str {
        "default"
    }

    fn accumulates(&self, info: &StepInfo) -> bool {
        info.step < self.cfg.refine_stop
    }

    fn stats_mut(&mut self) -> Option<&mut GradStats> {
        Some(&mut self.stats)
    }

    fn refines_at(&self, info: &StepInfo) -> bool {
        self.is_refine_step(info) || self.is_reset_step(info)
    }

    fn refine(&mut self, info: &StepInfo, model: &mut Model, rng: &mut ChaCha8Rng) -> RefineReport {
        let mut report = RefineReport::default();
        if self.is_refine_step(info) {
            report = self.densify(info, model, rng);
        }
        if self.is_reset_step(info) {
            let cap = logit(2.0 * self.cfg.prune_opacity);
            for o in &mut model.splats.opacity_logits {
                *o = o.min(cap);
            }
            let opacity_state = &mut model.adam[3];
            opacity_state.m.fill(0.0);
            opacity_state.v.fill(0.0);
            report.opacity_reset = true;
        }
        report
    }

    fn state(&self) -> serde_json::Value {
        serde_json::to_value(&self.stats).unwrap_or_default()
    }

    fn restore(&mut self, state: &serde_json::Value) -> Result<(), String> {
        self.stats = serde_json::from_value(state.clone()).map_err(|e| e.to_string())?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gaussians::Gaussians;
    use glam::Quat;
    use rand::SeedableRng;
    use splat_render::backward::SplatGrads;

    #[test]
    fn opacities_reset_only_when_the_run_has_half_an_interval_left_to_recover() {
        let cfg = DefaultStrategyConfig {
            refine_start: 1_000,
            reset_every: 10,
            ..Default::default()
        };
        let after_step_10 = |steps: u32| {
            let mut g = Gaussians::with_degree(0);
            g.push(
                Vec3::ZERO,
                Vec3::splat(-2.0),
                Quat::IDENTITY,
                logit(0.6),
                &[[0.1; 3]],
            );
            let mut m = Model::new(g);
            let grads = SplatGrads {
                means_opacity: vec![[0.0; 4]],
                log_scales_grad2d: vec![[0.0; 4]],
                rotations: vec![[0.0; 4]],
                sh: vec![0.0; 3],
            };
            let info = StepInfo {
                step: 10,
                steps,
                scene_scale: 1.0,
                lr_position: 1e-3,
            };
            let mut s = DefaultStrategy::new(cfg.clone());
            let r = crate::strategy::after_optimizer_step(
                &mut s,
                &info,
                &mut m,
                &grads,
                &mut ChaCha8Rng::seed_from_u64(0),
            );
            (r.opacity_reset, sigmoid(m.splats.opacity_logits[0]))
        };
        let (reset, o) = after_step_10(100);
        assert!(
            reset && (o - 2.0 * cfg.prune_opacity).abs() < 1e-6,
            "{reset} {o}"
        );
        // The run ends at step 14 (fewer than 5 steps after the reset): no reset, opacity kept.
        let (reset, o) = after_step_10(14);
        assert!(!reset && (o - 0.6).abs() < 1e-6, "{reset} {o}");
        assert!(after_step_10(15).0);
    }
}
