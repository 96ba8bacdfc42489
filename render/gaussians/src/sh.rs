//! Real spherical harmonics up to degree 3 (the 3DGS convention and constants, `splatting.md` §1).

use glam::Vec3;

pub const C0: f32 = 0.282_094_8;
pub const C1: f32 = 0.488_602_5;
pub const C2: [f32; 5] = [
    1.092_548_4,
    -1.092_548_4,
    0.315_391_57,
    -1.092_548_4,
    0.546_274_24,
];
pub const C3: [f32; 7] = [
    -0.590_043_6,
    2.890_611_4,
    -0.457_045_8,
    0.373_176_33,
    -0.457_045_8,
    1.445_305_7,
    -0.590_043_6,
];

/// Number of SH coefficients per colour channel for `degree`: `(degree + 1)²`.
pub fn num_coeffs(degree: u32) -> usize {
    ((degree + 1) * (degree + 1)) as usize
}

/// The degree whose `f_rest` field count (`3 (K − 1)`) is `count`.
pub fn degree_from_rest_count(count: usize) -> Option<u32> {
    (0..=3).find(|&d| 3 * (num_coeffs(d) - 1) == count)
}

/// SH basis values for unit direction `d` (camera centre -> mean, world frame), `num_coeffs(degree)` of them.
pub fn basis(degree: u32, d: Vec3) -> Vec<f32> {
    let (x, y, z) = (d.x, d.y, d.z);
    let mut b = vec![C0];
    if degree >= 1 {
        b.extend([-C1 * y, C1 * z, -C1 * x]);
    }
    if degree >= 2 {
        let (xx, yy, zz, xy, yz, xz) = (x * x, y * y, z * z, x * y, y * z, x * z);
        b.extend([
            C2[0] * xy,
            C2[1] * yz,
            C2[2] * (2.0 * zz - xx - yy),
            C2[3] * xz,
            C2[4] * (xx - yy),
        ]);
        if degree >= 3 {
            b.extend([
                C3[0] * y * (3.0 * xx - yy),
                C3[1] * xy * z,
                C3[2] * y * (4.0 * zz - xx - yy),
                C3[3] * z * (2.0 * zz - 3.0 * xx - 3.0 * yy),
                C3[4] * x * (4.0 * zz - xx - yy),
                C3[5] * z * (xx - yy),
                C3[6] * x * (xx - 3.0 * yy),
            ]);
        }
    }
    b
}

/// Colour `max(0.5 + Σ_k basis_k · coeff_k, 0)` from `coeffs[k] = [r, g, b]` (k = 0 is the DC term).
pub fn eval_colour(degree: u32, coeffs: &[[f32; 3]], dir: Vec3) -> Vec3 {
    let b = basis(degree, dir);
    let mut c = Vec3::splat(0.5);
    for (k, w) in b.iter().enumerate() {
        c += Vec3::from_array(coeffs[k]) * *w;
    }
    c.max(Vec3::ZERO)
}

/// `(rgb − 0.5) / C0`: the DC coefficient of a constant colour.
pub fn rgb_to_dc(rgb: Vec3) -> Vec3 {
    (rgb - 0.5) / C0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_and_dc_round_trip() {
        assert_eq!(
            [0, 9, 24, 45].map(degree_from_rest_count),
            [Some(0), Some(1), Some(2), Some(3)]
        );
        assert_eq!(degree_from_rest_count(10), None);
        let c = eval_colour(
            0,
            &[rgb_to_dc(Vec3::new(0.2, 0.5, 0.9)).to_array()],
            Vec3::Z,
        );
        assert!((c - Vec3::new(0.2, 0.5, 0.9)).length() < 1e-6);
    }

    #[test]
    fn degree_one_band_signs() {
        // Coefficient s3 multiplies −C1·x: looking along +x lowers the colour.
        let mut coeffs = vec![[0.0; 3]; 4];
        coeffs[3] = [1.0, 0.0, 0.0];
        assert!((eval_colour(1, &coeffs, Vec3::X).x - (0.5 - C1)).abs() < 1e-6);
        assert!((eval_colour(1, &coeffs, -Vec3::X).x - (0.5 + C1)).abs() < 1e-6);
    }
}
