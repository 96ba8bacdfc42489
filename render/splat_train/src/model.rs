//! What training optimises: the raw splat parameters (as [`Gaussians`], SH at the full degree) and one Adam state
//! per parameter group, kept row-aligned so densification can clone, split and prune splats with their state.

use gaussians::Gaussians;
use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};
use splat_render::backward::SplatGrads;

use crate::config::TrainConfig;

/// First and second moments of one parameter group, `stride` values per splat.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AdamState {
    pub stride: usize,
    pub m: Vec<f32>,
    pub v: Vec<f32>,
}

impl AdamState {
    fn new(stride: usize, n: usize) -> Self {
        Self {
            stride,
            m: vec![0.0; stride * n],
            v: vec![0.0; stride * n],
        }
    }

    /// One Adam step on `params` with gradient `grad` (bias-corrected for step `t`, 1-based).
    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        params: &mut [f32],
        grad: &[f32],
        lr: f32,
        b1: f32,
        b2: f32,
        eps: f32,
        t: u32,
    ) {
        let bc1 = 1.0 - b1.powi(t as i32);
        let bc2 = 1.0 - b2.powi(t as i32);
        for i in 0..params.len() {
            let g = grad[i];
            self.m[i] = b1 * self.m[i] + (1.0 - b1) * g;
            self.v[i] = b2 * self.v[i] + (1.0 - b2) * g * g;
            let mh = self.m[i] / bc1;
            let vh = self.v[i] / bc2;
            params[i] -= lr * mh / (vh.sqrt() + eps);
        }
    }

    fn gather(&self, rows: &[usize]) -> Self {
        let s = self.stride;
        let mut out = Self::new(s, 0);
        for &r in rows {
            out.m.extend_from_slice(&self.m[r * s..(r + 1) * s]);
            out.v.extend_from_slice(&self.v[r * s..(r + 1) * s]);
        }
        out
    }

    fn zero_rows(&mut self, rows: &[usize]) {
        let s = self.stride;
        for &r in rows {
            self.m[r * s..(r + 1) * s].fill(0.0);
            self.v[r * s..(r + 1) * s].fill(0.0);
        }
    }
}

/// Parameter groups, in the order of [`Model::adam`].
pub const GROUPS: [&str; 6] = [
    "means",
    "log_scales",
    "rotations",
    "opacities",
    "sh0",
    "sh_rest",
];

#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    pub splats: Gaussians,
    pub adam: [AdamState; 6],
}

impl Model {
    pub fn new(splats: Gaussians) -> Self {
        let n = splats.len();
        let k = splats.coeffs_per_splat();
        Self {
            adam: [
                AdamState::new(3, n),
                AdamState::new(3, n),
                AdamState::new(4, n),
                AdamState::new(1, n),
                AdamState::new(3, n),
                AdamState::new(3 * (k - 1), n),
            ],
            splats,
        }
    }

    pub fn len(&self) -> usize {
        self.splats.len()
    }

    pub fn is_empty(&self) -> bool {
        self.splats.is_empty()
    }

    /// The splats at SH degree `degree` (higher bands dropped), as the renderer takes them.
    pub fn at_degree(&self, degree: u32) -> Gaussians {
        let g = &self.splats;
        if degree >= g.sh_degree {
            return g.clone();
        }
        let k_full = g.coeffs_per_splat();
        let k = gaussians::sh::num_coeffs(degree);
        let mut out = g.clone();
        out.sh_degree = degree;
        out.sh = (0..g.len())
            .flat_map(|i| g.sh[i * k_full..i * k_full + k].iter().copied())
            .collect();
        out
    }

    /// The splats `rows` (in order, repeats allowed) with their optimiser state.
    pub fn gather(&self, rows: &[usize]) -> Self {
        let g = &self.splats;
        let mut out = Gaussians::with_degree(g.sh_degree);
        for &r in rows {
            out.push(
                g.means[r],
                g.log_scales[r],
                g.rotations[r],
                g.opacity_logits[r],
                g.sh_of(r),
            );
        }

        Self {
            adam: std::array::from_fn(|i| self.adam[i].gather(rows)),
            splats: out,
        }
    }

    /// Reset the optimiser state of `rows` (new splats from clones and splits start fresh).
    pub fn reset_state(&mut self, rows: &[usize]) {
        for a in &mut self.adam {
            a.zero_rows(rows);
        }
    }

    /// One Adam step for every group with the renderer's gradients (SH above the active degree get zero gradient).
    pub fn adam_step(
        &mut self,
        grads: &SplatGrads,
        active_degree: u32,
        lr_position: f32,
        cfg: &TrainConfig,
        t: u32,
    ) {
        let n = self.len();
        let k_full = self.splats.coeffs_per_splat();
        let k_active = gaussians::sh::num_coeffs(active_degree);
        assert!(
            grads.means_opacity.len() == n && grads.sh.len() == n * k_active * 3,
            "gradients for {} splats ({} SH values) do not fit the model's {n} splats at degree {active_degree}",
            grads.means_opacity.len(),
            grads.sh.len()
        );
        let (b1, b2, eps) = (cfg.adam_beta1, cfg.adam_beta2, cfg.adam_eps);
        let g = &mut self.splats;

        let mut p: Vec<f32> = g.means.iter().flat_map(|v| v.to_array()).collect();
        let d: Vec<f32> = grads
            .means_opacity
            .iter()
            .flat_map(|v| [v[0], v[1], v[2]])
            .collect();
        self.adam[0].step(&mut p, &d, lr_position, b1, b2, eps, t);
        g.means = p.chunks(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect();

        let mut p: Vec<f32> = g.log_scales.iter().flat_map(|v| v.to_array()).collect();
        let d: Vec<f32> = grads
            .log_scales_grad2d
            .iter()
            .flat_map(|v| [v[0], v[1], v[2]])
            .collect();
        self.adam[1].step(&mut p, &d, cfg.lr_scale, b1, b2, eps, t);
        g.log_scales = p.chunks(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect();

        let mut p: Vec<f32> = g
            .rotations
            .iter()
            .flat_map(|q| [q.w, q.x, q.y, q.z])
            .collect();
        let d: Vec<f32> = grads.rotations.iter().flat_map(|q| *q).collect();
        self.adam[2].step(&mut p, &d, cfg.lr_rotation, b1, b2, eps, t);
        g.rotations = p
            .chunks(4)
            .map(|c| Quat::from_xyzw(c[1], c[2], c[3], c[0]))
            .collect();

        let d: Vec<f32> = grads.means_opacity.iter().map(|v| v[3]).collect();
        self.adam[3].step(&mut g.opacity_logits, &d, cfg.lr_opacity, b1, b2, eps, t);

        // SH: the renderer's gradient covers the active coefficients.
        let mut dc: Vec<f32> = (0..n).flat_map(|i| g.sh[i * k_full]).collect();
        let ddc: Vec<f32> = (0..n)
            .flat_map(|i| [0, 1, 2].map(|c| grads.sh[i * k_active * 3 + c]))
            .collect();
        self.adam[4].step(&mut dc, &ddc, cfg.lr_sh0, b1, b2, eps, t);
        if k_full > 1 {
            let mut rest: Vec<f32> = (0..n)
                .flat_map(|i| {
                    g.sh[i * k_full + 1..(i + 1) * k_full]
                        .iter()
                        .flatten()
                        .copied()
                        .collect::<Vec<_>>()
                })
                .collect();
            let mut drest = vec![0.0f32; rest.len()];
            for i in 0..n {
                for j in 1..k_active {
                    for c in 0..3 {
                        drest[i * 3 * (k_full - 1) + (j - 1) * 3 + c] =
                            grads.sh[(i * k_active + j) * 3 + c];
                    }
                }
            }
            self.adam[5].step(&mut rest, &drest, cfg.lr_sh_rest, b1, b2, eps, t);
            for i in 0..n {
                for j in 1..k_full {
                    let at = i * 3 * (k_full - 1) + (j - 1) * 3;
                    g.sh[i * k_full + j] = [rest[at], rest[at + 1], rest[at + 2]];
                }
            }
        }
        for i in 0..n {
            g.sh[i * k_full] = [dc[i * 3], dc[i * 3 + 1], dc[i * 3 + 2]];
        }
    }

    /// The first non-finite parameter, if any (group name and splat).
    pub fn first_non_finite(&self) -> Option<(&'static str, usize)> {
        let g = &self.splats;
        let k = g.coeffs_per_splat();
        (0..g.len()).find_map(|i| {
            if !g.means[i].is_finite() {
                Some(("means", i))
            } else if !g.log_scales[i].is_finite() {
                Some(("log_scales", i))
            } else if !g.rotations[i].is_finite() {
                Some(("rotations", i))
            } else if !g.opacity_logits[i].is_finite() {
                Some(("opacities", i))
            } else if g.sh[i * k..(i + 1) * k]
                .iter()
                .flatten()
                .any(|v| !v.is_finite())
            {
                Some(("sh", i))
            } else {
                None
            }
        })
    }
}
