//! Weather and light on a rendered frame. Fog is the standard attenuation with distance,
//! `c' = c e^{−βd} + c_fog (1 − e^{−βd})` (d the distance along the pixel's ray; sky, where nothing was hit, is all
//! fog). Light: the sensor sees `brightness` times the radiance, adds Gaussian noise, quantises to 8 bits, and the
//! gain is raised back (so dusk means larger noise and coarser steps, not a darker picture); an optional horizontal
//! motion blur. The prior map gets the fog only (it is the UAV's own render of what it expects).

use glam::Vec3;
use rand::Rng;
use rand_distr::{Distribution, Normal};
use splat_render::{Camera, Frame};
use swarm::perception::Conditions;

/// Distance from the camera centre along each pixel's ray (0 where nothing was hit).
pub fn ray_distance(frame: &Frame, cam: &Camera) -> Vec<f32> {
    frame.perspective_depth(cam, &frame.depth_median)
}

/// Fog over `rgb` with per-pixel distances `dist` (0: nothing hit, the sky).
pub fn fog(rgb: &mut [Vec3], dist: &[f32], c: &Conditions) {
    if c.fog_beta <= 0.0 {
        return;
    }
    let colour = Vec3::from_array(c.fog_colour);
    for (p, &d) in rgb.iter_mut().zip(dist) {
        let t = if d > 0.0 {
            (-c.fog_beta * d).exp()
        } else {
            0.0
        };
        *p = *p * t + colour * (1.0 - t);
    }
}

/// The sensor: gain, noise, 8-bit quantisation, gain undone; then motion blur.
pub fn sensor<R: Rng + ?Sized>(rgb: &mut [Vec3], width: u32, c: &Conditions, rng: &mut R) {
    let gain = c.brightness;
    let noise = Normal::new(0.0f32, c.noise_sigma.max(0.0)).expect("sigma >= 0");
    for p in rgb.iter_mut() {
        let q = |v: f32, n: f32| ((v * gain + n).clamp(0.0, 1.0) * 255.0).round() / 255.0 / gain;
        let n = [noise.sample(rng), noise.sample(rng), noise.sample(rng)];
        *p = Vec3::new(q(p.x, n[0]), q(p.y, n[1]), q(p.z, n[2]));
    }
    if c.motion_blur_px > 0 {
        blur_rows(rgb, width as usize, c.motion_blur_px as usize);
    }
}

/// Box blur of `len + 1` pixels along each row (edges clamp).
fn blur_rows(rgb: &mut [Vec3], width: usize, len: usize) {
    let src = rgb.to_vec();
    for (row_out, row) in rgb.chunks_mut(width).zip(src.chunks(width)) {
        for (i, out) in row_out.iter_mut().enumerate() {
            let (a, b) = (
                i.saturating_sub(len / 2),
                (i + len - len / 2).min(width - 1),
            );
            *out = row[a..=b].iter().copied().sum::<Vec3>() / (b - a + 1) as f32;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn fog_fades_far_pixels_to_the_fog_colour() {
        let c = Conditions::preset("fog").expect("fog");
        let mut rgb = vec![Vec3::ZERO; 3];
        fog(&mut rgb, &[0.5, 100.0, 0.0], &c);
        let fogc = Vec3::from_array(c.fog_colour);
        assert!(rgb[0].distance(Vec3::ZERO) < 0.1);
        assert!(rgb[1].distance(fogc) < 0.01);
        assert_eq!(rgb[2], fogc, "the sky is fog");
        let clear = Conditions::preset("clear").expect("clear");
        let mut rgb2 = vec![Vec3::ZERO; 3];
        fog(&mut rgb2, &[1.0, 100.0, 0.0], &clear);
        assert_eq!(rgb2, vec![Vec3::ZERO; 3]);
    }

    #[test]
    fn dusk_is_noisier_than_a_clear_day() {
        let spread = |c: &Conditions| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
            let mut rgb = vec![Vec3::splat(0.4); 4000];
            sensor(
                &mut rgb,
                4000,
                &Conditions {
                    motion_blur_px: 0,
                    ..c.clone()
                },
                &mut rng,
            );
            let m = rgb.iter().map(|p| p.x).sum::<f32>() / 4000.0;
            (rgb.iter().map(|p| (p.x - m).powi(2)).sum::<f32>() / 4000.0).sqrt()
        };
        let clear = spread(&Conditions::preset("clear").expect("clear"));
        let dusk = spread(&Conditions::preset("dusk").expect("dusk"));
        assert!(dusk > 2.5 * clear, "{clear} vs {dusk}");
    }

    #[test]
    fn blur_keeps_a_flat_row_flat_and_spreads_an_edge() {
        let mut row = vec![Vec3::ONE; 8];
        blur_rows(&mut row, 8, 2);
        assert!(row.iter().all(|p| (p.x - 1.0).abs() < 1e-6));
        let mut edge: Vec<Vec3> = (0..8)
            .map(|i| Vec3::splat(if i < 4 { 0.0 } else { 1.0 }))
            .collect();
        blur_rows(&mut edge, 8, 2);
        assert!(edge[3].x > 0.0 && edge[4].x < 1.0);
    }
}
