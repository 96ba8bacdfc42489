//! MCMC-style densification (Kheradmand et al. 2024, gsplat `MCMCStrategy`), simplified where noted: every
//! `refine_every` steps in `(refine_start, refine_stop)`, splats below `min_opacity` are moved onto live ones drawn in
//! proportion to opacity, and `grow_rate` × N splats (up to `cap_max`) are added the same way; a target and its
//! copies share its opacity as `1 − (1 − o)^(1/k)` (the paper's opacity rule; scales are kept, not re-fitted). Every
//! step, positions get noise shaped by each covariance, scaled by the position LR × `noise_lr`, concentrated on
//! low-opacity splats; opacity and scale regularisers add to the gradients.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use splat_render::reference_optim::Regularisers;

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

    fn regularisers(&self) -> Regularisers {
        Regularisers {
            opacity: self.cfg.opacity_reg,
            scale: self.cfg.scale_reg,
        }
    }

    fn refines_at(&self, info: &StepInfo) -> bool {
        let c = &self.cfg;
        info.step > c.refine_start
            && info.step < c.refine_stop
            && info.step.is_multiple_of(c.refine_every)
    }

    /// Position noise: Σ ε · lr · noise_lr · gate(opacity), concentrated on transparent splats.
    fn noise_scale(&self, info: &StepInfo) -> f32 {
        info.lr_position * self.cfg.noise_lr
    }

    fn refine(
        &mut self,
        _info: &StepInfo,
        model: &mut Model,
        rng: &mut ChaCha8Rng,
    ) -> RefineReport {
        let c = self.cfg.clone();
        let mut report = RefineReport::default();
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
        report
    }

    fn state(&self) -> serde_json::Value {
        serde_json::Value::Null
    }

    fn restore(&mut self, _state: &serde_json::Value) -> Result<(), String> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use glam::{Quat, Vec3};
    use rand::SeedableRng;
    use splat_render::backward::SplatGrads;

    use super::*;
    use gaussians::Gaussians;

    /// `n` splats along x; those listed in `dead` nearly transparent, the rest at opacity 0.6.
    fn model(n: usize, dead: &[usize]) -> Model {
        let mut g = Gaussians::with_degree(0);
        for i in 0..n {
            let o: f32 = if dead.contains(&i) { 0.001 } else { 0.6 };
            g.push(
                Vec3::new(i as f32, 0.0, 0.0),
                Vec3::splat(0.1f32.ln()),
                Quat::IDENTITY,
                logit(o),
                &[[0.1, 0.2, 0.3]],
            );
        }
        Model::new(g)
    }

    fn cfg() -> McmcConfig {
        McmcConfig {
            cap_max: 1000,
            refine_start: 0,
            refine_stop: 1000,
            refine_every: 10,
            min_opacity: 0.005,
            grow_rate: 1.5,
            noise_lr: 0.0,
            opacity_reg: 0.01,
            scale_reg: 0.01,
        }
    }

    fn info(step: u32) -> StepInfo {
        StepInfo {
            step,
            steps: 1_000,
            scene_scale: 1.0,
            lr_position: 1e-3,
        }
    }

    fn grads(n: usize) -> SplatGrads {
        SplatGrads {
            means_opacity: vec![[0.0; 4]; n],
            log_scales_grad2d: vec![[0.0; 4]; n],
            rotations: vec![[0.0; 4]; n],
            sh: vec![0.0; 3 * n],
        }
    }

    #[test]
    fn dead_splats_move_onto_live_ones_and_the_set_grows_with_the_opacity_rule() {
        let mut m = model(10, &[2, 5, 7]);
        let mut s = McmcStrategy::new(cfg());
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let r =
            crate::strategy::after_optimizer_step(&mut s, &info(10), &mut m, &grads(10), &mut rng);
        assert_eq!((r.relocated, r.added), (3, 5), "{r:?}");
        assert_eq!(m.len(), 15);
        // No splat is left below the threshold, and every copy sits on a formerly live splat.
        for i in 0..m.len() {
            let o = sigmoid(m.splats.opacity_logits[i]);
            assert!(o > 0.005 && o <= 0.6 + 1e-6, "splat {i}: opacity {o}");
            let x = m.splats.means[i].x;
            assert!(
                ![2.0, 5.0, 7.0].contains(&x),
                "splat {i} still on a dead one"
            );
        }
        // A live splat shared by k copies: each has 1 - (1 - 0.6)^(1/k).
        let mut by_x = std::collections::BTreeMap::<i32, Vec<f32>>::new();
        for i in 0..m.len() {
            by_x.entry(m.splats.means[i].x as i32)
                .or_default()
                .push(sigmoid(m.splats.opacity_logits[i]));
        }
        for (x, os) in by_x {
            let want = 1.0 - 0.4f32.powf(1.0 / os.len() as f32);
            for o in os {
                assert!((o - want).abs() < 1e-4, "x = {x}: {o} vs {want}");
            }
        }
    }

    #[test]
    fn growth_stops_at_the_cap_and_outside_the_refine_window() {
        let mut m = model(10, &[]);
        let mut s = McmcStrategy::new(McmcConfig {
            cap_max: 12,
            ..cfg()
        });
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        assert_eq!(
            crate::strategy::after_optimizer_step(&mut s, &info(10), &mut m, &grads(10), &mut rng)
                .added,
            2
        );
        assert_eq!(
            crate::strategy::after_optimizer_step(&mut s, &info(20), &mut m, &grads(12), &mut rng)
                .added,
            0
        );
        let mut s = McmcStrategy::new(cfg());
        let r =
            crate::strategy::after_optimizer_step(&mut s, &info(15), &mut m, &grads(12), &mut rng);
        assert_eq!(
            (r.added, r.relocated, m.len()),
            (0, 0, 12),
            "not a refine step"
        );
    }

    #[test]
    fn same_seed_same_result() {
        let run = || {
            let mut m = model(20, &[1, 4, 9, 16]);
            let mut s = McmcStrategy::new(McmcConfig {
                noise_lr: 5e5,
                ..cfg()
            });
            let mut rng = ChaCha8Rng::seed_from_u64(11);
            for step in [10, 11, 20] {
                let n = m.len();
                crate::strategy::after_optimizer_step(
                    &mut s,
                    &info(step),
                    &mut m,
                    &grads(n),
                    &mut rng,
                );
            }
            m.splats.means
        };
        assert_eq!(run(), run());
    }

    #[test]
    fn noise_moves_transparent_splats_and_leaves_opaque_ones() {
        let mut m = model(2, &[]);
        m.splats.opacity_logits = vec![logit(0.99), logit(0.002)];
        let before = m.splats.means.clone();
        let mut s = McmcStrategy::new(McmcConfig {
            noise_lr: 5e5,
            refine_stop: 0,
            ..cfg()
        });
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        crate::strategy::after_optimizer_step(&mut s, &info(1), &mut m, &grads(2), &mut rng);
        assert_eq!(
            m.splats.means[0], before[0],
            "an opaque splat does not move"
        );
        assert!(
            (m.splats.means[1] - before[1]).length() > 1e-4,
            "a transparent one does"
        );
    }

    #[test]
    fn regularisers_push_opacity_and_scale_down() {
        let m = model(4, &[]);
        let mut g = grads(4);
        crate::strategy::regularise(&McmcStrategy::new(cfg()).regularisers(), &m, &mut g);
        for i in 0..4 {
            assert!(g.means_opacity[i][3] > 0.0);
            assert!(g.log_scales_grad2d[i][..3].iter().all(|v| *v > 0.0));
        }
    }
}
