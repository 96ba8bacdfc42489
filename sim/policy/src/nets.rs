//! The actor and the critic (CleanRL): separate MLPs with tanh hidden layers ([`crate::tanh`]), orthogonal initialisation
//! (gain √2, actor head 0.01, critic head 1.0, biases 0), and a state-independent log standard deviation
//! (initialised at 0). Layers are candle's `Linear` over our `Var`s, so the autodiff sees every parameter.

use candle_core::{D, DType, Device, Tensor, Var};
use candle_nn::{Linear, Module};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::error::PolicyError;

/// `ln(2π) / 2`.
const HALF_LN_2PI: f64 = 0.918_938_533_204_672_8;

/// A `rows x cols` matrix with orthonormal rows or columns times `gain` (PyTorch's `orthogonal_`): the Q of the
/// QR decomposition of a Gaussian matrix, signs fixed by R's diagonal. Row-major.
pub fn orthogonal(rows: usize, cols: usize, gain: f64, rng: &mut ChaCha8Rng) -> Vec<f32> {
    let (r, c) = if rows < cols {
        (cols, rows)
    } else {
        (rows, cols)
    };
    let a = nalgebra::DMatrix::<f64>::from_fn(r, c, |_, _| StandardNormal.sample(rng));
    let qr = a.qr();
    let (mut q, rr) = (qr.q(), qr.r());
    for j in 0..c {
        if rr[(j, j)] < 0.0 {
            q.column_mut(j).neg_mut();
        }
    }
    let q = if rows < cols { q.transpose() } else { q };
    let mut out = Vec::with_capacity(rows * cols);
    for i in 0..rows {
        for j in 0..cols {
            out.push((q[(i, j)] * gain) as f32);
        }
    }
    out
}

/// An MLP: tanh after every layer but the last.
pub struct Mlp {
    layers: Vec<Linear>,
    /// (weight, bias) per layer, in order.
    pub vars: Vec<(Var, Var)>,
}

impl Mlp {
    /// Layer sizes `sizes[0] -> sizes[1] -> ...`; hidden layers get gain √2, the last `head_gain`.
    pub fn new(sizes: &[usize], head_gain: f64, rng: &mut ChaCha8Rng) -> Result<Self, PolicyError> {
        let dev = Device::Cpu;
        let mut vars = Vec::new();
        for k in 0..sizes.len() - 1 {
            let (i, o) = (sizes[k], sizes[k + 1]);
            let gain = if k + 2 == sizes.len() {
                head_gain
            } else {
                std::f64::consts::SQRT_2
            };
            let w = Var::from_vec(orthogonal(o, i, gain, rng), (o, i), &dev)?;
            let b = Var::zeros(o, DType::F32, &dev)?;
            vars.push((w, b));
        }
        Ok(Self::from_vars(vars))
    }

    pub fn from_vars(vars: Vec<(Var, Var)>) -> Self {
        let layers = vars
            .iter()
            .map(|(w, b)| Linear::new(w.as_tensor().clone(), Some(b.as_tensor().clone())))
            .collect();
        Self { layers, vars }
    }

    pub fn forward(&self, x: &Tensor) -> Result<Tensor, PolicyError> {
        let mut h = x.clone();
        for (k, l) in self.layers.iter().enumerate() {
            h = l.forward(&h)?;
            if k + 1 < self.layers.len() {
                h = crate::tanh::tanh(&h)?;
            }
        }
        Ok(h)
    }
}

/// Separate actor (mean of the Gaussian) and critic (state value), and the log-std.
pub struct ActorCritic {
    pub actor: Mlp,
    pub critic: Mlp,
    /// `(1, act_dim)`, state-independent.
    pub log_std: Var,
}

impl ActorCritic {
    pub fn new(
        obs_dim: usize,
        act_dim: usize,
        hidden: &[usize],
        seed: u64,
    ) -> Result<Self, PolicyError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let sizes = |out: usize| {
            let mut s = vec![obs_dim];
            s.extend_from_slice(hidden);
            s.push(out);
            s
        };
        let critic = Mlp::new(&sizes(1), 1.0, &mut rng)?;
        let actor = Mlp::new(&sizes(act_dim), 0.01, &mut rng)?;
        let log_std = Var::zeros((1, act_dim), DType::F32, &Device::Cpu)?;
        Ok(Self {
            actor,
            critic,
            log_std,
        })
    }

    /// Every parameter with a stable name (`actor.0.weight`, ..., `log_std`), in a fixed order.
    pub fn named_vars(&self) -> Vec<(String, Var)> {
        let mut out = Vec::new();
        for (net, mlp) in [("actor", &self.actor), ("critic", &self.critic)] {
            for (k, (w, b)) in mlp.vars.iter().enumerate() {
                out.push((format!("{net}.{k}.weight"), w.clone()));
                out.push((format!("{net}.{k}.bias"), b.clone()));
            }
        }
        out.push(("log_std".into(), self.log_std.clone()));
        out
    }

    /// State values `(n,)` of observations `(n, obs_dim)`.
    pub fn value(&self, obs: &Tensor) -> Result<Tensor, PolicyError> {
        Ok(self.critic.forward(obs)?.squeeze(1)?)
    }

    pub fn mean(&self, obs: &Tensor) -> Result<Tensor, PolicyError> {
        self.actor.forward(obs)
    }
}

/// Log-density `(n,)` of actions `(n, d)` under the diagonal Gaussian `N(mean, exp(log_std)²)`, summed over the
/// action dimensions. The density is that of the sampled (unclipped) action: clipping to the action bounds
/// happens in the environment wrapper, outside the policy's distribution, as in CleanRL.
pub fn log_prob(mean: &Tensor, log_std: &Tensor, actions: &Tensor) -> Result<Tensor, PolicyError> {
    let z = actions.sub(mean)?.broadcast_div(&log_std.exp()?)?;
    let per_dim = (z.sqr()? * -0.5)?.broadcast_sub(log_std)?;
    Ok((per_dim - HALF_LN_2PI)?.sum(D::Minus1)?)
}

/// Entropy of the diagonal Gaussian (the same for every state): `Σ_d (½ + ½ ln 2π + log σ_d)`.
pub fn entropy(log_std: &Tensor) -> Result<Tensor, PolicyError> {
    Ok((log_std + (0.5 + HALF_LN_2PI))?.sum_all()?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orthogonal_rows_and_gain() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        for (r, c) in [(4usize, 6usize), (6, 4)] {
            let w = orthogonal(r, c, 2.0, &mut rng);
            let m = nalgebra::DMatrix::from_row_slice(r, c, &w).map(|x| x as f64);
            let g = if r < c {
                &m * m.transpose()
            } else {
                m.transpose() * &m
            };
            let n = r.min(c);
            for i in 0..n {
                for j in 0..n {
                    let e = if i == j { 4.0 } else { 0.0 };
                    assert!(
                        (g[(i, j)] - e).abs() < 1e-4,
                        "{r}x{c} ({i},{j}) {}",
                        g[(i, j)]
                    );
                }
            }
        }
    }

    #[test]
    fn log_prob_and_entropy_of_a_diagonal_gaussian() {
        let dev = Device::Cpu;
        let mean = Tensor::new(&[[0.5f32, -1.0]], &dev).unwrap();
        let log_std = Tensor::new(&[[0.2f32, -0.7]], &dev).unwrap();
        let a = Tensor::new(&[[1.0f32, 0.0]], &dev).unwrap();
        let lp = log_prob(&mean, &log_std, &a)
            .unwrap()
            .to_vec1::<f32>()
            .unwrap()[0] as f64;
        let d = |x: f64, m: f64, ls: f64| {
            let s = ls.exp();
            -((x - m) / s).powi(2) / 2.0 - ls - (2.0 * std::f64::consts::PI).ln() / 2.0
        };
        let expect = d(1.0, 0.5, 0.2) + d(0.0, -1.0, -0.7);
        assert!((lp - expect).abs() < 1e-5, "{lp} vs {expect}");
        let h = entropy(&log_std).unwrap().to_scalar::<f32>().unwrap() as f64;
        let e = |ls: f64| 0.5 + 0.5 * (2.0 * std::f64::consts::PI).ln() + ls;
        assert!((h - (e(0.2) + e(-0.7))).abs() < 1e-5);
    }

    #[test]
    fn heads_start_small_and_log_std_at_zero() {
        let ac = ActorCritic::new(5, 2, &[64, 64], 1).unwrap();
        let obs = Tensor::ones((3, 5), DType::F32, &Device::Cpu).unwrap();
        let m = ac
            .mean(&obs)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        assert!(m.iter().all(|x| x.abs() < 0.2), "{m:?}");
        assert_eq!(ac.value(&obs).unwrap().dims(), &[3]);
        assert_eq!(ac.named_vars().len(), 13);
    }
}
