//! The hidden layers' tanh as a candle op with a faster CPU kernel. candle's own tanh calls libm's `tanhf` per
//! element (through `expm1f`: 19 ns here), which led the PPO profile (a fifth of a confrontation training). This
//! one computes `sign(x) (1 − e^{−2|x|}) / (1 + e^{−2|x|})` with one `expf` (6 ns; a polynomial near 0),
//! within 2e-7 and 4 units in the last place of `tanhf` (test below); the backward is candle's formula,
//! `grad (1 − tanh²)`, from the forward's output.

use candle_core::backend::BackendStorage;
use candle_core::{CpuStorage, CustomOp1, Layout, Shape, Tensor};

/// `tanh(x)` of an f32 tensor, differentiable.
pub fn tanh(x: &Tensor) -> candle_core::Result<Tensor> {
    x.contiguous()?.apply_op1(Tanh)
}

/// The kernel: odd, saturates to ±1 without overflow (`e^{−2|x|}` ≤ 1), NaN in, NaN out. Below |x| = 1/8,
/// where `1 − e^{−2|x|}` would cancel, its Taylor series to x⁹ (the next term is under 1e-12).
#[inline]
fn tanh_f32(x: f32) -> f32 {
    let a = x.abs();
    if a < 0.125 {
        let x2 = x * x;
        return x
            * (1.0
                + x2 * (-1.0 / 3.0
                    + x2 * (2.0 / 15.0 + x2 * (-17.0 / 315.0 + x2 * (62.0 / 2835.0)))));
    }
    let e = (-2.0 * a).exp();
    ((1.0 - e) / (1.0 + e)).copysign(x)
}

struct Tanh;

impl CustomOp1 for Tanh {
    fn name(&self) -> &'static str {
        "tanh_exp"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let CpuStorage::F32(v) = s else {
            return Err(candle_core::Error::UnsupportedDTypeForOp(
                s.dtype(),
                "tanh_exp",
            ));
        };
        // `tanh` hands over a contiguous tensor.
        let (a, b) = l
            .contiguous_offsets()
            .ok_or_else(|| candle_core::Error::Msg("tanh_exp: a strided input".into()))?;
        let out: Vec<f32> = v[a..b].iter().map(|&x| tanh_f32(x)).collect();
        Ok((CpuStorage::F32(out), l.shape().clone()))
    }

    fn bwd(&self, _: &Tensor, res: &Tensor, grad: &Tensor) -> candle_core::Result<Option<Tensor>> {
        Ok(Some(grad.mul(&res.sqr()?.affine(-1.0, 1.0)?)?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};

    #[test]
    fn matches_candles_tanh_forward_and_backward() {
        let xs: Vec<f32> = (0..4001)
            .map(|i| (i as f32 - 2000.0) / 100.0)
            .chain([
                0.0,
                -0.0,
                1e-8,
                -1e-8,
                88.0,
                -88.0,
                1e30,
                -1e30,
                f32::INFINITY,
            ])
            .collect();
        let n = xs.len();
        assert_eq!(n % 2, 0);
        for &x in &xs {
            // Within 2e-7 and a few units in the last place (near 0 too).
            let (a, b) = (tanh_f32(x), x.tanh());
            assert!(
                (a - b).abs() <= 2e-7 && (a - b).abs() <= 4.0 * f32::EPSILON * b.abs(),
                "{x}"
            );
        }
        assert!(tanh_f32(f32::NAN).is_nan());
        // Through the graph: the transpose of (n/2, 2) (not contiguous), a weighted sum, the gradient.
        let v = Var::from_vec(xs.clone(), (n / 2, 2), &Device::Cpu).unwrap();
        let x = v.as_tensor().t().unwrap();
        let w = Tensor::from_vec(
            (0..n).map(|i| (i % 7) as f32 - 3.0).collect::<Vec<_>>(),
            x.shape(),
            &Device::Cpu,
        )
        .unwrap();
        let ours = tanh(&x).unwrap();
        let theirs = x.tanh().unwrap();
        let diff = (&ours - &theirs).unwrap().abs().unwrap().max_all().unwrap();
        assert!(diff.to_scalar::<f32>().unwrap() <= 2e-7);
        let g = |y: &Tensor| {
            let grads = (y * &w).unwrap().sum_all().unwrap().backward().unwrap();
            grads
                .get(&v)
                .unwrap()
                .flatten_all()
                .unwrap()
                .to_vec1::<f32>()
                .unwrap()
        };
        let (go, gt) = (g(&ours), g(&theirs));
        for (a, b) in go.iter().zip(&gt) {
            assert!((a - b).abs() <= 1e-6, "{a} vs {b}");
        }
    }
}
