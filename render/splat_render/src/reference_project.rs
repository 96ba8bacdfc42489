//! The one projection of the CPU references (in f64): EWA with the clamped Jacobian, low-pass, 3σ radius, frustum
//! and screen culling, SH colour. The f32 reference rasteriser (`reference.rs`) rounds its result to f32; the f64
//! backward (`reference_backward.rs`) differentiates it.

use gaussians::{Gaussians, sh};
use glam::{DMat3, DQuat, DVec2, DVec3, Vec3};

use crate::camera::Camera;
use crate::types::{EIGEN_FLOOR, RenderSettings, SIGMAS, TAN_CLAMP};

/// One splat after projection, with what its backward needs.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Proj {
    pub(crate) index: usize,
    pub(crate) p: DVec3,
    pub(crate) mean2d: DVec2,
    pub(crate) conic: DVec3,
    pub(crate) radius: f64,
    pub(crate) colour: DVec3,
    /// Which colour channels were clamped at 0.
    pub(crate) clamped: [bool; 3],
    pub(crate) opacity: f64,
}

pub(crate) fn rot(q: DQuat) -> DMat3 {
    DMat3::from_quat(q.normalize())
}

pub(crate) fn v(a: Vec3) -> DVec3 {
    a.as_dvec3()
}

pub(crate) struct CamD {
    pub(crate) w: DMat3,
    pub(crate) t: DVec3,
    pub(crate) fx: f64,
    pub(crate) fy: f64,
    pub(crate) cx: f64,
    pub(crate) cy: f64,
    pub(crate) lim_x: f64,
    pub(crate) lim_y: f64,
    pub(crate) centre: DVec3,
}

pub(crate) fn cam_d(cam: &Camera) -> CamD {
    CamD {
        w: cam.rot_cw.as_dmat3(),
        t: v(cam.t_cw),
        fx: cam.fx as f64,
        fy: cam.fy as f64,
        cx: cam.cx as f64,
        cy: cam.cy as f64,
        lim_x: TAN_CLAMP as f64 * 0.5 * cam.width as f64 / cam.fx as f64,
        lim_y: TAN_CLAMP as f64 * 0.5 * cam.height as f64 / cam.fy as f64,
        centre: v(cam.centre()),
    }
}

pub(crate) fn project(
    g: &Gaussians,
    i: usize,
    c: &CamD,
    cam: &Camera,
    s: &RenderSettings,
) -> Option<Proj> {
    let p = c.w * v(g.means[i]) + c.t;
    if p.z <= s.near as f64 || p.z >= s.far as f64 {
        return None;
    }
    let m = rot(g.rotations[i].as_dquat()) * DMat3::from_diagonal(v(g.log_scales[i]).exp());
    let sigma_c = c.w * (m * m.transpose()) * c.w.transpose();
    let tx = (p.x / p.z).clamp(-c.lim_x, c.lim_x) * p.z;
    let ty = (p.y / p.z).clamp(-c.lim_y, c.lim_y) * p.z;
    let j0 = DVec3::new(c.fx / p.z, 0.0, -c.fx * tx / (p.z * p.z));
    let j1 = DVec3::new(0.0, c.fy / p.z, -c.fy * ty / (p.z * p.z));
    let lp = s.low_pass as f64;
    let a = j0.dot(sigma_c * j0) + lp;
    let b = j0.dot(sigma_c * j1);
    let cc = j1.dot(sigma_c * j1) + lp;
    let det = a * cc - b * b;
    if det <= 0.0 {
        return None;
    }
    let mid = 0.5 * (a + cc);
    let lambda = mid + (mid * mid - det).max(EIGEN_FLOOR as f64).sqrt();
    let radius = (SIGMAS as f64 * lambda.sqrt()).ceil();
    let mean2d = DVec2::new(c.fx * p.x / p.z + c.cx, c.fy * p.y / p.z + c.cy);
    if mean2d.x + radius < 0.0
        || mean2d.y + radius < 0.0
        || mean2d.x - radius > cam.width as f64
        || mean2d.y - radius > cam.height as f64
    {
        return None;
    }
    let dir = (v(g.means[i]) - c.centre).normalize();
    let basis = sh::basis(g.sh_degree, dir.as_vec3());
    let mut raw = DVec3::splat(0.5);
    for (k, b) in basis.iter().enumerate() {
        raw += DVec3::from_array(g.sh_of(i)[k].map(|x| x as f64)) * *b as f64;
    }
    Some(Proj {
        index: i,
        p,
        mean2d,
        conic: DVec3::new(cc / det, -b / det, a / det),
        radius,
        colour: raw.max(DVec3::ZERO),
        clamped: [raw.x < 0.0, raw.y < 0.0, raw.z < 0.0],
        opacity: 1.0 / (1.0 + (-(g.opacity_logits[i] as f64)).exp()),
    })
}
