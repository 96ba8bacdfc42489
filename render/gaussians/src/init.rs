//! Splats initialised from a sparse point cloud (INRIA / gsplat, `splatting.md` §1): one isotropic splat per point,
//! scale `√(mean squared distance to the 3 nearest neighbours) · init_scale`, colour as the SH DC term, identity
//! rotation, opacity `init_opacity`.

use glam::{Quat, Vec3};
use kiddo::{KdTree, SquaredEuclidean};

use crate::sh;
use crate::splats::Gaussians;

/// Initialisation settings (the INRIA defaults in [`Default`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InitSettings {
    /// Multiplies the nearest-neighbour scale (1.0; the MCMC preset uses 0.1).
    pub init_scale: f32,
    /// Activated opacity of every splat (0.1; MCMC 0.5).
    pub init_opacity: f32,
    /// SH degree of the result (higher bands start at zero).
    pub sh_degree: u32,
}

impl Default for InitSettings {
    fn default() -> Self {
        Self {
            init_scale: 1.0,
            init_opacity: 0.1,
            sh_degree: 3,
        }
    }
}

/// One splat per point; `colours` are RGB in 0..1. Points closer than 1e-7 to all neighbours get that floor.
pub fn from_points(points: &[Vec3], colours: &[Vec3], s: &InitSettings) -> Gaussians {
    assert_eq!(points.len(), colours.len(), "one colour per point");
    let mut tree: KdTree<f32, 3> = KdTree::with_capacity(points.len());
    for (i, p) in points.iter().enumerate() {
        tree.add(&p.to_array(), i as u64);
    }
    let logit = (s.init_opacity / (1.0 - s.init_opacity)).ln();
    let mut g = Gaussians::with_degree(s.sh_degree);
    let mut coeffs = vec![[0.0f32; 3]; sh::num_coeffs(s.sh_degree)];
    for (p, c) in points.iter().zip(colours) {
        // The point itself comes back first at distance 0.
        let nn = tree.nearest_n::<SquaredEuclidean>(&p.to_array(), 4);
        let d2: Vec<f32> = nn.iter().skip(1).map(|n| n.distance).collect();
        let mean_d2 = if d2.is_empty() {
            1.0
        } else {
            d2.iter().sum::<f32>() / d2.len() as f32
        };
        let scale = (mean_d2.max(1e-14).sqrt() * s.init_scale).max(1e-7);
        coeffs[0] = sh::rgb_to_dc(*c).to_array();
        g.push(*p, Vec3::splat(scale.ln()), Quat::IDENTITY, logit, &coeffs);
    }
    g
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scales_follow_neighbour_spacing_and_colours_round_trip() {
        // A 5×5×5 lattice with 0.5 spacing: interior points have 3 neighbours at exactly 0.5.
        let mut pts = Vec::new();
        for i in 0..5 {
            for j in 0..5 {
                for k in 0..5 {
                    pts.push(Vec3::new(i as f32, j as f32, k as f32) * 0.5);
                }
            }
        }
        let cols = vec![Vec3::new(0.2, 0.4, 0.8); pts.len()];
        let g = from_points(&pts, &cols, &InitSettings::default());
        assert_eq!(g.len(), 125);
        let centre = 2 * 25 + 2 * 5 + 2;
        assert!((g.scale(centre) - Vec3::splat(0.5)).length() < 1e-5);
        assert!((g.opacity(centre) - 0.1).abs() < 1e-6);
        let c = sh::eval_colour(3, g.sh_of(centre), Vec3::X);
        assert!((c - Vec3::new(0.2, 0.4, 0.8)).length() < 1e-5);
    }

    #[test]
    fn a_single_point_gets_unit_scale() {
        let g = from_points(&[Vec3::ZERO], &[Vec3::ONE], &InitSettings::default());
        assert!((g.scale(0) - Vec3::ONE).length() < 1e-6);
    }
}
