//! Wind: a constant plus a seeded gust per vehicle, a first-order Gauss–Markov process per world axis (the
//! Dryden model's first-order form): g ← a g + σ √(1 − a²) n, a = exp(−Δt / τ), n ~ N(0, 1).

use glam::DVec3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct WindConfig {
    /// Mean wind (world ENU, m/s): the direction the air moves to.
    pub constant: [f64; 3],
    /// Gust standard deviation per horizontal axis (m/s); 0 turns gusts off.
    pub gust_sigma: f64,
    /// Gust standard deviation vertically (m/s).
    pub gust_sigma_z: f64,
    /// Gust correlation time (s).
    pub gust_tau: f64,
}

impl Default for WindConfig {
    fn default() -> Self {
        Self {
            constant: [0.0; 3],
            gust_sigma: 0.0,
            gust_sigma_z: 0.0,
            gust_tau: 2.0,
        }
    }
}

impl WindConfig {
    pub fn validate(&self) -> Result<(), crate::ParamError> {
        for (k, c) in self.constant.iter().enumerate() {
            if !c.is_finite() {
                return Err(crate::ParamError::new(
                    &format!("vehicle.wind.constant[{k}]"),
                    c,
                    "must be a finite speed (m/s)",
                ));
            }
        }
        for (name, v) in [
            ("gust_sigma", self.gust_sigma),
            ("gust_sigma_z", self.gust_sigma_z),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(crate::ParamError::new(
                    &format!("vehicle.wind.{name}"),
                    v,
                    "must be >= 0 (m/s)",
                ));
            }
        }
        if !(self.gust_tau.is_finite() && self.gust_tau > 0.0) {
            return Err(crate::ParamError::new(
                "vehicle.wind.gust_tau",
                self.gust_tau,
                "must be > 0 (s)",
            ));
        }
        Ok(())
    }
}

/// One vehicle's gust state and its random stream.
#[derive(Debug, Clone)]
pub struct Gusts {
    pub gust: DVec3,
    rng: ChaCha8Rng,
}

impl Gusts {
    pub fn new(rng: ChaCha8Rng) -> Self {
        Self {
            gust: DVec3::ZERO,
            rng,
        }
    }

    /// Advance the gust by `dt` and return the wind (world ENU, m/s) the vehicle feels.
    pub fn advance(&mut self, c: &WindConfig, dt: f64) -> DVec3 {
        let mean = DVec3::from_array(c.constant);
        if c.gust_sigma == 0.0 && c.gust_sigma_z == 0.0 {
            return mean;
        }
        let a = (-dt / c.gust_tau).exp();
        let b = (1.0 - a * a).sqrt();
        let sigma = DVec3::new(c.gust_sigma, c.gust_sigma, c.gust_sigma_z);
        let n = DVec3::new(
            self.rng.sample(StandardNormal),
            self.rng.sample(StandardNormal),
            self.rng.sample(StandardNormal),
        );
        self.gust = a * self.gust + b * sigma * n;
        mean + self.gust
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn gusts_have_the_configured_spread_and_are_seeded() {
        let c = WindConfig {
            constant: [3.0, 0.0, 0.0],
            gust_sigma: 1.5,
            gust_sigma_z: 0.0,
            gust_tau: 1.0,
        };
        let mut g = Gusts::new(ChaCha8Rng::seed_from_u64(7));
        let xs: Vec<f64> = (0..20_000).map(|_| g.advance(&c, 0.5).x).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let sd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64).sqrt();
        assert!((mean - 3.0).abs() < 0.1, "{mean}");
        assert!((sd - 1.5).abs() < 0.1, "{sd}");
        let mut h = Gusts::new(ChaCha8Rng::seed_from_u64(7));
        assert_eq!(h.advance(&c, 0.5).x, xs[0]);
    }
}
