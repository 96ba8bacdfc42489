//! The photometric loss `(1 − λ) L1 + λ (1 − SSIM)` and its gradient with respect to the rendered image
//! (SSIM: 11×11 Gaussian window, σ = 1.5, C1 = 0.01², C2 = 0.03², zero padding, per channel, mean over pixels),
//! plain Rust: the trainer's evaluation scores and the reference the GPU loss ([`crate::loss`]) is tested against.

use glam::Vec3;

pub(crate) const WINDOW: usize = 11;
const SIGMA: f32 = 1.5;
pub(crate) const C1: f32 = 0.01 * 0.01;
pub(crate) const C2: f32 = 0.03 * 0.03;

/// The normalised 1-D window (the GPU loss gets the same numbers, `loss::wgsl_prelude`).
pub(crate) fn gaussian_window() -> [f32; WINDOW] {
    let mut w = [0.0; WINDOW];
    let c = (WINDOW / 2) as f32;
    for (i, v) in w.iter_mut().enumerate() {
        let d = i as f32 - c;
        *v = (-(d * d) / (2.0 * SIGMA * SIGMA)).exp();
    }
    let s: f32 = w.iter().sum();
    w.map(|v| v / s)
}

/// Separable Gaussian blur with zero padding (the window is symmetric, so this is its own transpose).
fn blur(img: &[f32], w: usize, h: usize) -> Vec<f32> {
    let k = gaussian_window();
    let r = WINDOW / 2;
    let mut tmp = vec![0.0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut s = 0.0;
            for (i, kv) in k.iter().enumerate() {
                let xx = x as isize + i as isize - r as isize;
                if xx >= 0 && (xx as usize) < w {
                    s += kv * img[y * w + xx as usize];
                }
            }
            tmp[y * w + x] = s;
        }
    }
    let mut out = vec![0.0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut s = 0.0;
            for (i, kv) in k.iter().enumerate() {
                let yy = y as isize + i as isize - r as isize;
                if yy >= 0 && (yy as usize) < h {
                    s += kv * tmp[yy as usize * w + x];
                }
            }
            out[y * w + x] = s;
        }
    }
    out
}

fn channel(img: &[Vec3], c: usize) -> Vec<f32> {
    img.iter().map(|p| p[c]).collect()
}

/// Mean SSIM over pixels and channels, and optionally its gradient with respect to `x`. The three channels run in
/// parallel and are combined in channel order (same result on any thread count).
pub fn ssim(
    x: &[Vec3],
    y: &[Vec3],
    w: usize,
    h: usize,
    want_grad: bool,
) -> (f32, Option<Vec<Vec3>>) {
    use rayon::prelude::*;
    let n = (w * h) as f32;
    let channels: Vec<(f64, Option<Vec<f32>>)> = (0..3)
        .into_par_iter()
        .map(|c| ssim_channel(&channel(x, c), &channel(y, c), w, h, want_grad))
        .collect();
    let total: f64 = channels.iter().map(|(t, _)| t).sum();
    let grad = want_grad.then(|| {
        (0..w * h)
            .map(|p| {
                Vec3::from_array(std::array::from_fn(|c| {
                    channels[c].1.as_ref().map_or(0.0, |g| g[p])
                }))
            })
            .collect()
    });
    ((total / (3.0 * n as f64)) as f32, grad)
}

/// One channel's SSIM summed over pixels, and its gradient with respect to `xc`.
fn ssim_channel(
    xc: &[f32],
    yc: &[f32],
    w: usize,
    h: usize,
    want_grad: bool,
) -> (f64, Option<Vec<f32>>) {
    let n = (w * h) as f32;
    let mut total = 0.0f64;
    let mx = blur(xc, w, h);
    let my = blur(yc, w, h);
    let xx: Vec<f32> = xc.iter().map(|v| v * v).collect();
    let yy: Vec<f32> = yc.iter().map(|v| v * v).collect();
    let xy: Vec<f32> = xc.iter().zip(yc).map(|(a, b)| a * b).collect();
    let exx = blur(&xx, w, h);
    let eyy = blur(&yy, w, h);
    let exy = blur(&xy, w, h);
    // Per pixel q: s = A B / (C D), A = 2 μx μy + C1, B = 2 σxy + C2, C = μx² + μy² + C1, D = σx² + σy² + C2.
    let mut d_m1 = vec![0.0f32; w * h];
    let mut d_m2 = vec![0.0f32; w * h];
    let mut d_m12 = vec![0.0f32; w * h];
    for q in 0..w * h {
        let (ux, uy) = (mx[q], my[q]);
        let sxx = exx[q] - ux * ux;
        let syy = eyy[q] - uy * uy;
        let sxy = exy[q] - ux * uy;
        let a = 2.0 * ux * uy + C1;
        let b = 2.0 * sxy + C2;
        let cc = ux * ux + uy * uy + C1;
        let d = sxx + syy + C2;
        let s = a * b / (cc * d);
        total += s as f64;
        if want_grad {
            // Partials in (μx, σx², σxy), then to raw moments (μx, E[x²], E[xy]).
            let ds_dux = 2.0 * uy * b / (cc * d) - s * 2.0 * ux / cc;
            let ds_dsxx = -s / d;
            let ds_dsxy = 2.0 * a / (cc * d);
            d_m1[q] = (ds_dux - 2.0 * ux * ds_dsxx - uy * ds_dsxy) / n;
            d_m2[q] = ds_dsxx / n;
            d_m12[q] = ds_dsxy / n;
        }
    }
    let grad = want_grad.then(|| {
        let b1 = blur(&d_m1, w, h);
        let b2 = blur(&d_m2, w, h);
        let b12 = blur(&d_m12, w, h);
        (0..w * h)
            .map(|p| (b1[p] + 2.0 * xc[p] * b2[p] + yc[p] * b12[p]) / 3.0)
            .collect()
    });
    (total, grad)
}

/// Loss value, its L1 and SSIM parts, and `dL/d rendered`.
pub struct Loss {
    pub value: f32,
    pub l1: f32,
    pub ssim: f32,
    /// Mean squared error of the render clamped to 0..1.
    pub mse: f32,
    pub grad: Vec<Vec3>,
}

impl Loss {
    pub fn scores(&self) -> LossValue {
        LossValue {
            value: self.value,
            l1: self.l1,
            ssim: self.ssim,
            mse: self.mse,
        }
    }
}

/// The loss of one render against its photo (what the CPU and the GPU loss both report).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LossValue {
    /// `(1 − λ) l1 + λ (1 − ssim)`.
    pub value: f32,
    /// Mean absolute error over pixels and channels.
    pub l1: f32,
    /// Mean SSIM over pixels and channels.
    pub ssim: f32,
    /// Mean squared error of the render clamped to 0..1.
    pub mse: f32,
}

impl LossValue {
    /// Peak signal-to-noise ratio in dB, from `mse` (as [`psnr`]).
    pub fn psnr(&self) -> f32 {
        psnr_of_mse(self.mse as f64)
    }
}

pub fn photometric(render: &[Vec3], target: &[Vec3], w: usize, h: usize, lambda: f32) -> Loss {
    let n = (w * h * 3) as f32;
    let mut l1 = 0.0f64;
    let mut sq = 0.0f64;
    let mut grad: Vec<Vec3> = render
        .iter()
        .zip(target)
        .map(|(r, t)| {
            let d = *r - *t;
            l1 += (d.x.abs() + d.y.abs() + d.z.abs()) as f64;
            let e = r.clamp(Vec3::ZERO, Vec3::ONE) - *t;
            sq += (e * e).element_sum() as f64;
            Vec3::new(d.x.signum(), d.y.signum(), d.z.signum()) * (1.0 - lambda) / n
        })
        .collect();
    let l1 = (l1 / n as f64) as f32;
    let (s, sg) = if lambda > 0.0 {
        ssim(render, target, w, h, true)
    } else {
        (ssim(render, target, w, h, false).0, None)
    };
    if let Some(sg) = sg {
        for (g, d) in grad.iter_mut().zip(sg) {
            *g -= d * lambda;
        }
    }
    Loss {
        value: (1.0 - lambda) * l1 + lambda * (1.0 - s),
        l1,
        ssim: s,
        mse: (sq / n as f64) as f32,
        grad,
    }
}

/// Peak signal-to-noise ratio in dB for images in 0..1 (the render clamped to 0..1).
pub fn psnr(render: &[Vec3], target: &[Vec3]) -> f32 {
    let mse = render
        .iter()
        .zip(target)
        .map(|(r, t)| {
            let d = r.clamp(Vec3::ZERO, Vec3::ONE) - *t;
            (d * d).element_sum() as f64
        })
        .sum::<f64>()
        / (3 * render.len()) as f64;
    psnr_of_mse(mse)
}

fn psnr_of_mse(mse: f64) -> f32 {
    (10.0 * (1.0 / mse.max(1e-12)).log10()) as f32
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn random_image(w: usize, h: usize, seed: u64) -> Vec<Vec3> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        (0..w * h)
            .map(|_| Vec3::new(rng.random(), rng.random(), rng.random()))
            .collect()
    }

    #[test]
    fn ssim_of_an_image_with_itself_is_one() {
        let x = random_image(20, 16, 1);
        assert!((ssim(&x, &x, 20, 16, false).0 - 1.0).abs() < 1e-5);
    }

    #[test]
    fn loss_gradient_matches_finite_differences() {
        let (w, h) = (14, 12);
        let x = random_image(w, h, 2);
        let y = random_image(w, h, 3);
        let l = photometric(&x, &y, w, h, 0.2);
        for (p, c) in [(0usize, 0usize), (17, 1), (83, 2), (w * h - 1, 0)] {
            let eps = 1e-2;
            let (mut a, mut b) = (x.clone(), x.clone());
            a[p][c] += eps;
            b[p][c] -= eps;
            let fd = (photometric(&a, &y, w, h, 0.2).value - photometric(&b, &y, w, h, 0.2).value)
                / (2.0 * eps);
            let an = l.grad[p][c];
            assert!(
                (fd - an).abs() < 1e-2 * an.abs() + 2e-6,
                "pixel {p} channel {c}: {an} vs {fd}"
            );
        }
    }

    #[test]
    fn psnr_of_a_uniform_error() {
        let a = vec![Vec3::splat(0.5); 10];
        let b = vec![Vec3::splat(0.6); 10];
        assert!((psnr(&a, &b) - 20.0).abs() < 1e-3);
    }
}
