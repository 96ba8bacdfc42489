//! Deterministic path-loss laws.

use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// Free-space path loss `20 log10(40π d fc / 3)` (d in metres, fc in GHz).
pub fn free_space_db(d3d_m: f64, fc_ghz: f64) -> f64 {
    20.0 * (40.0 * std::f64::consts::PI * d3d_m.max(0.01) * fc_ghz / 3.0).log10()
}

/// Log-distance path loss with log-normal shadowing: `PL = PL(d0) + 10 n log10(d/d0) + X_σ`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct LogDistance {
    /// Path loss at the reference distance `d0_m` (dB).
    pub pl0_db: f64,
    /// Path-loss exponent.
    pub n: f64,
    /// Shadowing standard deviation (dB).
    pub sigma_db: f64,
    /// Reference distance (metres).
    pub d0_m: f64,
}

impl Default for LogDistance {
    /// Air-to-air defaults: n = 2, σ = 3 dB, PL(1 m) = free space at 2.4 GHz.
    fn default() -> Self {
        Self {
            pl0_db: free_space_db(1.0, 2.4),
            n: 2.0,
            sigma_db: 3.0,
            d0_m: 1.0,
        }
    }
}

impl LogDistance {
    pub fn mean_db(&self, d_m: f64) -> f64 {
        self.pl0_db + 10.0 * self.n * (d_m.max(self.d0_m * 1e-3) / self.d0_m).log10()
    }

    pub fn sample_db<R: Rng + ?Sized>(&self, d_m: f64, rng: &mut R) -> f64 {
        let x = if self.sigma_db > 0.0 {
            Normal::new(0.0, self.sigma_db)
                .expect("sigma > 0")
                .sample(rng)
        } else {
            0.0
        };
        self.mean_db(d_m) + x
    }

    /// Least-squares fit of `PL(d0)` and `n` on `10 log10(d/d0)`; σ is the residual standard deviation.
    /// `samples` are `(distance_m, path_loss_db)`; needs two distinct distances.
    pub fn fit(samples: &[(f64, f64)], d0_m: f64) -> Option<Self> {
        let xs: Vec<(f64, f64)> = samples
            .iter()
            .map(|&(d, pl)| (10.0 * (d / d0_m).log10(), pl))
            .collect();
        let n = xs.len() as f64;
        if xs.len() < 2 {
            return None;
        }
        let mx = xs.iter().map(|p| p.0).sum::<f64>() / n;
        let my = xs.iter().map(|p| p.1).sum::<f64>() / n;
        let sxx: f64 = xs.iter().map(|p| (p.0 - mx).powi(2)).sum();
        if sxx < 1e-12 {
            return None;
        }
        let sxy: f64 = xs.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
        let slope = sxy / sxx;
        let pl0 = my - slope * mx;
        let var = xs
            .iter()
            .map(|p| (p.1 - pl0 - slope * p.0).powi(2))
            .sum::<f64>()
            / n;
        Some(Self {
            pl0_db: pl0,
            n: slope,
            sigma_db: var.sqrt(),
            d0_m,
        })
    }
}

/// Al-Hourani et al. (IEEE WCL 2014) LOS probability at elevation `theta_deg` for environment `(a, b)`.
pub fn al_hourani_p_los(theta_deg: f64, a: f64, b: f64) -> f64 {
    1.0 / (1.0 + a * (-b * (theta_deg - a)).exp())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn free_space_spot_value() {
        // 100 m at 2 GHz: 20 log10(40π·100·2/3) = 78.46 dB.
        assert!((free_space_db(100.0, 2.0) - 78.4624).abs() < 1e-3);
    }

    #[test]
    fn fit_recovers_the_law() {
        let truth = LogDistance {
            pl0_db: 40.0,
            n: 2.5,
            sigma_db: 2.0,
            d0_m: 1.0,
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let s: Vec<(f64, f64)> = (1..2000)
            .map(|k| (1.0 + k as f64 * 0.1, 0.0))
            .map(|(d, _)| (d, truth.sample_db(d, &mut rng)))
            .collect();
        let f = LogDistance::fit(&s, 1.0).unwrap();
        assert!(
            (f.n - 2.5).abs() < 0.05
                && (f.pl0_db - 40.0).abs() < 0.5
                && (f.sigma_db - 2.0).abs() < 0.1,
            "{f:?}"
        );
    }

    #[test]
    fn al_hourani_overhead_is_los() {
        assert!(al_hourani_p_los(90.0, 9.61, 0.16) > 0.99);
        assert!(al_hourani_p_los(5.0, 9.61, 0.16) < 0.5);
    }
}
