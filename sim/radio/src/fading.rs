//! Rician small-scale fading.

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// One Rician envelope sample with `E[r²] = 1`: `|√(K/(K+1)) e^{jφ} + √(1/(K+1)) CN(0,1)|` (K linear).
pub fn rician_amplitude<R: Rng + ?Sized>(k_linear: f64, rng: &mut R) -> f64 {
    let los = (k_linear / (k_linear + 1.0)).sqrt();
    let nlos = (1.0 / (k_linear + 1.0)).sqrt();
    let phi: f64 = rng.random::<f64>() * std::f64::consts::TAU;
    let a: f64 = StandardNormal.sample(rng);
    let b: f64 = StandardNormal.sample(rng);
    let re = los * phi.cos() + nlos * a / std::f64::consts::SQRT_2;
    let im = los * phi.sin() + nlos * b / std::f64::consts::SQRT_2;
    (re * re + im * im).sqrt()
}

/// Moment-method K estimate (Greenstein et al. 1999) from envelope samples `r`:
/// `Γ = Var(r²)/E[r²]²`, `K = √(1−Γ)/(1 − √(1−Γ))`. Returns 0 for Rayleigh-like data (Γ ≥ 1).
pub fn rician_k_from_power_samples(r: &[f64]) -> f64 {
    let p: Vec<f64> = r.iter().map(|x| x * x).collect();
    let n = p.len() as f64;
    let m = p.iter().sum::<f64>() / n;
    let var = p.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n;
    let g = var / (m * m);
    if g >= 1.0 {
        return 0.0;
    }
    let s = (1.0 - g).sqrt();
    s / (1.0 - s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn unit_power_and_k_recovered() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let k = 10.0;
        let r: Vec<f64> = (0..200_000)
            .map(|_| rician_amplitude(k, &mut rng))
            .collect();
        let p = r.iter().map(|x| x * x).sum::<f64>() / r.len() as f64;
        assert!((p - 1.0).abs() < 0.01, "{p}");
        let est = rician_k_from_power_samples(&r);
        assert!((est - k).abs() / k < 0.1, "{est}");
    }
}
