//! The native CPU rasteriser: the same frames as the GPU passes and the f32 reference (`reference.rs`), made for
//! machines without a GPU, where it is several times faster than wgpu on Mesa's lavapipe.
//!
//! Per camera (cameras in parallel with rayon):
//! 1. projection and depth sort: the references' own ([`reference::project_sorted`], splats in parallel);
//! 2. tile binning ([`bins`]): counts, prefix sum, fill in depth order, with the GPU's tile rule;
//! 3. the mesh layer, when meshes are given ([`mesh_layer`]);
//!
//! then every band of 16-pixel-high tiles of every camera in parallel: each tile blended front to back a row of
//! 16 pixels at a time ([`blend`]), with early termination when all its pixels are done, and resolved against the
//! mesh layer and the background (`reference::resolve`). Tiles are independent and each is computed in one fixed
//! order, so the frames do not depend on the thread count and reruns are bit-identical.
//!
//! [`CpuRenderer::render_with_prior`] rasterises each camera with and without the meshes from one projection and
//! binning; tiles the meshes do not reach are blended once and copied. [`CpuRenderer::render_for_backward`] and
//! [`CpuRenderer::backward`] ([`backward`]) are the training step's forward and backward on this path.

mod backward;
mod bins;
pub(crate) mod blend;
mod mesh_layer;

pub use backward::CpuForward;
pub use mesh_layer::mesh_layer;

use gaussians::Gaussians;
use rayon::prelude::*;

use crate::camera::Camera;
use crate::error::RenderError;
use crate::mesh::TriangleMesh;
use crate::reference;
use crate::types::{Frame, MAX_SIDE, MeshSample, RenderSettings, TILE, tiles};
use bins::TileLists;
use blend::{Band, TileRect, Work, blend_tile, write_tile};

/// The CPU rasteriser (stateless: the rayon thread pool it runs on is the caller's).
#[derive(Debug, Clone, Copy, Default)]
pub struct CpuRenderer;

/// Work done for a batch, summed over its cameras, for benchmarks (`blends` is what the speed-of-light estimate
/// starts from).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct CpuStats {
    /// Splats left after culling.
    pub visible: u64,
    /// Splat-tile pairs listed.
    pub pairs: u64,
    /// Splat rows evaluated (16 pixel lanes each; rows out of a splat's reach are skipped).
    pub rows: u64,
    /// Splat-pixel blends: alpha past the cut at a pixel still blending (what the image needs).
    pub blends: u64,
}

/// A camera's frame and, for [`CpuRenderer::render_with_prior`], its prior frame.
type FramePair = (Frame, Option<Frame>);

/// One camera prepared for blending.
struct Prepared {
    lists: TileLists,
    mesh: Option<Vec<Option<MeshSample>>>,
}

impl CpuRenderer {
    pub fn new() -> Self {
        Self
    }

    /// Render every camera of `splats` over `meshes` (empty: none); frames in camera order.
    pub fn render(
        &self,
        splats: &Gaussians,
        cameras: &[Camera],
        settings: &RenderSettings,
        meshes: &[TriangleMesh],
    ) -> Result<Vec<Frame>, RenderError> {
        Ok(self
            .render_inner::<false>(splats, cameras, settings, meshes, false)?
            .0
            .into_iter()
            .map(|(f, _)| f)
            .collect())
    }

    /// Render every camera with `meshes` and, from the same projection and tile lists, without them (a UAV's prior
    /// map of the static site from that pose). Returns `(with, without)` per camera.
    pub fn render_with_prior(
        &self,
        splats: &Gaussians,
        cameras: &[Camera],
        settings: &RenderSettings,
        meshes: &[TriangleMesh],
    ) -> Result<Vec<(Frame, Frame)>, RenderError> {
        Ok(self
            .render_inner::<false>(splats, cameras, settings, meshes, true)?
            .0
            .into_iter()
            .map(|(f, p)| {
                let p = p.expect("a prior frame per camera");
                (f, p)
            })
            .collect())
    }

    /// [`CpuRenderer::render`] (no meshes) with the work counted (a little slower).
    pub fn render_counted(
        &self,
        splats: &Gaussians,
        cameras: &[Camera],
        settings: &RenderSettings,
    ) -> Result<(Vec<Frame>, CpuStats), RenderError> {
        let (frames, stats) = self.render_inner::<true>(splats, cameras, settings, &[], false)?;
        Ok((frames.into_iter().map(|(f, _)| f).collect(), stats))
    }

    fn render_inner<const COUNT: bool>(
        &self,
        splats: &Gaussians,
        cameras: &[Camera],
        settings: &RenderSettings,
        meshes: &[TriangleMesh],
        prior: bool,
    ) -> Result<(Vec<FramePair>, CpuStats), RenderError> {
        if splats.is_empty() {
            return Err(RenderError::EmptyScene);
        }
        check_cameras(cameras)?;
        let prepared: Vec<Prepared> = cameras
            .par_iter()
            .map(|cam| {
                let projected = reference::project_sorted(splats, cam, settings);
                Prepared {
                    lists: TileLists::new(&projected, cam.width, cam.height),
                    mesh: if meshes.is_empty() {
                        None
                    } else {
                        mesh_layer::mesh_layer(cam, meshes, settings.near)
                    },
                }
            })
            .collect();
        let mut stats = CpuStats {
            visible: prepared.iter().map(|p| p.lists.splats.len() as u64).sum(),
            pairs: prepared.iter().map(|p| p.lists.pairs() as u64).sum(),
            ..Default::default()
        };
        let mut frames: Vec<FramePair> = cameras
            .iter()
            .map(|c| (blank(c), prior.then(|| blank(c))))
            .collect();
        // Work items: one band of tiles (TILE rows) of one camera, with its output rows.
        let mut items = Vec::new();
        for (c, (frame, prior_frame)) in frames.iter_mut().enumerate() {
            let w = frame.width as usize;
            let n = TILE as usize * w;
            let bands = bands_of(frame, n);
            let prior_bands: Vec<Option<Band>> = match prior_frame {
                Some(p) => bands_of(p, n).into_iter().map(Some).collect(),
                None => std::iter::repeat_with(|| None).take(bands.len()).collect(),
            };
            for (ty, (band, prior_band)) in bands.into_iter().zip(prior_bands).enumerate() {
                items.push((c, ty as u32, band, prior_band));
            }
        }
        let work = items
            .into_par_iter()
            .map(|(c, ty, mut band, prior_band)| {
                render_band::<COUNT>(
                    &cameras[c],
                    &prepared[c],
                    ty,
                    settings,
                    &mut band,
                    prior_band,
                )
            })
            .reduce(Work::default, |a, b| Work {
                rows: a.rows + b.rows,
                blends: a.blends + b.blends,
            });
        (stats.rows, stats.blends) = (work.rows, work.blends);
        Ok((frames, stats))
    }
}

/// The GPU path's checks of camera sizes and values, with its errors.
fn check_cameras(cameras: &[Camera]) -> Result<(), RenderError> {
    for (index, cam) in cameras.iter().enumerate() {
        cam.check(index, MAX_SIDE, u64::MAX)?;
    }
    Ok(())
}

/// A frame of `cam`'s size, to be filled.
fn blank(cam: &Camera) -> Frame {
    let n = cam.width as usize * cam.height as usize;
    Frame {
        width: cam.width,
        height: cam.height,
        rgb: vec![glam::Vec3::ZERO; n],
        alpha: vec![0.0; n],
        depth: vec![0.0; n],
        depth_median: vec![0.0; n],
    }
}

/// A frame's outputs cut into bands of `n` pixels (TILE rows each, the last one shorter).
fn bands_of(f: &mut Frame, n: usize) -> Vec<Band<'_>> {
    f.rgb
        .chunks_mut(n)
        .zip(f.alpha.chunks_mut(n))
        .zip(f.depth.chunks_mut(n))
        .zip(f.depth_median.chunks_mut(n))
        .map(|(((rgb, alpha), depth), median)| Band {
            rgb,
            alpha,
            depth,
            median,
            aux: None,
        })
        .collect()
}

/// Blend and write every tile of band `ty` of one camera (and of its prior frame, without meshes); the work done
/// when `COUNT`.
fn render_band<const COUNT: bool>(
    cam: &Camera,
    p: &Prepared,
    ty: u32,
    s: &RenderSettings,
    band: &mut Band,
    mut prior: Option<Band>,
) -> Work {
    let mut work = Work::default();
    let (w, h) = (cam.width, cam.height);
    let (tiles_x, _) = tiles(w, h);
    let mesh = p.mesh.as_deref();
    for tx in 0..tiles_x {
        let rect = TileRect {
            x0: tx * TILE,
            y0: ty * TILE,
            width: (w - tx * TILE).min(TILE) as usize,
            height: (h - ty * TILE).min(TILE) as usize,
        };
        let list = p.lists.list(tx, ty);
        let meshed = mesh.filter(|m| tile_has_mesh(m, rect, w as usize));
        let (tile, done) = blend_tile::<COUNT>(&p.lists.splats, list, rect, meshed, w as usize);
        work.rows += done.rows;
        work.blends += done.blends;
        write_tile(&tile, rect, meshed, s.background, w as usize, band);
        if let Some(prior) = prior.as_mut() {
            if meshed.is_some() {
                let (bare, _) = blend_tile::<false>(&p.lists.splats, list, rect, None, w as usize);
                write_tile(&bare, rect, None, s.background, w as usize, prior);
            } else {
                write_tile(&tile, rect, None, s.background, w as usize, prior);
            }
        }
    }
    work
}

/// Whether any pixel of the tile at `rect` has a mesh sample.
fn tile_has_mesh(mesh: &[Option<MeshSample>], rect: TileRect, w: usize) -> bool {
    (0..rect.height).any(|j| {
        let row = (rect.y0 as usize + j) * w + rect.x0 as usize;
        mesh[row..row + rect.width].iter().any(Option::is_some)
    })
}
