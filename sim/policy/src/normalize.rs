//! Running mean and variance (Chan et al.'s parallel update, as Gymnasium's `RunningMeanStd`), and the two
//! normalising wrappers of CleanRL's spec: observations (clipped to ±clip) and rewards scaled by the standard
//! deviation of the discounted return (clipped to ±clip).

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunningMeanStd {
    pub mean: Vec<f64>,
    pub var: Vec<f64>,
    pub count: f64,
}

impl RunningMeanStd {
    /// Gymnasium starts at count 1e-4 (mean 0, variance 1).
    pub fn new(dim: usize) -> Self {
        Self {
            mean: vec![0.0; dim],
            var: vec![1.0; dim],
            count: 1e-4,
        }
    }

    /// Merge a batch of `rows` (each `mean.len()` long, row-major).
    pub fn update(&mut self, rows: &[f64]) {
        let d = self.mean.len();
        let n = rows.len() / d;
        if n == 0 {
            return;
        }
        let mut bm = vec![0.0; d];
        for r in rows.chunks_exact(d) {
            for (m, x) in bm.iter_mut().zip(r) {
                *m += x;
            }
        }
        bm.iter_mut().for_each(|m| *m /= n as f64);
        let mut bv = vec![0.0; d];
        for r in rows.chunks_exact(d) {
            for ((v, x), m) in bv.iter_mut().zip(r).zip(&bm) {
                *v += (x - m) * (x - m);
            }
        }
        bv.iter_mut().for_each(|v| *v /= n as f64);
        let (na, nb) = (self.count, n as f64);
        let tot = na + nb;
        for k in 0..d {
            let delta = bm[k] - self.mean[k];
            let m2 = self.var[k] * na + bv[k] * nb + delta * delta * na * nb / tot;
            self.mean[k] += delta * nb / tot;
            self.var[k] = m2 / tot;
        }
        self.count = tot;
    }

    /// `clip((x − mean) / sqrt(var + 1e-8))`, per dimension.
    pub fn normalize(&self, x: &[f64], clip: f64, out: &mut Vec<f32>) {
        out.extend(
            x.iter()
                .zip(self.mean.iter().zip(&self.var))
                .map(|(x, (m, v))| ((x - m) / (v + 1e-8).sqrt()).clamp(-clip, clip) as f32),
        );
    }
}

/// Reward scaling by the running standard deviation of the discounted return, one return per environment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RewardScaler {
    pub rms: RunningMeanStd,
    pub returns: Vec<f64>,
    pub gamma: f64,
}

impl RewardScaler {
    pub fn new(envs: usize, gamma: f64) -> Self {
        Self {
            rms: RunningMeanStd::new(1),
            returns: vec![0.0; envs],
            gamma,
        }
    }

    /// Scale one step's rewards of all environments (updates the statistics; `done[e]` restarts env e's return).
    pub fn scale(&mut self, rewards: &[f64], done: &[bool], clip: f64) -> Vec<f64> {
        for (g, r) in self.returns.iter_mut().zip(rewards) {
            *g = *g * self.gamma + r;
        }
        self.rms.update(&self.returns);
        let sd = (self.rms.var[0] + 1e-8).sqrt();
        let out = rewards
            .iter()
            .map(|r| (r / sd).clamp(-clip, clip))
            .collect();
        for (g, d) in self.returns.iter_mut().zip(done) {
            if *d {
                *g = 0.0;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batches_merge_to_the_whole_set() {
        let xs: Vec<f64> = (0..50).map(|i| ((i * 37) % 11) as f64 - 3.0).collect();
        let mut a = RunningMeanStd::new(1);
        a.update(&xs[..20]);
        a.update(&xs[20..]);
        let mean = xs.iter().sum::<f64>() / 50.0;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 50.0;
        assert!((a.mean[0] - mean).abs() < 1e-4, "{} vs {mean}", a.mean[0]);
        assert!((a.var[0] - var).abs() < 1e-3, "{} vs {var}", a.var[0]);
        let mut out = Vec::new();
        a.normalize(&[1e9], 10.0, &mut out);
        assert_eq!(out, vec![10.0]);
    }
}
