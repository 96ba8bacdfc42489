//! PPO's losses and its diagnostic: the clipped surrogate, the (clipped) value loss, the explained variance.

use candle_core::Tensor;

use crate::error::PolicyError;

/// `1 − Var(y − ŷ) / Var(y)` (NaN when the returns do not vary).
pub fn explained_variance(pred: &[f32], y: &[f32]) -> f64 {
    let n = y.len() as f64;
    let var = |xs: &mut dyn Iterator<Item = f64>| {
        let v: Vec<f64> = xs.collect();
        let m = v.iter().sum::<f64>() / n;
        v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n
    };
    let vy = var(&mut y.iter().map(|&x| x as f64));
    if vy == 0.0 {
        return f64::NAN;
    }
    1.0 - var(&mut y.iter().zip(pred).map(|(a, b)| (a - b) as f64)) / vy
}

/// The clipped-surrogate policy loss `mean(max(−ρA, −clip(ρ, 1 − ε, 1 + ε)A))`, the negation of PPO's
/// objective `E[min(ρA, clip(ρ)A)]`.
pub fn policy_loss(ratio: &Tensor, adv: &Tensor, eps: f64) -> Result<Tensor, PolicyError> {
    let pg1 = (adv.neg()? * ratio)?;
    let pg2 = (adv.neg()? * ratio.clamp(1.0 - eps, 1.0 + eps)?)?;
    Ok(pg1.maximum(&pg2)?.mean_all()?)
}

/// The value loss `½ mean((V − R)²)`, or with clipping `½ mean(max((V − R)², (V_old + clip(V − V_old, ±ε) − R)²))`.
pub fn value_loss(
    v: &Tensor,
    old_v: &Tensor,
    ret: &Tensor,
    clip: Option<f64>,
) -> Result<Tensor, PolicyError> {
    let unclipped = (v - ret)?.sqr()?;
    let per = match clip {
        Some(c) => {
            let clipped = (old_v + (v - old_v)?.clamp(-c, c)?)?;
            unclipped.maximum(&(clipped - ret)?.sqr()?)?
        }
        None => unclipped,
    };
    Ok((per.mean_all()? * 0.5)?)
}
