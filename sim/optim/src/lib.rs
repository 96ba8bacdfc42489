//! Adam (PyTorch's update, CleanRL's `eps = 1e-5`) with global gradient-norm clipping (PyTorch's
//! `clip_grad_norm_`), over candle `Var`s. candle computes the gradients; the update runs over each parameter's
//! values in plain loops: one pass per parameter instead of a dozen small tensor ops (a tenth of the step time
//! at these network sizes), and the moments are plain vectors that a checkpoint keeps for an exact `--resume`
//! (`candle_nn::AdamW` keeps them private).

use candle_core::backprop::GradStore;
use candle_core::{Tensor, Var};

pub struct Adam {
    pub vars: Vec<Var>,
    /// First and second moments per parameter, flattened.
    pub m: Vec<Vec<f32>>,
    pub v: Vec<Vec<f32>>,
    pub t: u64,
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
}

impl Adam {
    pub fn new(vars: Vec<Var>, lr: f64, eps: f64) -> candle_core::Result<Self> {
        let m: Vec<Vec<f32>> = vars.iter().map(|v| vec![0.0; v.elem_count()]).collect();
        Ok(Self {
            v: m.clone(),
            m,
            vars,
            t: 0,
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps,
        })
    }

    /// One Adam step; gradients are first scaled so their global L2 norm is at most `max_norm`. Returns the
    /// norm before clipping. A parameter without a gradient is left as it is.
    pub fn step(&mut self, grads: &GradStore, max_norm: f64) -> candle_core::Result<f64> {
        let mut gs: Vec<Option<Vec<f32>>> = Vec::with_capacity(self.vars.len());
        let mut sq = 0.0f64;
        for var in &self.vars {
            let g = match grads.get(var.as_tensor()) {
                Some(g) => Some(g.flatten_all()?.to_vec1::<f32>()?),
                None => None,
            };
            if let Some(g) = &g {
                sq += g.iter().map(|&x| x as f64 * x as f64).sum::<f64>();
            }
            gs.push(g);
        }
        let norm = sq.sqrt();
        let clip = if norm > max_norm {
            (max_norm / (norm + 1e-6)) as f32
        } else {
            1.0
        };
        self.t += 1;
        let (b1, b2) = (self.beta1 as f32, self.beta2 as f32);
        let bc1 = 1.0 - self.beta1.powi(self.t as i32);
        let bc2 = 1.0 - self.beta2.powi(self.t as i32);
        let step = (self.lr / bc1) as f32;
        let bc2_sqrt = bc2.sqrt() as f32;
        let eps = self.eps as f32;
        for (k, var) in self.vars.iter().enumerate() {
            let Some(g) = &gs[k] else {
                continue;
            };
            let mut p = var.as_tensor().flatten_all()?.to_vec1::<f32>()?;
            let (m, v) = (&mut self.m[k], &mut self.v[k]);
            for i in 0..p.len() {
                let gi = g[i] * clip;
                m[i] = b1 * m[i] + (1.0 - b1) * gi;
                v[i] = b2 * v[i] + (1.0 - b2) * gi * gi;
                p[i] -= step * m[i] / (v[i].sqrt() / bc2_sqrt + eps);
            }
            var.set(&Tensor::from_vec(p, var.shape(), var.device())?)?;
        }
        Ok(norm)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    #[test]
    fn first_step_moves_by_lr_and_clipping_scales() {
        let x = Var::new(&[1.0f32, -2.0], &Device::Cpu).unwrap();
        let mut adam = Adam::new(vec![x.clone()], 0.1, 1e-8).unwrap();
        // loss = 3 x0 + 4 x1: gradient (3, 4), norm 5.
        let w = Tensor::new(&[3.0f32, 4.0], &Device::Cpu).unwrap();
        let loss = (x.as_tensor() * &w).unwrap().sum_all().unwrap();
        let grads = loss.backward().unwrap();
        let norm = adam.step(&grads, 1.0).unwrap();
        assert!((norm - 5.0).abs() < 1e-5);
        // Adam's first step is lr * sign(g), whatever the scale.
        let v = x.as_tensor().to_vec1::<f32>().unwrap();
        assert!(
            (v[0] - 0.9).abs() < 1e-5 && (v[1] + 2.1).abs() < 1e-5,
            "{v:?}"
        );
        // The second step follows PyTorch's formula.
        let grads = (x.as_tensor() * &w)
            .unwrap()
            .sum_all()
            .unwrap()
            .backward()
            .unwrap();
        adam.step(&grads, 100.0).unwrap();
        let (g, b1, b2): (f64, f64, f64) = (3.0, 0.9, 0.999);
        let g0 = g * 0.2; // first step clipped to norm 1
        let m = b1 * (1.0 - b1) * g0 + (1.0 - b1) * g;
        let v2 = b2 * (1.0 - b2) * g0 * g0 + (1.0 - b2) * g * g;
        let expect = 0.9 - 0.1 / (1.0 - b1 * b1) * m / ((v2 / (1.0 - b2 * b2)).sqrt() + 1e-8);
        let got = x.as_tensor().to_vec1::<f32>().unwrap()[0] as f64;
        assert!((got - expect).abs() < 1e-5, "{got} vs {expect}");
    }
}
