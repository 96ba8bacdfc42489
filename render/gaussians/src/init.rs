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

/// Flat splats on a sampled surface (a draped elevation model, a textured mesh): one per sample, a disc of
/// `footprint · spacing` across (its two in-plane scales) and `flatness` times that through the surface, its thin
/// axis along the sample's `normal`; colour as the SH DC term; activated opacity `opacity`; SH degree 0.
pub fn flat_from_samples(
    points: &[Vec3],
    normals: &[Vec3],
    colours: &[Vec3],
    spacing: &[f32],
    s: &FlatSettings,
) -> Gaussians {
    assert!(
        points.len() == normals.len()
            && points.len() == colours.len()
            && points.len() == spacing.len(),
        "one normal, colour and spacing per sample"
    );
    let logit = (s.opacity / (1.0 - s.opacity)).ln();
    let mut g = Gaussians::with_degree(0);
    for (((p, n), c), d) in points.iter().zip(normals).zip(colours).zip(spacing) {
        let across = (d * s.footprint).max(1e-7);
        let scale = Vec3::new(across, across, (across * s.flatness).max(1e-7));
        let rot = if n.length_squared() > 1e-12 {
            Quat::from_rotation_arc(Vec3::Z, n.normalize())
        } else {
            Quat::IDENTITY
        };
        g.push(
            *p,
            scale.map(f32::ln),
            rot,
            logit,
            &[sh::rgb_to_dc(*c).to_array()],
        );
    }
    g
}

/// Settings of [`flat_from_samples`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlatSettings {
    /// In-plane scale (one standard deviation) as a share of the sample spacing (0.6: neighbours overlap, so a
    /// grid of samples renders as a closed surface).
    pub footprint: f32,
    /// Thickness as a share of the in-plane scale (0.1).
    pub flatness: f32,
    /// Activated opacity (0.9).
    pub opacity: f32,
}

impl Default for FlatSettings {
    fn default() -> Self {
        Self {
            footprint: 0.6,
            flatness: 0.1,
            opacity: 0.9,
        }
    }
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

    #[test]
    fn flat_samples_lie_along_their_surface() {
        let pts = [Vec3::ZERO, Vec3::X];
        let normals = [Vec3::Z, Vec3::X];
        let cols = [Vec3::splat(0.5); 2];
        let g = flat_from_samples(&pts, &normals, &cols, &[1.0, 2.0], &FlatSettings::default());
        assert_eq!(g.len(), 2);
        assert!((g.scale(0) - Vec3::new(0.6, 0.6, 0.06)).length() < 1e-5);
        // The second one's thin axis turns to +x.
        let thin = g.rotation(1) * Vec3::Z;
        assert!((thin - Vec3::X).length() < 1e-5, "{thin}");
        assert!((g.scale(1).z - 0.12).abs() < 1e-5);
        assert!((g.opacity(0) - 0.9).abs() < 1e-5);
    }
}
