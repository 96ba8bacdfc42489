//! Plain-Rust (f64) forward and backward of the rasteriser, the oracle of the GPU backward kernels and of the
//! finite-difference tests. Same maths as `reference.rs` and the WGSL passes; [`Thresholds::smooth`] turns off the
//! hard cuts (α ≤ 0.99, skip α < 1/255, stop at T < 1e-4, the tile cut) so that central differences are meaningful.
//!
//! Gradients flow from `dL/d(colour image)` to every raw parameter: means, log-scales, quaternions (through the
//! normalisation), opacity logits, and SH coefficients (through the `max(·, 0)` clamp); the means also get the
//! gradient through the SH viewing direction.

use gaussians::{Gaussians, sh};
use glam::{DMat2, DMat3, DQuat, DVec2, DVec3};

use crate::camera::Camera;
use crate::reference_project::{CamD, Proj, cam_d, project, rot, v};
use crate::types::{ALPHA_MAX, ALPHA_MIN, RenderSettings, T_MIN};

/// Which hard cuts the rasteriser applies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thresholds {
    pub alpha_max: f64,
    pub alpha_min: f64,
    pub t_min: f64,
    /// Evaluate only pixels of the tiles the 3σ square touches (as the GPU does); else every pixel.
    pub tile_cut: bool,
}

impl Thresholds {
    /// The renderer's constants.
    pub const RENDER: Self = Self {
        alpha_max: ALPHA_MAX as f64,
        alpha_min: ALPHA_MIN as f64,
        t_min: T_MIN as f64,
        tile_cut: true,
    };

    /// No cuts: the image is a smooth function of the parameters.
    pub fn smooth() -> Self {
        Self {
            alpha_max: 1.0,
            alpha_min: 0.0,
            t_min: 0.0,
            tile_cut: false,
        }
    }
}

/// Gradients of a scalar loss with respect to every raw parameter (same layout as [`Gaussians`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Grads {
    pub means: Vec<DVec3>,
    pub log_scales: Vec<DVec3>,
    /// (w, x, y, z) as `glam::DQuat`'s (x, y, z, w) fields.
    pub rotations: Vec<DQuat>,
    pub opacity_logits: Vec<f64>,
    pub sh: Vec<[f64; 3]>,
    /// `dL/d mean2d` in pixels, per splat (what densification accumulates).
    pub mean2d: Vec<DVec2>,
}

impl Grads {
    pub fn zeros(n: usize, coeffs: usize) -> Self {
        Self {
            means: vec![DVec3::ZERO; n],
            log_scales: vec![DVec3::ZERO; n],
            rotations: vec![DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0); n],
            opacity_logits: vec![0.0; n],
            sh: vec![[0.0; 3]; n * coeffs],
            mean2d: vec![DVec2::ZERO; n],
        }
    }
}

/// Pixel rectangle `[x0, x1) × [y0, y1)` a splat is evaluated over.
fn pixel_rect(sp: &Proj, w: usize, h: usize, th: &Thresholds) -> (usize, usize, usize, usize) {
    if !th.tile_cut {
        return (0, 0, w, h);
    }
    // The GPU's tile rectangle (in f32, as the GPU computes it).
    let [x0, y0, x1, y1] = crate::types::pixel_rect(
        sp.mean2d.as_vec2(),
        sp.radius as f32,
        sp.conic.as_vec3(),
        sp.opacity as f32,
        w as u32,
        h as u32,
    );
    (x0, y0, x1, y1)
}

fn alpha_of(sp: &Proj, px: usize, py: usize, th: &Thresholds) -> Option<(f64, f64, DVec2)> {
    let d = sp.mean2d - DVec2::new(px as f64 + 0.5, py as f64 + 0.5);
    let power = -0.5 * (sp.conic.x * d.x * d.x + sp.conic.z * d.y * d.y) - sp.conic.y * d.x * d.y;
    if power > 0.0 {
        return None;
    }
    let g = power.exp();
    let alpha = (sp.opacity * g).min(th.alpha_max);
    if alpha < th.alpha_min {
        return None;
    }
    Some((alpha, g, d))
}

/// Per pixel, the splats blended, front to back (indices into the projected list).
struct Blend {
    order: Vec<Vec<usize>>,
    t_final: Vec<f64>,
}

fn blend(splats: &[Proj], w: usize, h: usize, th: &Thresholds) -> Blend {
    let mut order = vec![Vec::new(); w * h];
    let mut t = vec![1.0f64; w * h];
    let mut done = vec![false; w * h];
    for (si, sp) in splats.iter().enumerate() {
        let (x0, y0, x1, y1) = pixel_rect(sp, w, h, th);
        for py in y0..y1 {
            for px in x0..x1 {
                let k = py * w + px;
                if done[k] {
                    continue;
                }
                let Some((alpha, _, _)) = alpha_of(sp, px, py, th) else {
                    continue;
                };
                let next = t[k] * (1.0 - alpha);
                if next < th.t_min {
                    done[k] = true;
                    continue;
                }
                order[k].push(si);
                t[k] = next;
            }
        }
    }
    Blend { order, t_final: t }
}

fn sorted_projection(g: &Gaussians, cam: &Camera, s: &RenderSettings) -> Vec<Proj> {
    let c = cam_d(cam);
    let mut splats: Vec<Proj> = (0..g.len())
        .filter_map(|i| project(g, i, &c, cam, s))
        .collect();
    splats.sort_by(|a, b| a.p.z.total_cmp(&b.p.z).then(a.index.cmp(&b.index)));
    splats
}

/// The colour image (row-major RGB, f64) under `th`.
pub fn render_f64(g: &Gaussians, cam: &Camera, s: &RenderSettings, th: &Thresholds) -> Vec<DVec3> {
    let (w, h) = (cam.width as usize, cam.height as usize);
    let splats = sorted_projection(g, cam, s);
    let b = blend(&splats, w, h, th);
    let bg = v(s.background);
    (0..w * h)
        .map(|k| {
            let mut t = 1.0;
            let mut c = DVec3::ZERO;
            let (px, py) = (k % w, k / w);
            for &si in &b.order[k] {
                let (alpha, _, _) = alpha_of(&splats[si], px, py, th).expect("blended");
                c += splats[si].colour * alpha * t;
                t *= 1.0 - alpha;
            }
            c + bg * t
        })
        .collect()
}

/// Gradients of `L` given `dl_dcolour` (row-major RGB per pixel), under `th`: the rasteriser's backward, then the
/// projection's.
pub fn backward_f64(
    g: &Gaussians,
    cam: &Camera,
    s: &RenderSettings,
    th: &Thresholds,
    dl_dcolour: &[DVec3],
) -> Grads {
    project_backward_f64(
        g,
        cam,
        s,
        &rasterize_backward_f64(g, cam, s, th, dl_dcolour),
    )
}

/// Per splat (by index in the scene; zero for splats that do not project), the gradient with respect to its
/// projection: what the GPU's `rasterize_backward` + `reduce_grads` hand `project_backward`.
#[derive(Debug, Clone, PartialEq)]
pub struct ScreenGrads {
    /// dL/d mean2d, pixels.
    pub mean2d: Vec<DVec2>,
    /// dL/d conic (a, b, c) of `a dx² + 2 b dx dy + c dy²`.
    pub conic: Vec<DVec3>,
    /// dL/d activated opacity.
    pub opacity: Vec<f64>,
    /// dL/d colour (the SH evaluated for this camera).
    pub colour: Vec<DVec3>,
}

/// The rasteriser's backward: from `dl_dcolour` to each splat's [`ScreenGrads`].
pub fn rasterize_backward_f64(
    g: &Gaussians,
    cam: &Camera,
    s: &RenderSettings,
    th: &Thresholds,
    dl_dcolour: &[DVec3],
) -> ScreenGrads {
    let (w, h) = (cam.width as usize, cam.height as usize);
    let splats = sorted_projection(g, cam, s);
    let b = blend(&splats, w, h, th);
    let bg = v(s.background);
    let mut out = ScreenGrads {
        mean2d: vec![DVec2::ZERO; g.len()],
        conic: vec![DVec3::ZERO; g.len()],
        opacity: vec![0.0; g.len()],
        colour: vec![DVec3::ZERO; g.len()],
    };
    for (k, &dl) in dl_dcolour.iter().enumerate().take(w * h) {
        let (px, py) = (k % w, k / w);
        let mut t = b.t_final[k];
        // Colour of everything behind the current splat, background included, as seen through it.
        let mut behind = bg * t;
        for &si in b.order[k].iter().rev() {
            let sp = &splats[si];
            let i = sp.index;
            let (alpha, gauss, d) = alpha_of(sp, px, py, th).expect("blended");
            t /= 1.0 - alpha;
            out.colour[i] += dl * (alpha * t);
            let d_alpha = dl.dot(sp.colour * t - behind / (1.0 - alpha));
            behind += sp.colour * (alpha * t);
            if sp.opacity * gauss > th.alpha_max {
                continue; // clamped at alpha_max
            }
            out.opacity[i] += d_alpha * gauss;
            let d_power = d_alpha * alpha;
            let q = sp.conic;
            out.mean2d[i] +=
                d_power * DVec2::new(-(q.x * d.x + q.y * d.y), -(q.y * d.x + q.z * d.y));
            out.conic[i] += d_power * DVec3::new(-0.5 * d.x * d.x, -d.x * d.y, -0.5 * d.y * d.y);
        }
    }
    out
}

/// The projection's backward: from each splat's [`ScreenGrads`] to its raw parameters (for the splats that
/// project; the others get zeros).
pub fn project_backward_f64(
    g: &Gaussians,
    cam: &Camera,
    s: &RenderSettings,
    screen: &ScreenGrads,
) -> Grads {
    let c = cam_d(cam);
    let mut out = Grads::zeros(g.len(), g.coeffs_per_splat());
    for sp in sorted_projection(g, cam, s) {
        let i = sp.index;
        project_backward(
            g,
            &sp,
            &c,
            screen.mean2d[i],
            screen.conic[i],
            screen.colour[i],
            screen.opacity[i],
            &mut out,
        );
    }
    out
}

#[allow(clippy::too_many_arguments)]
fn project_backward(
    g: &Gaussians,
    sp: &Proj,
    c: &CamD,
    d_mean2d: DVec2,
    d_conic: DVec3,
    d_colour: DVec3,
    d_opacity: f64,
    out: &mut Grads,
) {
    let i = sp.index;
    out.mean2d[i] += d_mean2d;
    // Opacity: sigmoid.
    out.opacity_logits[i] += d_opacity * sp.opacity * (1.0 - sp.opacity);
    // Colour: max(0.5 + Σ basis_k sh_k, 0), per channel.
    let dir = (v(g.means[i]) - c.centre).normalize();
    let basis = sh::basis(g.sh_degree, dir.as_vec3());
    let k = g.coeffs_per_splat();
    let mut d_dir = DVec3::ZERO;
    for (j, bk) in basis.iter().enumerate() {
        let coeff = g.sh_of(i)[j];
        for ch in 0..3 {
            if !sp.clamped[ch] {
                out.sh[i * k + j][ch] += d_colour[ch] * *bk as f64;
                d_dir += basis_gradient(j, dir) * (d_colour[ch] * coeff[ch] as f64);
            }
        }
    }
    // dir = (m − centre) / |m − centre|.
    let dist = (v(g.means[i]) - c.centre).length();
    out.means[i] += (d_dir - dir * dir.dot(d_dir)) / dist;
    // Conic = inverse(Σ2D): dL/dΣ2D = −Q G Q with G the symmetric gradient of Q.
    let q = DMat2::from_cols(
        DVec2::new(sp.conic.x, sp.conic.y),
        DVec2::new(sp.conic.y, sp.conic.z),
    );
    let gq = DMat2::from_cols(
        DVec2::new(d_conic.x, 0.5 * d_conic.y),
        DVec2::new(0.5 * d_conic.y, d_conic.z),
    );
    let d_cov2d = -(q * gq * q); // symmetric, entries are dL/dA, dL/dB / 2, dL/dC
    // Σ2D = J Σc Jᵀ (+ low-pass, no gradient).
    let p = sp.p;
    let tx_c = (p.x / p.z).clamp(-c.lim_x, c.lim_x);
    let ty_c = (p.y / p.z).clamp(-c.lim_y, c.lim_y);
    let clamped_x = (p.x / p.z).abs() > c.lim_x;
    let clamped_y = (p.y / p.z).abs() > c.lim_y;
    let tx = tx_c * p.z;
    let ty = ty_c * p.z;
    let z2 = p.z * p.z;
    // J as a 3x3 with a zero last row (glam is column-major).
    let j = DMat3::from_cols(
        DVec3::new(c.fx / p.z, 0.0, 0.0),
        DVec3::new(0.0, c.fy / p.z, 0.0),
        DVec3::new(-c.fx * tx / z2, -c.fy * ty / z2, 0.0),
    );
    let m2 = DMat3::from_cols(
        DVec3::new(d_cov2d.x_axis.x, d_cov2d.x_axis.y, 0.0),
        DVec3::new(d_cov2d.y_axis.x, d_cov2d.y_axis.y, 0.0),
        DVec3::ZERO,
    );
    let rs = rot(g.rotations[i].as_dquat()) * DMat3::from_diagonal(v(g.log_scales[i]).exp());
    let sigma = rs * rs.transpose();
    let sigma_c = c.w * sigma * c.w.transpose();
    let d_sigma_c = j.transpose() * m2 * j;
    let d_j = 2.0 * m2 * j * sigma_c; // rows 0, 1 meaningful
    // J entries: J00 = fx/z, J11 = fy/z, J02 = −fx tx/z², J12 = −fy ty/z².
    let (dj00, dj11, dj02, dj12) = (d_j.x_axis.x, d_j.y_axis.y, d_j.z_axis.x, d_j.z_axis.y);
    let mut d_p = DVec3::ZERO;
    d_p.z += dj00 * (-c.fx / z2) + dj11 * (-c.fy / z2);
    // J02 = −fx tx / z²; tx = x when unclamped, ±lim·z when clamped.
    if clamped_x {
        d_p.z += dj02 * (c.fx * tx_c / z2); // −fx (tx_c z)/z² = −fx tx_c / z
    } else {
        d_p.x += dj02 * (-c.fx / z2);
        d_p.z += dj02 * (2.0 * c.fx * tx / (z2 * p.z));
    }
    if clamped_y {
        d_p.z += dj12 * (c.fy * ty_c / z2);
    } else {
        d_p.y += dj12 * (-c.fy / z2);
        d_p.z += dj12 * (2.0 * c.fy * ty / (z2 * p.z));
    }
    // mean2d = (fx x/z + cx, fy y/z + cy).
    d_p.x += d_mean2d.x * c.fx / p.z;
    d_p.y += d_mean2d.y * c.fy / p.z;
    d_p.z += -(d_mean2d.x * c.fx * p.x + d_mean2d.y * c.fy * p.y) / z2;
    out.means[i] += c.w.transpose() * d_p;
    // Σc = W Σ Wᵀ, Σ = M Mᵀ, M = R S.
    let d_sigma = c.w.transpose() * d_sigma_c * c.w;
    let d_m = 2.0 * d_sigma * rs;
    let r = rot(g.rotations[i].as_dquat());
    let scale = v(g.log_scales[i]).exp();
    let d_scale = DVec3::new(
        d_m.x_axis.dot(r.x_axis),
        d_m.y_axis.dot(r.y_axis),
        d_m.z_axis.dot(r.z_axis),
    );
    out.log_scales[i] += d_scale * scale;
    let d_r = DMat3::from_cols(
        d_m.x_axis * scale.x,
        d_m.y_axis * scale.y,
        d_m.z_axis * scale.z,
    );
    out.rotations[i] = add_quat(
        out.rotations[i],
        quat_backward(g.rotations[i].as_dquat(), d_r),
    );
}

fn add_quat(a: DQuat, b: DQuat) -> DQuat {
    DQuat::from_xyzw(a.x + b.x, a.y + b.y, a.z + b.z, a.w + b.w)
}

/// dL/dq for `R(q / |q|)` given `dL/dR` (column-major: `g.col(c)[r] = dL/dR_rc`).
pub fn quat_backward(q: DQuat, g: DMat3) -> DQuat {
    let len = q.length();
    let n = q / len;
    let (w, x, y, z) = (n.w, n.x, n.y, n.z);
    let gr = |r: usize, c: usize| g.col(c)[r];
    let dw = 2.0
        * (gr(1, 0) * z - gr(2, 0) * y - gr(0, 1) * z + gr(2, 1) * x + gr(0, 2) * y - gr(1, 2) * x);
    let dx = 2.0
        * (gr(1, 0) * y + gr(2, 0) * z + gr(0, 1) * y - 2.0 * gr(1, 1) * x
            + gr(2, 1) * w
            + gr(0, 2) * z
            - gr(1, 2) * w
            - 2.0 * gr(2, 2) * x);
    let dy = 2.0
        * (-2.0 * gr(0, 0) * y + gr(1, 0) * x - gr(2, 0) * w
            + gr(0, 1) * x
            + gr(2, 1) * z
            + gr(0, 2) * w
            + gr(1, 2) * z
            - 2.0 * gr(2, 2) * y);
    let dz = 2.0
        * (-2.0 * gr(0, 0) * z + gr(1, 0) * w + gr(2, 0) * x - gr(0, 1) * w - 2.0 * gr(1, 1) * z
            + gr(0, 2) * x
            + gr(1, 2) * y
            + gr(2, 1) * y);
    let dn = DQuat::from_xyzw(dx, dy, dz, dw);
    // Through the normalisation: (dn − n (n · dn)) / |q|.
    let dot = n.x * dn.x + n.y * dn.y + n.z * dn.z + n.w * dn.w;
    DQuat::from_xyzw(
        (dn.x - n.x * dot) / len,
        (dn.y - n.y * dot) / len,
        (dn.z - n.z * dot) / len,
        (dn.w - n.w * dot) / len,
    )
}

/// ∇ of SH basis function `k` (the order of `gaussians::sh::basis`) with respect to the direction's components.
pub fn basis_gradient(k: usize, d: DVec3) -> DVec3 {
    let (x, y, z) = (d.x, d.y, d.z);
    let c1 = sh::C1 as f64;
    let c2 = sh::C2.map(|c| c as f64);
    let c3 = sh::C3.map(|c| c as f64);
    match k {
        1 => DVec3::new(0.0, -c1, 0.0),
        2 => DVec3::new(0.0, 0.0, c1),
        3 => DVec3::new(-c1, 0.0, 0.0),
        4 => c2[0] * DVec3::new(y, x, 0.0),
        5 => c2[1] * DVec3::new(0.0, z, y),
        6 => c2[2] * DVec3::new(-2.0 * x, -2.0 * y, 4.0 * z),
        7 => c2[3] * DVec3::new(z, 0.0, x),
        8 => c2[4] * DVec3::new(2.0 * x, -2.0 * y, 0.0),
        9 => c3[0] * DVec3::new(6.0 * x * y, 3.0 * x * x - 3.0 * y * y, 0.0),
        10 => c3[1] * DVec3::new(y * z, x * z, x * y),
        11 => c3[2] * DVec3::new(-2.0 * x * y, 4.0 * z * z - x * x - 3.0 * y * y, 8.0 * y * z),
        12 => {
            c3[3]
                * DVec3::new(
                    -6.0 * x * z,
                    -6.0 * y * z,
                    6.0 * z * z - 3.0 * x * x - 3.0 * y * y,
                )
        }
        13 => c3[4] * DVec3::new(4.0 * z * z - 3.0 * x * x - y * y, -2.0 * x * y, 8.0 * x * z),
        14 => c3[5] * DVec3::new(2.0 * x * z, -2.0 * y * z, x * x - y * y),
        15 => c3[6] * DVec3::new(3.0 * x * x - 3.0 * y * y, -6.0 * x * y, 0.0),
        _ => DVec3::ZERO,
    }
}
