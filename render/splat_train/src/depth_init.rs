//! Extra initial points where structure-from-motion found few: tree canopy, water and low-texture ground.
//!
//! SfM triangulates where features match, so on a drone survey its points crowd onto roofs and roads: on brighton
//! the dark canopy fills 23 % of the photos' pixels but holds 10 % of the sparse points (lawns: 46 % and 17 %).
//! The splats seeded there are few and huge, and densification at a short budget cannot make up for it: the
//! canopy renders as dark blur. So before training, each training view is divided into cells of `grid_px` pixels;
//! every cell that no sparse point projects into gets one point on the ray through its centre, at the median depth
//! of the `NEIGHBOURS` sparse points that project nearest to it (a depth prior interpolated from the sparse
//! points, not a guess), coloured with the photo's mean colour over the cell. Cells farther than
//! `max_gap_fraction` of the image diagonal from any projected point are left empty (no extrapolation).

use glam::Vec3;

use crate::data::View;

/// Sparse points whose median depth sets a filled cell's depth.
pub const NEIGHBOURS: usize = 8;

/// Default `max_gap_fraction`: a quarter of the image diagonal.
pub const MAX_GAP_FRACTION: f32 = 0.25;

#[derive(Debug, Clone, Copy)]
pub struct DepthFill {
    /// Cell size in training pixels (0: no extra points).
    pub grid_px: u32,
    /// Cells whose nearest projected point is farther than this fraction of the image diagonal stay empty.
    pub max_gap_fraction: f32,
    /// At most this many extra points over all views (every k-th is kept beyond it, deterministic).
    pub max_points: usize,
}

/// Extra (position, colour) pairs for `views` from the sparse `points`.
pub fn fill_points(views: &[View], points: &[Vec3], s: &DepthFill) -> (Vec<Vec3>, Vec<Vec3>) {
    let (mut pos, mut col) = (Vec::new(), Vec::new());
    if s.grid_px == 0 || points.is_empty() {
        return (pos, col);
    }
    for v in views {
        let c = &v.camera;
        let (w, h) = (c.width as f32, c.height as f32);
        // (u, v, depth) of the sparse points in front of this camera and inside its image.
        let proj: Vec<(f32, f32, f32)> = points
            .iter()
            .filter_map(|p| {
                let q = c.to_camera(*p);
                if q.z <= 1e-6 {
                    return None;
                }
                let (u, vv) = c.project(q);
                (u >= 0.0 && u < w && vv >= 0.0 && vv < h).then_some((u, vv, q.z))
            })
            .collect();
        if proj.len() < NEIGHBOURS {
            continue;
        }
        let g = s.grid_px as f32;
        let (nx, ny) = ((w / g).ceil() as usize, (h / g).ceil() as usize);
        let mut covered = vec![false; nx * ny];
        for &(u, vv, _) in &proj {
            covered[(vv / g) as usize * nx + (u / g) as usize] = true;
        }
        let max_gap = s.max_gap_fraction * (w * w + h * h).sqrt();
        for j in 0..ny {
            for i in 0..nx {
                if covered[j * nx + i] {
                    continue;
                }
                let (u0, v0) = (i as f32 * g, j as f32 * g);
                let (u1, v1) = ((u0 + g).min(w), (v0 + g).min(h));
                let (uc, vc) = (0.5 * (u0 + u1), 0.5 * (v0 + v1));
                let mut near: Vec<(f32, f32)> = proj
                    .iter()
                    .map(|&(u, vv, z)| ((u - uc).powi(2) + (vv - vc).powi(2), z))
                    .collect();
                near.select_nth_unstable_by(NEIGHBOURS - 1, |a, b| a.0.total_cmp(&b.0));
                near.truncate(NEIGHBOURS);
                let nearest = near
                    .iter()
                    .map(|n| n.0)
                    .fold(f32::INFINITY, f32::min)
                    .sqrt();
                if nearest > max_gap {
                    continue;
                }
                let mut depths: Vec<f32> = near.iter().map(|n| n.1).collect();
                let z = crate::robust::quantile(&mut depths, 0.5);
                let cam = Vec3::new((uc - c.cx) / c.fx * z, (vc - c.cy) / c.fy * z, z);
                pos.push(c.rot_cw.transpose() * (cam - c.t_cw));
                col.push(mean_colour(v, u0 as u32, v0 as u32, u1 as u32, v1 as u32));
            }
        }
    }
    if pos.len() > s.max_points && s.max_points > 0 {
        let step = pos.len().div_ceil(s.max_points);
        pos = pos.into_iter().step_by(step).collect();
        col = col.into_iter().step_by(step).collect();
    }
    (pos, col)
}

fn mean_colour(v: &View, u0: u32, v0: u32, u1: u32, v1: u32) -> Vec3 {
    let w = v.camera.width;
    let mut sum = Vec3::ZERO;
    let mut n = 0.0f32;
    for y in v0..v1.max(v0 + 1).min(v.camera.height) {
        for x in u0..u1.max(u0 + 1).min(w) {
            sum += v.pixels[(y * w + x) as usize];
            n += 1.0;
        }
    }
    sum / n.max(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use splat_render::{Camera, Intrinsics};

    /// A nadir camera 10 m above a flat ground (z = 0) whose sparse points cover only the left half of the image.
    #[test]
    fn holes_get_points_on_the_ground_with_the_photo_colour() {
        let cam = Camera::look_at(
            Vec3::new(0.0, 0.0, 10.0),
            Vec3::ZERO,
            Vec3::Y,
            Intrinsics::from_fov(64, 48, 90.0),
        )
        .unwrap();
        let view = View {
            name: "a.jpg".into(),
            camera: cam,
            pixels: vec![Vec3::new(0.1, 0.6, 0.2); 64 * 48],
        };
        // Points on the ground under the left half of the image.
        let mut pts = Vec::new();
        for i in 0..40 {
            for j in 0..30 {
                let world = Vec3::new(-9.5 + i as f32 * 0.24, -7.0 + j as f32 * 0.48, 0.0);
                let (u, _) = cam.project(cam.to_camera(world));
                if u < 32.0 {
                    pts.push(world);
                }
            }
        }
        let s = DepthFill {
            grid_px: 4,
            max_gap_fraction: 0.5,
            max_points: 10_000,
        };
        let (pos, col) = fill_points(std::slice::from_ref(&view), &pts, &s);
        assert!(pos.len() >= 60, "{} points", pos.len());
        for (p, c) in pos.iter().zip(&col) {
            assert!(p.z.abs() < 1e-3, "on the ground: {p}");
            assert!((*c - Vec3::new(0.1, 0.6, 0.2)).length() < 1e-5);
            let (u, _) = cam.project(cam.to_camera(*p));
            assert!(
                u >= 28.0,
                "only where the sparse points are missing (u = {u})"
            );
        }
        let off = DepthFill { grid_px: 0, ..s };
        assert!(fill_points(&[view], &pts, &off).0.is_empty());
    }
}
