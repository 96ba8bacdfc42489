//! The f32 reference rasteriser: per splat EWA projection (Jacobian clamp [`TAN_CLAMP`] · tan(FoV/2), low-pass,
//! 3σ radius), depth sort, then per pixel of each touched 16×16 tile front-to-back alpha blending (α ≤
//! [`ALPHA_MAX`], skip α < [`ALPHA_MIN`], stop before T < [`T_MIN`]); the constants live in [`crate::types`].

use gaussians::Gaussians;
use glam::{Mat2, Vec2, Vec3};

use crate::camera::Camera;
use crate::reference_project;
use crate::types::{ALPHA_MAX, ALPHA_MIN, T_MIN, pixel_rect};
pub use crate::types::{Frame, MeshSample, RenderSettings};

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

/// Stage 1 for one splat (the references' one projection, [`crate::reference_project`], rounded to f32); None when
/// culled.
pub fn project(g: &Gaussians, i: usize, cam: &Camera, s: &RenderSettings) -> Option<Projected> {
    project_with(g, i, &reference_project::cam_d(cam), cam, s)
}

/// [`project`] with the camera's f64 form made once per render, not once per splat.
fn project_with(
    g: &Gaussians,
    i: usize,
    c: &reference_project::CamD,
    cam: &Camera,
    s: &RenderSettings,
) -> Option<Projected> {
    reference_project::project(g, i, c, cam, s).map(|p| Projected {
        index: p.index,
        mean2d: p.mean2d.as_vec2(),
        conic: p.conic.as_vec3(),
        radius: p.radius as f32,
        depth: p.p.z as f32,
        colour: p.colour.as_vec3(),
        opacity: p.opacity as f32,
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
    rasterize(&project_sorted(g, cam, s), cam.width, cam.height, s, mesh)
}

/// Stage 1 for every splat of one camera, front to back (depth, then index): the culled splats dropped. The CPU
/// renderer ([`crate::cpu`]) starts from the same list. Splats are projected in parallel (the order of the result
/// does not depend on the threads).
pub fn project_sorted(g: &Gaussians, cam: &Camera, s: &RenderSettings) -> Vec<Projected> {
    use rayon::prelude::*;
    let c = reference_project::cam_d(cam);
    let mut splats: Vec<Projected> = (0..g.len())
        .into_par_iter()
        .with_min_len(1024)
        .filter_map(|i| project_with(g, i, &c, cam, s))
        .collect();
    splats.sort_unstable_by(|a, b| a.depth.total_cmp(&b.depth).then(a.index.cmp(&b.index)));
    splats
}

/// Stages 2-5 for one camera: blend `splats` (projected and sorted front to back) into a `width` x `height` frame
/// over an optional mesh layer.
pub fn rasterize(
    splats: &[Projected],
    width: u32,
    height: u32,
    s: &RenderSettings,
    mesh: Option<&[Option<MeshSample>]>,
) -> Frame {
    let (w, h) = (width as usize, height as usize);
    let mut rgb = vec![Vec3::ZERO; w * h];
    let mut depth = vec![0.0f32; w * h];
    let mut t = vec![1.0f32; w * h];
    let mut done = vec![false; w * h];
    let mut median = vec![0.0f32; w * h];
    let mesh_at = |k: usize| mesh.and_then(|m| m[k]);
    for sp in splats {
        // Every pixel of the 16×16 tiles the GPU lists the splat in (its 3σ square's, as in the reference 3DGS, less
        // those where it cannot reach α = 1/255): opaque splats still pass the 1/255 cut a little beyond 3σ.
        let [x0, y0, x1, y1] =
            pixel_rect(sp.mean2d, sp.radius, sp.conic, sp.opacity, width, height);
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
                let alpha = (sp.opacity * power.exp()).min(ALPHA_MAX);
                if alpha < ALPHA_MIN {
                    continue;
                }
                let next = t[k] * (1.0 - alpha);
                if next < T_MIN {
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
    let mut alpha = vec![0.0f32; w * h];
    for k in 0..w * h {
        let p = resolve(
            Blended {
                rgb: rgb[k],
                depth: depth[k],
                t: t[k],
                median: median[k],
            },
            mesh_at(k),
            s.background,
        );
        (rgb[k], alpha[k], depth[k], median[k]) = p;
    }
    Frame {
        width,
        height,
        rgb,
        alpha,
        depth,
        depth_median: median,
    }
}

/// What front-to-back blending leaves at a pixel before the mesh layer and the background: the accumulated colour
/// `Σ α T c` and depth `Σ α T z`, the transmittance left, and the median depth so far.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Blended {
    pub(crate) rgb: Vec3,
    pub(crate) depth: f32,
    pub(crate) t: f32,
    pub(crate) median: f32,
}

/// A pixel's output `(rgb, alpha, depth, median depth)` from its blend: the mesh (when one is there) as an opaque
/// last layer, else the background behind the splats and the depth normalised by the opacity.
pub(crate) fn resolve(
    b: Blended,
    mesh: Option<MeshSample>,
    background: Vec3,
) -> (Vec3, f32, f32, f32) {
    match mesh {
        Some(m) => (
            b.rgb + m.colour * b.t,
            1.0,
            b.depth + b.t * m.z,
            if b.t >= 0.5 { m.z } else { b.median },
        ),
        None => {
            let alpha = 1.0 - b.t;
            let depth = if alpha > 1e-6 { b.depth / alpha } else { 0.0 };
            (b.rgb + background * b.t, alpha, depth, b.median)
        }
    }
}
