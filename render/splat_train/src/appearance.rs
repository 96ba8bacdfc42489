//! Per-image appearance compensation: drone cameras change exposure and white balance from frame to frame (DJI
//! auto-exposure), and splats trained without a model of it bake each photo's exposure into the scene as floaters
//! and blotches. Each training view gets an affine colour transform `c' = M c + b` (M 3x3, b 3; identity at the
//! start) applied to the render before the loss and optimised with Adam alongside the splats; a small pull towards
//! identity keeps the scene, not the transforms, responsible for colour. Novel views (and the held-out evaluation)
//! are rendered without it: it models the camera, not the site.

use glam::{Mat3, Vec3};
use serde::{Deserialize, Serialize};

/// Parameters per view: M row-major (9), then b (3).
pub const PARAMS: usize = 12;

const IDENTITY: [f32; PARAMS] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0];

/// The transforms of all training views and their Adam moments (kept in checkpoints for exact resume).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Appearance {
    pub params: Vec<[f32; PARAMS]>,
    m: Vec<[f32; PARAMS]>,
    v: Vec<[f32; PARAMS]>,
    steps: Vec<u32>,
}

/// Hyper-parameters of the compensation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct AppearanceConfig {
    /// Learn the per-view transforms (false: the render is compared with the photo as is).
    pub enabled: bool,
    /// Adam learning rate of the transforms.
    pub lr: f32,
    /// Weight of the pull towards identity, `reg * (|M - I|^2 + |b|^2)`.
    pub reg: f32,
    /// Steps before the transforms start to learn (the scene first gets its colours right).
    pub start: u32,
}

impl Default for AppearanceConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            lr: 1e-3,
            reg: 1e-2,
            start: 100,
        }
    }
}

fn mat(p: &[f32; PARAMS]) -> (Mat3, Vec3) {
    (
        Mat3::from_cols_array(&[p[0], p[3], p[6], p[1], p[4], p[7], p[2], p[5], p[8]]),
        Vec3::new(p[9], p[10], p[11]),
    )
}

impl Appearance {
    pub fn new(views: usize) -> Self {
        Self {
            params: vec![IDENTITY; views],
            m: vec![[0.0; PARAMS]; views],
            v: vec![[0.0; PARAMS]; views],
            steps: vec![0; views],
        }
    }

    /// The render as view `view`'s camera would have recorded it.
    pub fn apply(&self, view: usize, rgb: &[Vec3]) -> Vec<Vec3> {
        let (m, b) = mat(&self.params[view]);
        rgb.iter().map(|c| m * *c + b).collect()
    }

    /// Given dL/d(applied render), returns dL/d(render) and dL/d(params) (including the pull towards identity).
    pub fn backward(
        &self,
        view: usize,
        rgb: &[Vec3],
        grad_out: &[Vec3],
        reg: f32,
    ) -> (Vec<Vec3>, [f32; PARAMS]) {
        let p = &self.params[view];
        let (m, _) = mat(p);
        let mt = m.transpose();
        let mut gp = [0.0f32; PARAMS];
        let grad_in = rgb
            .iter()
            .zip(grad_out)
            .map(|(c, g)| {
                for r in 0..3 {
                    for k in 0..3 {
                        gp[3 * r + k] += g[r] * c[k];
                    }
                    gp[9 + r] += g[r];
                }
                mt * *g
            })
            .collect();
        for (i, g) in gp.iter_mut().enumerate() {
            *g += 2.0 * reg * (p[i] - IDENTITY[i]);
        }
        (grad_in, gp)
    }

    /// One Adam step (PyTorch's update) on view `view`'s transform.
    pub fn adam_step(
        &mut self,
        view: usize,
        grad: &[f32; PARAMS],
        lr: f32,
        beta1: f32,
        beta2: f32,
        eps: f32,
    ) {
        self.steps[view] += 1;
        let t = self.steps[view] as i32;
        let (bc1, bc2) = (1.0 - beta1.powi(t), 1.0 - beta2.powi(t));
        let moments = self.m[view].iter_mut().zip(self.v[view].iter_mut());
        for ((p, g), (m, v)) in self.params[view].iter_mut().zip(grad).zip(moments) {
            *m = beta1 * *m + (1.0 - beta1) * g;
            *v = beta2 * *v + (1.0 - beta2) * g * g;
            *p -= lr * (*m / bc1) / ((*v / bc2).sqrt() + eps);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identity_at_the_start_and_gradients_match_finite_differences() {
        let mut a = Appearance::new(2);
        let rgb = vec![Vec3::new(0.2, 0.5, 0.7), Vec3::new(0.9, 0.1, 0.3)];
        assert_eq!(a.apply(1, &rgb), rgb);
        a.params[0] = [
            1.1, 0.05, -0.02, 0.01, 0.9, 0.03, -0.04, 0.02, 1.2, 0.05, -0.03, 0.02,
        ];
        let target = [Vec3::new(0.3, 0.4, 0.6), Vec3::new(0.8, 0.2, 0.35)];
        // L = 0.5 * sum |apply - target|^2
        let loss = |a: &Appearance, rgb: &[Vec3]| -> f32 {
            a.apply(0, rgb)
                .iter()
                .zip(&target)
                .map(|(c, t)| 0.5 * (*c - *t).length_squared())
                .sum()
        };
        let out = a.apply(0, &rgb);
        let g: Vec<Vec3> = out.iter().zip(&target).map(|(c, t)| *c - *t).collect();
        let (gin, gp) = a.backward(0, &rgb, &g, 0.0);
        let h = 1e-3;
        for (i, g) in gp.iter().enumerate() {
            let (mut ap, mut am) = (a.clone(), a.clone());
            ap.params[0][i] += h;
            am.params[0][i] -= h;
            let fd = (loss(&ap, &rgb) - loss(&am, &rgb)) / (2.0 * h);
            assert!((fd - g).abs() < 1e-3, "param {i}: {fd} vs {g}");
        }
        for k in 0..3 {
            let (mut rp, mut rm) = (rgb.clone(), rgb.clone());
            rp[1][k] += h;
            rm[1][k] -= h;
            let fd = (loss(&a, &rp) - loss(&a, &rm)) / (2.0 * h);
            assert!(
                (fd - gin[1][k]).abs() < 1e-3,
                "rgb {k}: {fd} vs {}",
                gin[1][k]
            );
        }
    }

    #[test]
    fn adam_learns_an_exposure_change() {
        // The photo is the render at 1.4x exposure: the transform must find it.
        let mut a = Appearance::new(1);
        let rgb: Vec<Vec3> = (0..64)
            .map(|i| Vec3::splat(i as f32 / 100.0) * Vec3::new(1.0, 0.8, 0.6))
            .collect();
        let photo: Vec<Vec3> = rgb.iter().map(|c| *c * 1.4).collect();
        for _ in 0..2000 {
            let out = a.apply(0, &rgb);
            let g: Vec<Vec3> = out
                .iter()
                .zip(&photo)
                .map(|(c, p)| (*c - *p) / 64.0)
                .collect();
            let (_, gp) = a.backward(0, &rgb, &g, 0.0);
            a.adam_step(0, &gp, 1e-2, 0.9, 0.999, 1e-15);
        }
        let err: f32 = a
            .apply(0, &rgb)
            .iter()
            .zip(&photo)
            .map(|(c, p)| (*c - *p).length())
            .fold(0.0, f32::max);
        assert!(err < 0.02, "max colour error {err}");
    }
}
