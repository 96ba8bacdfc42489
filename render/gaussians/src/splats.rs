//! The splat set as a struct of arrays (raw, pre-activation parameters).

use glam::{Quat, Vec3};

use crate::sh;

#[derive(Debug, Clone, Default, PartialEq)]
pub struct Gaussians {
    /// Means in the scene frame.
    pub means: Vec<Vec3>,
    /// Log scales per axis.
    pub log_scales: Vec<Vec3>,
    /// Rotations (unnormalised as stored; [`Gaussians::rotation`] normalises).
    pub rotations: Vec<Quat>,
    /// Opacity logits.
    pub opacity_logits: Vec<f32>,
    /// SH coefficients, `num_coeffs(sh_degree)` RGB triples per splat, k = 0 first (the DC term).
    pub sh: Vec<[f32; 3]>,
    pub sh_degree: u32,
}

impl Gaussians {
    pub fn with_degree(sh_degree: u32) -> Self {
        Self {
            sh_degree,
            ..Default::default()
        }
    }

    /// One fully transparent splat far from `away_from` (1 km up): a scene for renders where only meshes show
    /// (the rasteriser needs at least one splat).
    pub fn placeholder(away_from: Vec3) -> Self {
        let mut g = Self::with_degree(0);
        g.push(
            away_from + Vec3::Z * 1e3,
            Vec3::splat(-5.0),
            Quat::IDENTITY,
            -30.0,
            &[[0.0; 3]],
        );
        g
    }

    pub fn len(&self) -> usize {
        self.means.len()
    }

    pub fn is_empty(&self) -> bool {
        self.means.is_empty()
    }

    pub fn coeffs_per_splat(&self) -> usize {
        sh::num_coeffs(self.sh_degree)
    }

    /// The SH coefficients of splat `i`.
    pub fn sh_of(&self, i: usize) -> &[[f32; 3]] {
        let k = self.coeffs_per_splat();
        &self.sh[i * k..(i + 1) * k]
    }

    /// Activated opacity `sigmoid(logit)`.
    pub fn opacity(&self, i: usize) -> f32 {
        1.0 / (1.0 + (-self.opacity_logits[i]).exp())
    }

    /// Activated scale `exp(log_scale)`.
    pub fn scale(&self, i: usize) -> Vec3 {
        self.log_scales[i].exp()
    }

    pub fn rotation(&self, i: usize) -> Quat {
        self.rotations[i].normalize()
    }

    /// Append one splat (raw parameters); `sh` must hold `coeffs_per_splat()` triples.
    pub fn push(
        &mut self,
        mean: Vec3,
        log_scale: Vec3,
        rotation: Quat,
        opacity_logit: f32,
        sh: &[[f32; 3]],
    ) {
        assert_eq!(
            sh.len(),
            self.coeffs_per_splat(),
            "SH coefficient count of degree {}",
            self.sh_degree
        );
        self.means.push(mean);
        self.log_scales.push(log_scale);
        self.rotations.push(rotation);
        self.opacity_logits.push(opacity_logit);
        self.sh.extend_from_slice(sh);
    }

    /// The splats whose `keep` is true, in order (`keep` has one entry per splat).
    pub fn select(&self, keep: &[bool]) -> Gaussians {
        assert_eq!(keep.len(), self.len(), "one keep flag per splat");
        let mut out = Gaussians::with_degree(self.sh_degree);
        for (i, _) in keep.iter().enumerate().filter(|(_, k)| **k) {
            out.push(
                self.means[i],
                self.log_scales[i],
                self.rotations[i],
                self.opacity_logits[i],
                self.sh_of(i),
            );
        }
        out
    }

    /// Append every splat of `other`, its SH coefficients padded with zeros (or cut) to this set's degree.
    pub fn extend_from(&mut self, other: &Gaussians) {
        let k = self.coeffs_per_splat();
        let mut coeffs = vec![[0.0f32; 3]; k];
        for i in 0..other.len() {
            let src = other.sh_of(i);
            for (j, c) in coeffs.iter_mut().enumerate() {
                *c = src.get(j).copied().unwrap_or([0.0; 3]);
            }
            self.push(
                other.means[i],
                other.log_scales[i],
                other.rotations[i],
                other.opacity_logits[i],
                &coeffs,
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extending_pads_or_cuts_the_sh_bands() {
        let mut dc = Gaussians::with_degree(0);
        dc.push(Vec3::X, Vec3::ZERO, Quat::IDENTITY, 1.0, &[[0.5; 3]]);
        let mut full = Gaussians::with_degree(1);
        full.push(Vec3::Y, Vec3::ONE, Quat::IDENTITY, 2.0, &[[1.0; 3]; 4]);
        full.extend_from(&dc);
        assert_eq!(full.len(), 2);
        assert_eq!(full.sh_of(1), &[[0.5; 3], [0.0; 3], [0.0; 3], [0.0; 3]]);
        let second = full.select(&[false, true]);
        assert_eq!(second.len(), 1);
        assert_eq!(second.means, vec![Vec3::X]);
        assert_eq!(second.sh_of(0), full.sh_of(1));
        dc.extend_from(&full);
        assert_eq!(dc.sh_of(1), &[[1.0; 3]]);
        assert_eq!(dc.means[1], Vec3::Y);
    }
}
