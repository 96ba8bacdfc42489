//! What training optimises: the raw splat parameters (as [`Gaussians`], SH at the full degree) and one Adam state
//! per parameter group, kept row-aligned so densification can clone, split and prune splats with their state.

use gaussians::Gaussians;
use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};
use splat_render::backward::SplatGrads;
use splat_render::optim::AdamMoments;
use splat_render::reference_optim::{AdamConsts, adam_update, position_noise};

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

    /// One Adam step on `params` with gradient `grad` ([`adam_update`] per value).
    fn step(&mut self, params: &mut [f32], grad: &[f32], lr: f32, c: &AdamConsts) {
        for i in 0..params.len() {
            adam_update(
                &mut params[i],
                &mut self.m[i],
                &mut self.v[i],
                grad[i],
                lr,
                c,
            );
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
        let c = &AdamConsts::new(cfg.adam_beta1, cfg.adam_beta2, cfg.adam_eps, t);
        let g = &mut self.splats;

        let mut p: Vec<f32> = g.means.iter().flat_map(|v| v.to_array()).collect();
        let d: Vec<f32> = grads
            .means_opacity
            .iter()
            .flat_map(|v| [v[0], v[1], v[2]])
            .collect();
        self.adam[0].step(&mut p, &d, lr_position, c);
        g.means = p.chunks(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect();

        let mut p: Vec<f32> = g.log_scales.iter().flat_map(|v| v.to_array()).collect();
        let d: Vec<f32> = grads
            .log_scales_grad2d
            .iter()
            .flat_map(|v| [v[0], v[1], v[2]])
            .collect();
        self.adam[1].step(&mut p, &d, cfg.lr_scale, c);
        g.log_scales = p.chunks(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect();

        let mut p: Vec<f32> = g
            .rotations
            .iter()
            .flat_map(|q| [q.w, q.x, q.y, q.z])
            .collect();
        let d: Vec<f32> = grads.rotations.iter().flat_map(|q| *q).collect();
        self.adam[2].step(&mut p, &d, cfg.lr_rotation, c);
        g.rotations = p
            .chunks(4)
            .map(|c| Quat::from_xyzw(c[1], c[2], c[3], c[0]))
            .collect();

        let d: Vec<f32> = grads.means_opacity.iter().map(|v| v[3]).collect();
        self.adam[3].step(&mut g.opacity_logits, &d, cfg.lr_opacity, c);

        // SH: the renderer's gradient covers the active coefficients.
        let mut dc: Vec<f32> = (0..n).flat_map(|i| g.sh[i * k_full]).collect();
        let ddc: Vec<f32> = (0..n)
            .flat_map(|i| [0, 1, 2].map(|c| grads.sh[i * k_active * 3 + c]))
            .collect();
        self.adam[4].step(&mut dc, &ddc, cfg.lr_sh0, c);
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
            self.adam[5].step(&mut rest, &drest, cfg.lr_sh_rest, c);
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

    /// Move each splat by [`position_noise`] of its draw `eps[i]` (xyz) at `scale`.
    pub fn add_position_noise(&mut self, eps: &[[f32; 4]], scale: f32) {
        let g = &mut self.splats;
        for (i, e) in eps.iter().enumerate().take(g.len()) {
            g.means[i] += position_noise(
                g.log_scales[i],
                g.rotations[i],
                g.opacity_logits[i],
                Vec3::new(e[0], e[1], e[2]),
                scale,
            );
        }
    }

    /// The Adam moments in the GPU step's layout ([`AdamMoments`]).
    pub fn moments(&self) -> AdamMoments {
        let n = self.len();
        let k = self.splats.coeffs_per_splat();
        let a = &self.adam;
        let row = |g: usize, i: usize, from: &[f32], width: usize| -> [f32; 4] {
            let s = a[g].stride;
            let mut out = [0.0; 4];
            out[..width].copy_from_slice(&from[i * s..i * s + width]);
            out
        };
        let splat = (0..n)
            .map(|i| {
                let mut mo = [row(0, i, &a[0].m, 3), row(0, i, &a[0].v, 3)];
                mo[0][3] = a[3].m[i];
                mo[1][3] = a[3].v[i];
                [
                    mo[0],
                    mo[1],
                    row(1, i, &a[1].m, 3),
                    row(1, i, &a[1].v, 3),
                    row(2, i, &a[2].m, 4),
                    row(2, i, &a[2].v, 4),
                ]
            })
            .collect();
        let mut sh = Vec::with_capacity(n * k * 3);
        for i in 0..n {
            for j in 0..k * 3 {
                sh.push(if j < 3 {
                    [a[4].m[i * 3 + j], a[4].v[i * 3 + j]]
                } else {
                    let at = i * 3 * (k - 1) + j - 3;
                    [a[5].m[at], a[5].v[at]]
                });
            }
        }
        AdamMoments { splat, sh }
    }

    /// A model of `splats` with the moments `m` ([`Model::moments`]'s layout).
    pub fn from_moments(splats: Gaussians, m: &AdamMoments) -> Self {
        let mut model = Self::new(splats);
        let n = model.len();
        let k = model.splats.coeffs_per_splat();
        let a = &mut model.adam;
        for (i, r) in m.splat.iter().enumerate().take(n) {
            a[0].m[i * 3..i * 3 + 3].copy_from_slice(&r[0][..3]);
            a[0].v[i * 3..i * 3 + 3].copy_from_slice(&r[1][..3]);
            a[1].m[i * 3..i * 3 + 3].copy_from_slice(&r[2][..3]);
            a[1].v[i * 3..i * 3 + 3].copy_from_slice(&r[3][..3]);
            a[3].m[i] = r[0][3];
            a[3].v[i] = r[1][3];
            a[2].m[i * 4..i * 4 + 4].copy_from_slice(&r[4]);
            a[2].v[i * 4..i * 4 + 4].copy_from_slice(&r[5]);
        }
        for i in 0..n {
            for j in 0..k * 3 {
                let [mm, vv] = m.sh[i * k * 3 + j];
                if j < 3 {
                    a[4].m[i * 3 + j] = mm;
                    a[4].v[i * 3 + j] = vv;
                } else {
                    let at = i * 3 * (k - 1) + j - 3;
                    a[5].m[at] = mm;
                    a[5].v[at] = vv;
                }
            }
        }
        model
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moments_in_the_gpu_layout_round_trip() {
        let mut g = Gaussians::with_degree(2);
        for i in 0..5 {
            let f = i as f32;
            g.push(
                Vec3::splat(f),
                Vec3::splat(-f),
                Quat::IDENTITY,
                f,
                &[[f; 3]; 9],
            );
        }
        let mut m = Model::new(g);
        let mut x = 0.0;
        for a in &mut m.adam {
            for v in a.m.iter_mut().chain(a.v.iter_mut()) {
                x += 1.0;
                *v = x;
            }
        }
        let gpu = m.moments();
        assert_eq!((gpu.splat.len(), gpu.sh.len()), (5, 5 * 9 * 3));
        // Opacity moments ride in the means' fourth lane, the log-scales' fourth lane is unused.
        assert_eq!(gpu.splat[1][0][3], m.adam[3].m[1]);
        assert_eq!(gpu.splat[1][2][3], 0.0);
        assert_eq!(Model::from_moments(m.splats.clone(), &gpu), m);
    }
}
