//! The reference rasteriser: per splat EWA projection (Jacobian clamp 1.3 · tan(FoV/2), low-pass 0.3, 3σ radius),
//! depth sort, then per pixel of each touched 16×16 tile front-to-back alpha blending (α ≤ 0.99, skip α < 1/255, stop before T < 1e-4).

use gaussians::{Gaussians, sh};
use glam::{Mat2, Mat3, Vec2, Vec3};

use crate::camera::Camera;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderSettings {
    pub near: f32,
    pub far: f32,
    pub background: Vec3,
    /// Variance added to the 2-D covariance (anti-aliasing low-pass), pixels².
    pub low_pass: f32,
}

impl Default for RenderSettings {
    fn default() -> Self {
        Self {
            near: 0.01,
            far: 1e10,
            background: Vec3::ZERO,
            low_pass: 0.3,
        }
    }
}

/// One rendered camera: row-major pixels, top row first.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<Vec3>,
    pub alpha: Vec<f32>,
    /// Expected camera-space depth `Σ α T z / (1 − T)` (0 where nothing was hit). With a mesh layer the mesh is an
    /// opaque last layer: `Σ α T z + T z_mesh`.
    pub depth: Vec<f32>,
    /// Median depth: the camera z of the splat (or mesh) at which the accumulated opacity first reaches ½; 0 where it
    /// never does.
    pub depth_median: Vec<f32>,
}

impl Frame {
    /// Depth as distance from the camera centre (AirSim `DepthPerspective`) from camera-z depth (`DepthPlanar`).
    pub fn perspective_depth(&self, cam: &Camera, planar: &[f32]) -> Vec<f32> {
        (0..self.height)
            .flat_map(|j| (0..self.width).map(move |i| (i, j)))
            .zip(planar)
            .map(|((i, j), z)| {
                let x = (i as f32 + 0.5 - cam.cx) / cam.fx;
                let y = (j as f32 + 0.5 - cam.cy) / cam.fy;
                z * (x * x + y * y + 1.0).sqrt()
            })
            .collect()
    }

    /// 8-bit sRGB-less RGB bytes (values clamped to 0..1), row-major, top row first.
    pub fn rgb8(&self) -> Vec<u8> {
        self.rgb
            .iter()
            .flat_map(|c| {
                c.to_array()
                    .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
            })
            .collect()
    }
}

/// What an opaque mesh leaves at one pixel: its shaded colour and camera z.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshSample {
    pub colour: Vec3,
    pub z: f32,
}

/// A splat after projection.
#[derive(Debug, Clone, Copy)]
pub struct Projected {
    pub index: usize,
    pub mean2d: Vec2,
    /// Inverse 2-D covariance (a, b, c) of `[[a, b], [b, c]]`.
    pub conic: Vec3,
    pub radius: f32,
    pub depth: f32,
    pub colour: Vec3,
    pub opacity: f32,
}

fn quat_to_mat(q: glam::Quat) -> Mat3 {
    Mat3::from_quat(q.normalize())
}

/// Stage 1 for one splat; None when culled.
pub fn project(g: &Gaussians, i: usize, cam: &Camera, s: &RenderSettings) -> Option<Projected> {
    let p = cam.to_camera(g.means[i]);
    if p.z <= s.near || p.z >= s.far {
        return None;
    }
    let r = quat_to_mat(g.rotations[i]);
    let sc = g.scale(i);
    let m = r * Mat3::from_diagonal(sc);
    let sigma = m * m.transpose();
    let sigma_cam = cam.rot_cw * sigma * cam.rot_cw.transpose();
    let tan_x = 0.5 * cam.width as f32 / cam.fx;
    let tan_y = 0.5 * cam.height as f32 / cam.fy;
    let tx = (p.x / p.z).clamp(-1.3 * tan_x, 1.3 * tan_x) * p.z;
    let ty = (p.y / p.z).clamp(-1.3 * tan_y, 1.3 * tan_y) * p.z;
    // J rows: [fx/z, 0, −fx tx/z²], [0, fy/z, −fy ty/z²].
    let j0 = Vec3::new(cam.fx / p.z, 0.0, -cam.fx * tx / (p.z * p.z));
    let j1 = Vec3::new(0.0, cam.fy / p.z, -cam.fy * ty / (p.z * p.z));
    let a = j0.dot(sigma_cam * j0) + s.low_pass;
    let b = j0.dot(sigma_cam * j1);
    let c = j1.dot(sigma_cam * j1) + s.low_pass;
    let det = a * c - b * b;
    if det <= 0.0 {
        return None;
    }
    let conic = Vec3::new(c / det, -b / det, a / det);
    let mid = 0.5 * (a + c);
    let lambda = mid + (mid * mid - det).max(0.1).sqrt();
    let radius = (3.0 * lambda.sqrt()).ceil();
    let mean2d = Vec2::from(cam.project(p));
    if mean2d.x + radius < 0.0
        || mean2d.y + radius < 0.0
        || mean2d.x - radius > cam.width as f32
        || mean2d.y - radius > cam.height as f32
    {
        return None;
    }
    let dir = (g.means[i] - cam.centre()).normalize();
    let colour = sh::eval_colour(g.sh_degree, g.sh_of(i), dir);
    Some(Projected {
        index: i,
        mean2d,
        conic,
        radius,
        depth: p.z,
        colour,
        opacity: g.opacity(i),
    })
}

/// The 2-D covariance matrix of a projected splat (inverse of its conic).
pub fn covariance2d(p: &Projected) -> Mat2 {
    Mat2::from_cols_array(&[p.conic.x, p.conic.y, p.conic.y, p.conic.z]).inverse()
}

/// Render one camera.
pub fn render_reference(g: &Gaussians, cam: &Camera, s: &RenderSettings) -> Frame {
    render_reference_with_mesh(g, cam, s, None)
}

/// Render one camera over an opaque mesh layer (row-major, one optional sample per pixel): blending stops at the
/// mesh's depth and the mesh takes the background's place.
pub fn render_reference_with_mesh(
    g: &Gaussians,
    cam: &Camera,
    s: &RenderSettings,
    mesh: Option<&[Option<MeshSample>]>,
) -> Frame {
    let (w, h) = (cam.width as usize, cam.height as usize);
    let mut splats: Vec<Projected> = (0..g.len()).filter_map(|i| project(g, i, cam, s)).collect();
    splats.sort_by(|a, b| a.depth.total_cmp(&b.depth).then(a.index.cmp(&b.index)));
    let mut rgb = vec![Vec3::ZERO; w * h];
    let mut depth = vec![0.0f32; w * h];
    let mut t = vec![1.0f32; w * h];
    let mut done = vec![false; w * h];
    let mut median = vec![0.0f32; w * h];
    let mesh_at = |k: usize| mesh.and_then(|m| m[k]);
    for sp in &splats {
        // Every pixel of the 16×16 tiles the splat's 3σ square touches, as the tiled GPU rasteriser (and the
        // reference 3DGS) evaluates them: opaque splats still pass the 1/255 cut a little beyond 3σ.
        let tile = crate::forward::TILE as f32;
        let tiles_x = w.div_ceil(crate::forward::TILE as usize) as f32;
        let tiles_y = h.div_ceil(crate::forward::TILE as usize) as f32;
        let tx0 = ((sp.mean2d.x - sp.radius) / tile)
            .floor()
            .clamp(0.0, tiles_x) as usize;
        let ty0 = ((sp.mean2d.y - sp.radius) / tile)
            .floor()
            .clamp(0.0, tiles_y) as usize;
        let tx1 = ((sp.mean2d.x + sp.radius) / tile)
            .ceil()
            .clamp(0.0, tiles_x) as usize;
        let ty1 = ((sp.mean2d.y + sp.radius) / tile)
            .ceil()
            .clamp(0.0, tiles_y) as usize;
        let t16 = crate::forward::TILE as usize;
        let (x0, y0, x1, y1) = (tx0 * t16, ty0 * t16, (tx1 * t16).min(w), (ty1 * t16).min(h));
        for py in y0..y1 {
            for px in x0..x1 {
                let k = py * w + px;
                if done[k] {
                    continue;
                }
                if let Some(m) = mesh_at(k)
                    && sp.depth > m.z
                {
                    done[k] = true;
                    continue;
                }
                let d = sp.mean2d - Vec2::new(px as f32 + 0.5, py as f32 + 0.5);
                let power = -0.5 * (sp.conic.x * d.x * d.x + sp.conic.z * d.y * d.y)
                    - sp.conic.y * d.x * d.y;
                if power > 0.0 {
                    continue;
                }
                let alpha = (sp.opacity * power.exp()).min(0.99);
                if alpha < 1.0 / 255.0 {
                    continue;
                }
                let next = t[k] * (1.0 - alpha);
                if next < 1e-4 {
                    done[k] = true;
                    continue;
                }
                rgb[k] += sp.colour * (alpha * t[k]);
                depth[k] += sp.depth * (alpha * t[k]);
                if t[k] >= 0.5 && next < 0.5 {
                    median[k] = sp.depth;
                }
                t[k] = next;
            }
        }
    }
    let mut alpha: Vec<f32> = t.iter().map(|t| 1.0 - t).collect();
    for k in 0..w * h {
        if let Some(m) = mesh_at(k) {
            if t[k] >= 0.5 {
                median[k] = m.z;
            }
            depth[k] += t[k] * m.z;
            alpha[k] = 1.0;
            rgb[k] += m.colour * t[k];
        } else {
            depth[k] = if alpha[k] > 1e-6 {
                depth[k] / alpha[k]
            } else {
                0.0
            };
            rgb[k] += s.background * t[k];
        }
    }
    Frame {
        width: cam.width,
        height: cam.height,
        rgb,
        alpha,
        depth,
        depth_median: median,
    }
}
