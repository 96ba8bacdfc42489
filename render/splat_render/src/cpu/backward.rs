//! The CPU path's backward: from `dL/d(colour image)` to every splat parameter, for training without a GPU.
//!
//! [`CpuRenderer::render_for_backward`] keeps what the backward needs ([`CpuForward`]: the projection, the tile
//! lists, each pixel's transmittance left and how far down its tile's list it blended). The rasteriser's backward
//! then walks each tile's list back to front, 8 pixels per SIMD vector, with the same alphas as the forward (same
//! [`exp_neg`], same cuts), the gradient rule of `reference_backward::rasterize_backward_f64` in f32; each tile's
//! sums per splat are reduced over the tiles in tile order (in f64), so reruns are bit-identical whatever the thread
//! count. The projection's backward is the reference's own (`project_backward_f64`, f64, per visible splat).

use gaussians::Gaussians;
use glam::{DVec2, DVec3, Vec3};
use rayon::prelude::*;
use wide::f32x8;

use super::bins::TileLists;
use super::blend::{
    Band, H, L, Splat2d, T, TileRect, blend_tile, column_dx, column_terms, exp_neg, reach_rows,
    write_tile,
};
use super::{CpuRenderer, blank, check_cameras};
use crate::backward::SplatGrads;
use crate::camera::Camera;
use crate::error::RenderError;
use crate::reference;
use crate::reference_backward::{ScreenGrads, project_backward_f64};
use crate::types::{ALPHA_MAX, ALPHA_MIN, Frame, RenderSettings, TILE, tiles};

/// What a CPU render keeps for its backward (the CPU path's `RenderOutput`).
pub struct CpuForward {
    camera: Camera,
    settings: RenderSettings,
    /// Scene index of each projected splat, in the lists' order.
    index: Vec<usize>,
    lists: TileLists,
    /// Per pixel: transmittance left, and one past the last list position blended.
    t_final: Vec<f32>,
    last: Vec<u32>,
    splats: usize,
}

impl CpuForward {
    pub fn camera(&self) -> &Camera {
        &self.camera
    }
}

/// One list entry's screen-space gradient sums over a tile: colour (3), opacity, mean2d (2), conic (3).
type EntryGrad = [f32; 9];

impl CpuRenderer {
    /// Render one camera (no meshes) and keep what [`CpuRenderer::backward`] needs.
    pub fn render_for_backward(
        &self,
        splats: &Gaussians,
        camera: &Camera,
        settings: &RenderSettings,
    ) -> Result<(Frame, CpuForward), RenderError> {
        if splats.is_empty() {
            return Err(RenderError::EmptyScene);
        }
        check_cameras(std::slice::from_ref(camera))?;
        let projected = reference::project_sorted(splats, camera, settings);
        let lists = TileLists::new(&projected, camera.width, camera.height);
        let (w, h) = (camera.width as usize, camera.height as usize);
        let mut frame = blank(camera);
        let mut t_final = vec![1.0f32; w * h];
        let mut last = vec![0u32; w * h];
        let n = TILE as usize * w;
        let (tiles_x, _) = tiles(camera.width, camera.height);
        frame
            .rgb
            .par_chunks_mut(n)
            .zip(frame.alpha.par_chunks_mut(n))
            .zip(frame.depth.par_chunks_mut(n))
            .zip(frame.depth_median.par_chunks_mut(n))
            .zip(t_final.par_chunks_mut(n).zip(last.par_chunks_mut(n)))
            .enumerate()
            .for_each(|(ty, ((((rgb, alpha), depth), median), (t, l)))| {
                let mut band = Band {
                    rgb,
                    alpha,
                    depth,
                    median,
                    aux: Some((t, l)),
                };
                for tx in 0..tiles_x {
                    let rect = tile_rect(camera, tx, ty as u32);
                    let list = lists.list(tx, ty as u32);
                    let (tile, _) = blend_tile::<false>(&lists.splats, list, rect, None, w);
                    write_tile(&tile, rect, None, settings.background, w, &mut band);
                }
            });
        Ok((
            frame,
            CpuForward {
                camera: *camera,
                settings: *settings,
                index: projected.iter().map(|p| p.index).collect(),
                lists,
                t_final,
                last,
                splats: splats.len(),
            },
        ))
    }

    /// Gradients of the loss with respect to every parameter of `splats` (the scene `fwd` rendered), from
    /// `dl_dcolour` (row-major, one per pixel), in the layout the optimiser takes ([`SplatGrads`], SH at the scene's
    /// degree).
    pub fn backward(
        &self,
        splats: &Gaussians,
        fwd: &CpuForward,
        dl_dcolour: &[Vec3],
    ) -> Result<SplatGrads, RenderError> {
        let screen = self.screen_backward(splats, fwd, dl_dcolour)?;
        let grads = project_backward_f64(splats, &fwd.camera, &fwd.settings, &screen);
        let half = DVec2::new(
            0.5 * fwd.camera.width as f64,
            0.5 * fwd.camera.height as f64,
        );
        let n = splats.len();
        Ok(SplatGrads {
            means_opacity: (0..n)
                .map(|i| {
                    let m = grads.means[i];
                    [m.x, m.y, m.z, grads.opacity_logits[i]].map(|v| v as f32)
                })
                .collect(),
            log_scales_grad2d: (0..n)
                .map(|i| {
                    let s = grads.log_scales[i];
                    [s.x, s.y, s.z, (grads.mean2d[i] * half).length()].map(|v| v as f32)
                })
                .collect(),
            rotations: grads
                .rotations
                .iter()
                .map(|q| [q.w, q.x, q.y, q.z].map(|v| v as f32))
                .collect(),
            sh: grads.sh.iter().flatten().map(|&v| v as f32).collect(),
        })
    }

    /// The rasteriser's backward alone: each splat's gradient with respect to its projection (what
    /// `reference_backward::rasterize_backward_f64` computes), by scene index.
    pub fn screen_backward(
        &self,
        splats: &Gaussians,
        fwd: &CpuForward,
        dl_dcolour: &[Vec3],
    ) -> Result<ScreenGrads, RenderError> {
        let cam = &fwd.camera;
        let (w, h) = (cam.width as usize, cam.height as usize);
        if dl_dcolour.len() != w * h || splats.len() != fwd.splats {
            return Err(RenderError::Mismatch(format!(
                "{} pixel gradients and {} splats for a {w}x{h} render of {} splats",
                dl_dcolour.len(),
                splats.len(),
                fwd.splats
            )));
        }
        let (tiles_x, tiles_y) = tiles(cam.width, cam.height);
        let per_tile: Vec<Vec<EntryGrad>> = (0..tiles_x * tiles_y)
            .into_par_iter()
            .map(|t| {
                let (tx, ty) = (t % tiles_x, t / tiles_x);
                let rect = tile_rect(cam, tx, ty);
                backward_tile(fwd, fwd.lists.list(tx, ty), rect, dl_dcolour)
            })
            .collect();
        // Sums per projected splat, over the tiles in order (f64: the order, not rounding, decides the result).
        let mut sums = vec![[0.0f64; 9]; fwd.index.len()];
        for (t, grads) in per_tile.iter().enumerate() {
            let list = fwd.lists.list(t as u32 % tiles_x, t as u32 / tiles_x);
            for (&k, g) in list.iter().zip(grads) {
                for (s, v) in sums[k as usize].iter_mut().zip(g) {
                    *s += *v as f64;
                }
            }
        }
        let n = splats.len();
        let mut out = ScreenGrads {
            mean2d: vec![DVec2::ZERO; n],
            conic: vec![DVec3::ZERO; n],
            opacity: vec![0.0; n],
            colour: vec![DVec3::ZERO; n],
        };
        for (k, s) in sums.iter().enumerate() {
            let i = fwd.index[k];
            out.colour[i] = DVec3::new(s[0], s[1], s[2]);
            out.opacity[i] = s[3];
            out.mean2d[i] = DVec2::new(s[4], s[5]);
            out.conic[i] = DVec3::new(s[6], s[7], s[8]);
        }
        Ok(out)
    }
}

fn tile_rect(cam: &Camera, tx: u32, ty: u32) -> TileRect {
    TileRect {
        x0: tx * TILE,
        y0: ty * TILE,
        width: (cam.width - tx * TILE).min(TILE) as usize,
        height: (cam.height - ty * TILE).min(TILE) as usize,
    }
}

/// The backward over one tile: its list walked back to front from the furthest position any pixel blended to.
/// Returns each list entry's gradient sums over the tile's pixels.
fn backward_tile(
    fwd: &CpuForward,
    list: &[u32],
    rect: TileRect,
    dl_dcolour: &[Vec3],
) -> Vec<EntryGrad> {
    let w = fwd.camera.width as usize;
    let bg = fwd.settings.background;
    let zero = f32x8::splat(0.0);
    let s = f32x8::splat;
    // Per pixel state, [row][half row]: transmittance (walked back up), the colour behind, dL/dcolour, reach.
    let mut t = [[zero; H]; T];
    let mut behind = [[[zero; 3]; H]; T];
    let mut dl = [[[zero; 3]; H]; T];
    let mut last = [[zero; H]; T];
    let mut furthest = 0u32;
    for j in 0..rect.height {
        for h in 0..H {
            let mut lanes = [[0.0f32; L]; 8];
            #[allow(clippy::needless_range_loop)] // `l` indexes every row of `lanes`
            for l in 0..L {
                let i = h * L + l;
                if i >= rect.width {
                    continue;
                }
                let k = (rect.y0 as usize + j) * w + rect.x0 as usize + i;
                let (tf, reach, g) = (fwd.t_final[k], fwd.last[k], dl_dcolour[k]);
                furthest = furthest.max(reach);
                lanes[0][l] = tf;
                lanes[1][l] = reach as f32;
                for c in 0..3 {
                    lanes[2 + c][l] = bg[c] * tf;
                    lanes[5 + c][l] = g[c];
                }
            }
            t[j][h] = f32x8::new(lanes[0]);
            last[j][h] = f32x8::new(lanes[1]);
            for c in 0..3 {
                behind[j][h][c] = f32x8::new(lanes[2 + c]);
                dl[j][h][c] = f32x8::new(lanes[5 + c]);
            }
        }
    }
    let splats: &[Splat2d] = &fwd.lists.splats;
    let mut out = vec![[0.0f32; 9]; list.len()];
    let yc = rect.y0 as f32 + 0.5;
    let xc = rect.x0 as f32 + 0.5;
    for n in (0..(furthest as usize).min(list.len())).rev() {
        let sp = &splats[list[n] as usize];
        let Some((top, bottom)) = reach_rows(sp, rect) else {
            continue;
        };
        let position = s(n as f32);
        let (ax, bx) = column_terms(sp, rect);
        let colour = [s(sp.colour.x), s(sp.colour.y), s(sp.colour.z)];
        let (a, b, c) = (s(sp.conic.x), s(sp.conic.y), s(sp.conic.z));
        let mut acc = [zero; 9];
        for j in top..=bottom {
            let dy_f = sp.mean.y - (yc + j as f32);
            let (dy, cy) = (s(dy_f), s(sp.conic.z * dy_f * dy_f));
            for h in 0..H {
                let power = s(-0.5) * (ax[h] + cy) - bx[h] * dy;
                let gauss = exp_neg(power);
                let raw = s(sp.opacity) * gauss;
                let alpha = raw.min(s(ALPHA_MAX));
                let blended = position.simd_lt(last[j][h])
                    & power.simd_le(zero)
                    & alpha.simd_ge(s(ALPHA_MIN));
                if blended.none() {
                    continue;
                }
                let one_minus = s(1.0) - alpha;
                let t_before = blended.select(t[j][h] / one_minus, t[j][h]);
                let weight = (alpha * t_before) & blended;
                let mut d_alpha = zero;
                for ch in 0..3 {
                    acc[ch] += dl[j][h][ch] * weight;
                    d_alpha +=
                        dl[j][h][ch] * (colour[ch] * t_before - behind[j][h][ch] / one_minus);
                    behind[j][h][ch] += colour[ch] * weight;
                }
                t[j][h] = t_before;
                // Clamped at ALPHA_MAX: the alpha does not depend on the splat's shape or opacity there.
                let free = blended & raw.simd_le(s(ALPHA_MAX));
                acc[3] += (d_alpha * gauss) & free;
                let d_power = (d_alpha * alpha) & free;
                let dx = column_dx(sp, xc, h);
                acc[4] += d_power * -(a * dx + b * dy);
                acc[5] += d_power * -(b * dx + c * dy);
                acc[6] += d_power * (s(-0.5) * dx * dx);
                acc[7] += d_power * -(dx * dy);
                acc[8] += d_power * (s(-0.5) * dy * dy);
            }
        }
        out[n] = acc.map(|v| v.reduce_add());
    }
    out
}
