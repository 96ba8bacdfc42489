//! Statistics over runs and samples: percentiles, and a metric's spread over seeds with the 95 % confidence
//! interval of its mean (Student's t). One place for both: run summaries, `--seeds`, sweeps and policy evaluation
//! call these.

use serde::Serialize;
use statrs::distribution::{ContinuousCDF, StudentsT};

/// The `p`-th percentile (0..=100) of `xs` by linear interpolation between closest ranks (numpy's default);
/// NaN for an empty slice. NaNs in `xs` sort last.
pub fn percentile(xs: &[f64], p: f64) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let r = (p.clamp(0.0, 100.0) / 100.0) * (v.len() - 1) as f64;
    let (lo, hi) = (r.floor() as usize, r.ceil() as usize);
    v[lo] + (v[hi] - v[lo]) * (r - lo as f64)
}

/// One metric over a set of runs: its mean, sample standard deviation, the 95 % confidence interval of the mean
/// (`mean ± t₀.₉₇₅(n−1) · std/√n`; the mean itself for one value), median, extremes, and every value in run order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Spread {
    pub n: usize,
    pub mean: f64,
    pub std: f64,
    pub ci95: [f64; 2],
    pub median: f64,
    pub min: f64,
    pub max: f64,
    pub values: Vec<f64>,
}

impl Spread {
    pub fn of(values: Vec<f64>) -> Self {
        let n = values.len();
        if n == 0 {
            return Self {
                n,
                mean: f64::NAN,
                std: f64::NAN,
                ci95: [f64::NAN; 2],
                median: f64::NAN,
                min: f64::NAN,
                max: f64::NAN,
                values,
            };
        }
        let mean = mean(&values);
        let std = if n > 1 {
            (values.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        let half = if n > 1 {
            t_975(n - 1) * std / (n as f64).sqrt()
        } else {
            0.0
        };
        Self {
            n,
            mean,
            std,
            ci95: [mean - half, mean + half],
            median: percentile(&values, 50.0),
            min: values.iter().copied().fold(f64::INFINITY, f64::min),
            max: values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            values,
        }
    }
}

/// The mean of `xs` (NaN when empty).
pub fn mean(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        f64::NAN
    } else {
        xs.iter().sum::<f64>() / xs.len() as f64
    }
}

/// The 97.5 % quantile of Student's t with `df` degrees of freedom (two-sided 95 %).
fn t_975(df: usize) -> f64 {
    StudentsT::new(0.0, 1.0, df as f64)
        .expect("df >= 1 is a valid Student's t")
        .inverse_cdf(0.975)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_interpolate_like_numpy() {
        let xs = [3.0, 1.0, 4.0, 1.0, 5.0];
        assert_eq!(percentile(&xs, 0.0), 1.0);
        assert_eq!(percentile(&xs, 50.0), 3.0);
        assert_eq!(percentile(&xs, 100.0), 5.0);
        // numpy.percentile([1, 1, 3, 4, 5], 5) = 1.0; ([1, 2, 3, 4], 5) = 1.15
        assert!((percentile(&[1.0, 2.0, 3.0, 4.0], 5.0) - 1.15).abs() < 1e-12);
        assert!(percentile(&[], 5.0).is_nan());
    }

    #[test]
    fn spread_interval_matches_hand_computation() {
        // mean 2.5, std sqrt(5/3), t(3) = 3.182446305 -> half width 3.182446305 * 1.2909944 / 2 = 2.0542603
        let s = Spread::of(vec![1.0, 2.0, 3.0, 4.0]);
        assert_eq!(s.n, 4);
        assert!((s.mean - 2.5).abs() < 1e-12);
        assert!((s.std - (5.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!((s.ci95[0] - (2.5 - 2.0542603)).abs() < 1e-5, "{:?}", s.ci95);
        assert!((s.ci95[1] - (2.5 + 2.0542603)).abs() < 1e-5);
        assert_eq!((s.median, s.min, s.max), (2.5, 1.0, 4.0));
        let one = Spread::of(vec![7.0]);
        assert_eq!((one.mean, one.std, one.ci95), (7.0, 0.0, [7.0, 7.0]));
        assert!(Spread::of(vec![]).mean.is_nan());
    }
}
