//! The GPU backward pass (`shared/design/splatting.md` §4): from `dL/d(colour image)` of a single-camera render
//! ([`SplatRenderer::render_for_backward`]'s [`RenderOutput`]) to gradients of every raw splat parameter. It
//! depends on the forward pass, never the other way round.
//!
//! `dL/d(colour image)` is an [`ImageGradient`], which stays on the GPU when [`crate::loss`] made it.
//!
//! 1. `rasterize_backward`: per tile, each pixel's blended splats back to front; per-intersection gradients of
//!    mean2d, conic, opacity and colour, summed over the tile's pixels in a fixed order;
//! 2. `reduce_grads`: each splat's intersections (contiguous slots) summed in order;
//! 3. `project_backward` (per chunk): to means, log-scales, quaternions, opacity logits and SH.
//!
//! No float atomics anywhere: the same inputs give bit-identical gradients on every run (the project's
//! determinism rule). `reference_backward.rs` is the f64 oracle.

use crate::context::GpuContext;
use crate::error::RenderError;
use crate::forward::{GpuScene, RenderOutput, SplatRenderer};
use crate::gpu_types::CameraUniform;
use crate::gpu_util::{self, Binding, Resource};
use crate::loss::ImageGradient;
use crate::types::tiles;

/// One splat's screen-space gradient as `reduce_grads` leaves it: `[(d mean2d.xy, d conic.a, d conic.b),
/// (d conic.c, d opacity, 0, 0), (d colour, 0)]`.
pub type ScreenGrad = [[f32; 4]; 3];

/// Gradients of the loss for every splat, in the layout of [`GpuScene`]'s inputs.
#[derive(Debug, Clone, PartialEq)]
pub struct SplatGrads {
    /// dL/d mean (xyz) and dL/d opacity logit (w).
    pub means_opacity: Vec<[f32; 4]>,
    /// dL/d log-scale (xyz) and |dL/d mean2d| in NDC units (w; what densification accumulates).
    pub log_scales_grad2d: Vec<[f32; 4]>,
    /// dL/d quaternion (w, x, y, z) before normalisation.
    pub rotations: Vec<[f32; 4]>,
    /// dL/d SH, `[splat][coefficient][rgb]`.
    pub sh: Vec<f32>,
}

pub fn shader_sources() -> Vec<(&'static str, String)> {
    gpu_util::with_common(&[
        (
            "rasterize_backward",
            include_str!("shaders/rasterize_backward.wgsl"),
        ),
        ("reduce_grads", include_str!("shaders/reduce_grads.wgsl")),
        (
            "project_backward",
            include_str!("shaders/project_backward.wgsl"),
        ),
    ])
}

/// The backward pipelines, made once per renderer (their splat-chunk layout is the renderer's).
pub struct SplatBackward {
    ctx: GpuContext,
    raster: wgpu::ComputePipeline,
    reduce: wgpu::ComputePipeline,
    project: wgpu::ComputePipeline,
    raster_layout: wgpu::BindGroupLayout,
    reduce_layout: wgpu::BindGroupLayout,
    project_layout: wgpu::BindGroupLayout,
    sh_grad_layout: wgpu::BindGroupLayout,
}

impl SplatBackward {
    pub fn new(renderer: &SplatRenderer) -> Self {
        let ctx = renderer.context().clone();
        let device = &ctx.device;
        let chunk_layout = &renderer.pipelines.chunk_layout;
        use Binding::*;
        let cs = wgpu::ShaderStages::COMPUTE;
        let raster_layout = gpu_util::layout(
            device,
            "rasterize_backward",
            cs,
            &[
                DynamicUniform,
                StorageRead,
                StorageRead,
                StorageRead,
                StorageRead,
                StorageRead,
                StorageRead,
                StorageRead,
                StorageReadWrite,
            ],
        );
        let reduce_layout = gpu_util::layout(
            device,
            "reduce_grads",
            cs,
            &[
                DynamicUniform,
                StorageRead,
                StorageRead,
                StorageRead,
                StorageRead,
                StorageReadWrite,
                StorageRead,
            ],
        );
        let project_layout = gpu_util::layout(
            device,
            "project_backward",
            cs,
            &[
                DynamicUniform,
                StorageRead,
                StorageRead,
                StorageReadWrite,
                StorageReadWrite,
                StorageReadWrite,
            ],
        );
        let sh_grad_layout = gpu_util::layout(device, "sh grads", cs, &[StorageReadWrite]);
        let sources = shader_sources();
        Self {
            ctx: ctx.clone(),
            raster: gpu_util::named_pipeline(
                device,
                &sources,
                "rasterize_backward",
                &[&raster_layout],
            ),
            reduce: gpu_util::named_pipeline(device, &sources, "reduce_grads", &[&reduce_layout]),
            project: gpu_util::named_pipeline(
                device,
                &sources,
                "project_backward",
                &[&project_layout, chunk_layout, &sh_grad_layout],
            ),
            raster_layout,
            reduce_layout,
            project_layout,
            sh_grad_layout,
        }
    }
}

impl SplatBackward {
    /// The layout of one chunk's SH gradients (group 2 of `project_backward`, read by the optimiser step).
    pub(crate) fn sh_grad_layout(&self) -> &wgpu::BindGroupLayout {
        &self.sh_grad_layout
    }

    /// Gradients of the loss with respect to every splat parameter of `scene`, from the render `output` holds and
    /// `dl`, the loss gradient with respect to that render ([`crate::loss::PhotometricLoss`] makes one on the GPU,
    /// [`ImageGradient::from_pixels`] from the CPU).
    pub fn backward(
        &self,
        scene: &GpuScene,
        output: &RenderOutput,
        dl: &ImageGradient,
    ) -> Result<SplatGrads, RenderError> {
        self.backward_on_gpu(scene, output, dl)?.read(&self.ctx)
    }

    /// [`SplatBackward::backward`], and per splat the [`ScreenGrad`] `reduce_grads` handed `project_backward` (the
    /// per-pass tests compare them with `reference_backward::rasterize_backward_f64`).
    pub fn backward_with_screen_grads(
        &self,
        scene: &GpuScene,
        output: &RenderOutput,
        dl: &ImageGradient,
    ) -> Result<(SplatGrads, Vec<ScreenGrad>), RenderError> {
        let g = self.backward_on_gpu(scene, output, dl)?;
        let screen = gpu_util::copy_and_read(&self.ctx, &g.screen, g.len as u64 * 48)?;
        Ok((g.read(&self.ctx)?, bytemuck::pod_collect_to_vec(&screen)))
    }

    /// The gradients left on the GPU ([`GpuGrads`]), for the GPU-resident training step ([`crate::optim`]).
    pub fn backward_on_gpu(
        &self,
        scene: &GpuScene,
        output: &RenderOutput,
        dl: &ImageGradient,
    ) -> Result<GpuGrads, RenderError> {
        let (cam, n) = (output.camera, output.num_splats);
        if n != scene.len() || (dl.width, dl.height) != (cam.width, cam.height) {
            return Err(RenderError::Gpu(format!(
                "backward: a {}x{} gradient image for a {}x{} render of {} splats (scene has {})",
                dl.width,
                dl.height,
                cam.width,
                cam.height,
                n,
                scene.len()
            )));
        }
        let coeffs = scene.coeffs() as u64;
        let limit = self.ctx.max_binding();
        let work = &output.work;
        let d = &self.ctx.device;
        let none = wgpu::BufferUsages::empty();
        let capacity = work.capacity as u64;
        if capacity * 48 > limit {
            return Err(RenderError::TooManyIntersections {
                count: capacity,
                limit: limit / 48,
            });
        }
        let dl_buf = &dl.buffer;
        let grad_isect = gpu_util::storage(d, "intersection grads", capacity * 48, none);
        let grad2d = gpu_util::storage(d, "splat 2-D grads", n as u64 * 48, none);
        let g_means = gpu_util::storage(d, "mean grads", n as u64 * 16, none);
        let g_scales = gpu_util::storage(d, "scale grads", n as u64 * 16, none);
        let g_quats = gpu_util::storage(d, "rotation grads", n as u64 * 16, none);
        // SH gradients per parameter chunk (the scene's chunks keep every binding under the limit).
        let g_sh: Vec<(wgpu::Buffer, wgpu::BindGroup, u64)> = scene
            .chunks()
            .iter()
            .map(|c| {
                let bytes = c.count as u64 * coeffs * 12;
                let buf = gpu_util::storage(d, "sh grads", bytes, none);
                let group = gpu_util::bind_group(
                    d,
                    "sh grads",
                    &self.sh_grad_layout,
                    &[Resource::Buffer(&buf)],
                );
                (buf, group, bytes)
            })
            .collect();
        let cam_res = || Resource::BufferHead(&work.cameras, size_of::<CameraUniform>() as u64);
        let raster_group = gpu_util::bind_group(
            d,
            "rasterize_backward",
            &self.raster_layout,
            &[
                cam_res(),
                Resource::Buffer(&work.projected),
                Resource::Buffer(&work.intersections_sorted),
                Resource::Buffer(&work.ranges),
                Resource::Buffer(&work.isect_splat),
                Resource::Buffer(&work.out_rgba),
                Resource::Buffer(&work.out_last),
                Resource::Buffer(dl_buf),
                Resource::Buffer(&grad_isect),
            ],
        );
        let reduce_group = gpu_util::bind_group(
            d,
            "reduce_grads",
            &self.reduce_layout,
            &[
                cam_res(),
                Resource::Buffer(&work.depth_sorted),
                Resource::Buffer(&work.tile_counts),
                Resource::Buffer(&work.tile_offsets),
                Resource::Buffer(&grad_isect),
                Resource::Buffer(&grad2d),
                Resource::Buffer(&work.visible_count),
            ],
        );
        let project_group = gpu_util::bind_group(
            d,
            "project_backward",
            &self.project_layout,
            &[
                cam_res(),
                Resource::Buffer(&work.projected),
                Resource::Buffer(&grad2d),
                Resource::Buffer(&g_means),
                Resource::Buffer(&g_scales),
                Resource::Buffer(&g_quats),
            ],
        );
        let offset = [0u32];
        let mut encoder = d.create_command_encoder(&Default::default());
        encoder.clear_buffer(&grad_isect, 0, None);
        encoder.clear_buffer(&grad2d, 0, None);
        {
            let mut p = encoder.begin_compute_pass(&Default::default());
            p.set_pipeline(&self.raster);
            p.set_bind_group(0, &raster_group, &offset);
            let (tx, ty) = tiles(cam.width, cam.height);
            p.dispatch_workgroups(tx, ty, 1);
        }
        {
            let mut p = encoder.begin_compute_pass(&Default::default());
            p.set_pipeline(&self.reduce);
            p.set_bind_group(0, &reduce_group, &offset);
            let (gx, gy) = gpu_util::groups_1d(n);
            p.dispatch_workgroups(gx, gy, 1);
        }
        {
            let mut p = encoder.begin_compute_pass(&Default::default());
            p.set_pipeline(&self.project);
            p.set_bind_group(0, &project_group, &offset);
            for (chunk, (_, sh_group, _)) in scene.chunks().iter().zip(&g_sh) {
                p.set_bind_group(1, &chunk.bind_group, &[]);
                p.set_bind_group(2, sh_group, &[]);
                let (gx, gy) = gpu_util::groups_1d(chunk.count);
                p.dispatch_workgroups(gx, gy, 1);
            }
        }
        self.ctx.queue.submit([encoder.finish()]);
        Ok(GpuGrads {
            len: n,
            coeffs: coeffs as u32,
            means_opacity: g_means,
            log_scales_grad2d: g_scales,
            rotations: g_quats,
            sh: g_sh,
            screen: grad2d,
        })
    }
}

/// The gradients of one backward pass, still on the GPU: the [`SplatGrads`] groups as storage buffers (SH per
/// parameter chunk of the scene, with the chunk's bind group for passes that read them).
pub struct GpuGrads {
    pub(crate) len: u32,
    pub(crate) coeffs: u32,
    pub(crate) means_opacity: wgpu::Buffer,
    pub(crate) log_scales_grad2d: wgpu::Buffer,
    pub(crate) rotations: wgpu::Buffer,
    /// Per chunk: its SH gradients, a bind group of them (`sh grads` layout), and their size in bytes.
    pub(crate) sh: Vec<(wgpu::Buffer, wgpu::BindGroup, u64)>,
    /// Per splat the [`ScreenGrad`] (`reduce_grads`' output).
    pub(crate) screen: wgpu::Buffer,
}

impl GpuGrads {
    /// Read them back (one submit, one wait per buffer).
    pub fn read(&self, ctx: &GpuContext) -> Result<SplatGrads, RenderError> {
        let n = self.len as u64;
        let d = &ctx.device;
        let staging = gpu_util::staging(d, "grads read-back", n * 48);
        let sh_staging: Vec<wgpu::Buffer> = self
            .sh
            .iter()
            .map(|(_, _, bytes)| gpu_util::staging(d, "sh grads read-back", *bytes))
            .collect();
        let mut encoder = d.create_command_encoder(&Default::default());
        for (k, buf) in [
            &self.means_opacity,
            &self.log_scales_grad2d,
            &self.rotations,
        ]
        .into_iter()
        .enumerate()
        {
            encoder.copy_buffer_to_buffer(buf, 0, &staging, k as u64 * n * 16, n * 16);
        }
        for ((buf, _, bytes), st) in self.sh.iter().zip(&sh_staging) {
            encoder.copy_buffer_to_buffer(buf, 0, st, 0, *bytes);
        }
        ctx.queue.submit([encoder.finish()]);
        let bytes = gpu_util::read_back(ctx, &staging, n * 48)?;
        let (a, rest) = bytes.split_at(n as usize * 16);
        let (b, c) = rest.split_at(n as usize * 16);
        let mut sh = Vec::with_capacity(n as usize * self.coeffs as usize * 3);
        for ((_, _, bytes), st) in self.sh.iter().zip(&sh_staging) {
            let bytes = gpu_util::read_back(ctx, st, *bytes)?;
            sh.extend_from_slice(bytemuck::cast_slice::<u8, f32>(&bytes));
        }
        Ok(SplatGrads {
            means_opacity: bytemuck::pod_collect_to_vec(a),
            log_scales_grad2d: bytemuck::pod_collect_to_vec(b),
            rotations: bytemuck::pod_collect_to_vec(c),
            sh,
        })
    }
}
