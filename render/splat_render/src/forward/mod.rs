//! The GPU forward rasteriser (`shared/design/splatting.md` §3). A batch of cameras is one chain of dispatches,
//! each pass over all cameras at once (the camera index is part of the work item), and one read-back:
//!
//! 1. `project` (per splat chunk, workgroup z = camera): EWA projection, culling, SH colour, depth key and a
//!    visibility mask for every (camera, splat) pair;
//! 2. the visible pairs compacted (lampshade, stable), `visible_dispatch` sizes the passes over them, and one radix
//!    sort of the batch's visible pairs by depth (32-bit keys, stable: equal depths keep camera and splat order);
//! 3. `count_tiles` + exclusive prefix sum: each visible pair's slot in the intersection list;
//! 4. `emit_intersections`: (tile, slot) pairs in depth order, tile ids running over the whole batch, then a
//!    stable radix sort by tile id on `⌈log2 tiles⌉` bits, so each tile's run stays front to back;
//! 5. `tile_ranges`, then `rasterize`: one workgroup per 16×16 tile of every camera (and, for
//!    [`SplatRenderer::render_with_prior`], a second rasterisation without meshes over the same lists).
//!
//! Each camera's frame is what a batch of one gives, bit for bit (tests check it). Buffers are kept between
//! calls and grown when a batch needs more. The intersection list is sized from the previous frames; when a batch
//! needs more, it is grown and the batch rendered again. Every storage binding stays under the adapter's
//! `max_storage_buffer_binding_size` (128 MiB on lavapipe): splat parameters are split into chunks, each with its
//! own buffers, and a batch takes only as many cameras as its per-pair and per-pixel buffers fit.

pub mod inspect;
mod passes;
mod scene;

pub use scene::GpuScene;

use glam::Vec3;
use lampshade::{KeyValueCompactor, KeyValueSorter, Scanner};

use crate::camera::Camera;
use crate::context::GpuContext;
use crate::error::RenderError;
use crate::gpu_types::{BatchSlot, CAMERA_STRIDE, CameraUniform, ProjectedGpu};
use crate::gpu_util::{self, Binding, Resource};
use crate::mesh::{MeshPass, MeshScene};
use crate::types::{Frame, MAX_SIDE, RenderSettings, tiles};

/// Pixels each rasteriser invocation blends (`ROWS` in `rasterize.wgsl`). On a CPU adapter (lavapipe) the reads of
/// the splat batch from workgroup memory, not the arithmetic, bound the pass: 8 pixels per read renders 2.4x faster
/// than 1 there (20 x 256x144, 10k splats). On a GPU, one pixel per invocation keeps occupancy up.
pub fn raster_rows(cpu_adapter: bool) -> u32 {
    if cpu_adapter { 8 } else { 1 }
}

/// The WGSL sources of the forward passes as a CPU adapter runs them (naga validates them in a test).
pub fn shader_sources() -> Vec<(&'static str, String)> {
    shader_sources_for(raster_rows(true))
}

/// The WGSL sources of the forward passes, each prefixed with the constants and `common.wgsl`, the rasteriser
/// blending `rows` pixels per invocation (a divisor of the tile side).
pub fn shader_sources_for(rows: u32) -> Vec<(&'static str, String)> {
    let raster = format!(
        "const ROWS: u32 = {rows}u;\n{}",
        include_str!("shaders/rasterize.wgsl")
    );
    gpu_util::with_common(&[
        ("project", include_str!("shaders/project.wgsl")),
        (
            "visible_dispatch",
            include_str!("shaders/visible_dispatch.wgsl"),
        ),
        ("count_tiles", include_str!("shaders/count_tiles.wgsl")),
        (
            "emit_intersections",
            include_str!("shaders/emit_intersections.wgsl"),
        ),
        ("tile_ranges", include_str!("shaders/tile_ranges.wgsl")),
        ("rasterize", &raster),
    ])
}

/// Byte sizes of one pixel in the two output buffers (rgba f32, expected + median depth f32).
const RGBA_BYTES: u64 = 16;
const DEPTH_BYTES: u64 = 8;
const KEY_VALUE_BYTES: u64 = size_of::<lampshade::KeyValue>() as u64;
/// Cameras' outputs read back per submission at most (bytes), so huge batches are split.
const STAGING_BUDGET: u64 = 256 << 20;
/// Camera entries per batch at most (mesh layers are an array texture; wgpu's default limit is 256 layers).
const MAX_BATCH_ENTRIES: usize = 256;

pub(crate) struct Pipelines {
    project: wgpu::ComputePipeline,
    visible_dispatch: wgpu::ComputePipeline,
    count_tiles: wgpu::ComputePipeline,
    emit: wgpu::ComputePipeline,
    ranges: wgpu::ComputePipeline,
    raster: wgpu::ComputePipeline,
    project_layout: wgpu::BindGroupLayout,
    visible_layout: wgpu::BindGroupLayout,
    count_layout: wgpu::BindGroupLayout,
    emit_layout: wgpu::BindGroupLayout,
    ranges_layout: wgpu::BindGroupLayout,
    raster_layout: wgpu::BindGroupLayout,
    pub(crate) chunk_layout: wgpu::BindGroupLayout,
}

/// Working buffers of one batch, reused across batches and calls. "Pairs" are (camera, splat) pairs, at
/// `camera * splats + splat`; after compaction and the depth sort only the visible ones are listed.
pub(crate) struct Work {
    pub(crate) max_pairs: u32,
    pub(crate) capacity: u32,
    pub(crate) max_pixels: u32,
    pub(crate) max_tiles: u32,
    pub(crate) max_cameras: u32,
    /// One [`CameraUniform`] per batch entry at [`CAMERA_STRIDE`] (a storage array and dynamic-offset uniforms).
    pub(crate) cameras: wgpu::Buffer,
    pub(crate) projected: wgpu::Buffer,
    pub(crate) depth_keys: wgpu::Buffer,
    pub(crate) visible: wgpu::Buffer,
    pub(crate) visible_keys: wgpu::Buffer,
    /// [0]: visible pairs (the compaction's count, the depth sort's length).
    pub(crate) visible_count: wgpu::Buffer,
    /// Indirect dispatch over the visible pairs.
    pub(crate) visible_args: wgpu::Buffer,
    pub(crate) depth_sorted: wgpu::Buffer,
    pub(crate) tile_counts: wgpu::Buffer,
    pub(crate) tile_offsets: wgpu::Buffer,
    pub(crate) intersections: wgpu::Buffer,
    pub(crate) intersections_sorted: wgpu::Buffer,
    pub(crate) totals: wgpu::Buffer,
    pub(crate) ranges: wgpu::Buffer,
    pub(crate) out_rgba: wgpu::Buffer,
    pub(crate) out_depth: wgpu::Buffer,
    pub(crate) isect_splat: wgpu::Buffer,
    pub(crate) out_last: wgpu::Buffer,
    project_group: wgpu::BindGroup,
    visible_group: wgpu::BindGroup,
    count_group: wgpu::BindGroup,
    emit_group: wgpu::BindGroup,
    ranges_group: wgpu::BindGroup,
    /// Raster bind group, made again when the mesh layers are.
    raster_group: Option<wgpu::BindGroup>,
}

/// What a single-camera render hands its backward pass (Brush's `render_aux`): the working buffers it filled
/// (projection, depth and tile sorts, per-pixel last splat) and the camera and scene size they belong to. Only
/// [`SplatRenderer::render_for_backward`] (or `render_for_backward_on_gpu`) makes one, so differentiating anything
/// else is a type error; give it back with [`SplatRenderer::reclaim`] to reuse its buffers.
pub struct RenderOutput {
    pub(crate) work: Work,
    pub(crate) camera: Camera,
    pub(crate) num_splats: u32,
}

impl RenderOutput {
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    pub fn num_splats(&self) -> u32 {
        self.num_splats
    }

    /// The rendered frame, read back (pixels start at 0: a single-camera render).
    pub fn frame(&self, ctx: &GpuContext) -> Result<Frame, RenderError> {
        let (w, h) = (self.camera.width, self.camera.height);
        let px = w as u64 * h as u64;
        let rgba: Vec<[f32; 4]> = bytemuck::pod_collect_to_vec(&gpu_util::copy_and_read(
            ctx,
            &self.work.out_rgba,
            px * RGBA_BYTES,
        )?);
        let depth: Vec<[f32; 2]> = bytemuck::pod_collect_to_vec(&gpu_util::copy_and_read(
            ctx,
            &self.work.out_depth,
            px * DEPTH_BYTES,
        )?);
        Ok(Frame {
            width: w,
            height: h,
            rgb: rgba.iter().map(|p| Vec3::new(p[0], p[1], p[2])).collect(),
            alpha: rgba.iter().map(|p| p[3]).collect(),
            depth: depth.iter().map(|d| d[0]).collect(),
            depth_median: depth.iter().map(|d| d[1]).collect(),
        })
    }
}

/// Renders splat scenes (and optional meshes) for batches of cameras.
pub struct SplatRenderer {
    pub(crate) ctx: GpuContext,
    pub(crate) pipelines: Pipelines,
    depth_sorter: KeyValueSorter,
    tile_sorter: KeyValueSorter,
    compactor: KeyValueCompactor,
    scanner: Scanner,
    mesh: MeshPass,
    work: Option<Work>,
    /// Intersections per (camera, splat) pair the last batches needed (the next buffer size guess).
    intersections_per_pair: f32,
    /// Largest storage binding in bytes the renderer plans for: the adapter's limit unless lowered
    /// ([`SplatRenderer::set_binding_limit`]) to test chunking and batch splitting with small scenes.
    binding_limit: u64,
}

impl SplatRenderer {
    pub fn new(ctx: &GpuContext) -> Self {
        Self::with_raster_rows(ctx, raster_rows(ctx.is_cpu()))
    }

    /// A renderer whose rasteriser blends `rows` pixels per invocation (1, 2, 4, 8 or 16; [`raster_rows`] picks it
    /// for the adapter): the frames are the same bit for bit, only the speed differs.
    pub fn with_raster_rows(ctx: &GpuContext, rows: u32) -> Self {
        assert!(
            rows > 0 && crate::types::TILE.is_multiple_of(rows),
            "raster rows must divide the tile side"
        );
        let device = &ctx.device;
        let cs = wgpu::ShaderStages::COMPUTE;
        use Binding::*;
        let project_layout = gpu_util::layout(
            device,
            "project",
            cs,
            &[
                StorageRead,
                StorageReadWrite,
                StorageReadWrite,
                StorageReadWrite,
            ],
        );
        let chunk_layout = scene::chunk_layout(device);
        let visible_layout = gpu_util::layout(
            device,
            "visible_dispatch",
            cs,
            &[StorageRead, StorageReadWrite],
        );
        let count_layout = gpu_util::layout(
            device,
            "count_tiles",
            cs,
            &[
                StorageRead,
                StorageRead,
                StorageRead,
                StorageReadWrite,
                StorageRead,
            ],
        );
        let emit_layout = gpu_util::layout(
            device,
            "emit_intersections",
            cs,
            &[
                StorageRead,
                StorageRead,
                StorageRead,
                StorageRead,
                StorageRead,
                StorageReadWrite,
                StorageReadWrite,
                StorageReadWrite,
                StorageRead,
            ],
        );
        let ranges_layout = gpu_util::layout(
            device,
            "tile_ranges",
            cs,
            &[StorageRead, StorageRead, StorageRead, StorageReadWrite],
        );
        let raster_layout = gpu_util::layout(
            device,
            "rasterize",
            cs,
            &[
                StorageRead,
                StorageRead,
                StorageRead,
                StorageRead,
                StorageReadWrite,
                StorageReadWrite,
                TextureArray,
                StorageReadWrite,
                StorageRead,
            ],
        );
        let sources = shader_sources_for(rows);
        let pipelines = Pipelines {
            project: gpu_util::named_pipeline(
                device,
                &sources,
                "project",
                &[&project_layout, &chunk_layout],
            ),
            visible_dispatch: gpu_util::named_pipeline(
                device,
                &sources,
                "visible_dispatch",
                &[&visible_layout],
            ),
            count_tiles: gpu_util::named_pipeline(
                device,
                &sources,
                "count_tiles",
                &[&count_layout],
            ),
            emit: gpu_util::named_pipeline(device, &sources, "emit_intersections", &[&emit_layout]),
            ranges: gpu_util::named_pipeline(device, &sources, "tile_ranges", &[&ranges_layout]),
            raster: gpu_util::named_pipeline(device, &sources, "rasterize", &[&raster_layout]),
            project_layout,
            visible_layout,
            count_layout,
            emit_layout,
            ranges_layout,
            raster_layout,
            chunk_layout,
        };
        Self {
            ctx: ctx.clone(),
            pipelines,
            depth_sorter: KeyValueSorter::new_for_adapter(device, &ctx.queue, &ctx.adapter_info),
            tile_sorter: KeyValueSorter::new_for_adapter(device, &ctx.queue, &ctx.adapter_info),
            compactor: KeyValueCompactor::new(device, &ctx.queue),
            scanner: Scanner::new_for_adapter(device, &ctx.queue, &ctx.adapter_info),
            mesh: MeshPass::new(ctx),
            work: None,
            intersections_per_pair: 1.0,
            binding_limit: ctx.max_binding(),
        }
    }

    pub fn context(&self) -> &GpuContext {
        &self.ctx
    }

    /// Upload a splat scene for rendering. Splat parameters are split into chunks so that no binding exceeds the
    /// adapter's limit; the per-splat working buffers (48 B each) must fit one binding, which bounds a scene at about
    /// 2.8 M splats on lavapipe's 128 MiB.
    pub fn upload(&self, g: &gaussians::Gaussians) -> Result<GpuScene, RenderError> {
        GpuScene::upload(
            &self.ctx,
            &self.pipelines.chunk_layout,
            g,
            self.binding_limit,
        )
    }

    /// Plan for storage bindings of at most `bytes` (below the adapter's limit): splat parameters uploaded after
    /// this are chunked to it, and batches of several cameras are cut so that their pairs and intersections fit it
    /// (a single camera's pairs are never cut). For testing the chunked and split paths with small scenes; frames
    /// do not change.
    pub fn set_binding_limit(&mut self, bytes: u64) {
        self.binding_limit = bytes.min(self.ctx.max_binding());
    }

    /// Render every camera; frames come back in camera order.
    pub fn render(
        &mut self,
        scene: &GpuScene,
        cameras: &[Camera],
        settings: &RenderSettings,
        meshes: Option<&MeshScene>,
    ) -> Result<Vec<Frame>, RenderError> {
        self.render_batches(scene, cameras, settings, meshes, false, true)
    }

    /// Render one camera without meshes and keep what the backward pass needs (see [`RenderOutput`]).
    pub fn render_for_backward(
        &mut self,
        scene: &GpuScene,
        camera: &Camera,
        settings: &RenderSettings,
    ) -> Result<(Frame, RenderOutput), RenderError> {
        let (mut frames, output) = self.single_for_backward(scene, camera, settings, true)?;
        Ok((frames.pop().expect("one frame per camera"), output))
    }

    /// [`SplatRenderer::render_for_backward`] without reading the frame back (a GPU loss reads the render where it
    /// is; [`RenderOutput::frame`] reads it when wanted).
    pub fn render_for_backward_on_gpu(
        &mut self,
        scene: &GpuScene,
        camera: &Camera,
        settings: &RenderSettings,
    ) -> Result<RenderOutput, RenderError> {
        Ok(self.single_for_backward(scene, camera, settings, false)?.1)
    }

    fn single_for_backward(
        &mut self,
        scene: &GpuScene,
        camera: &Camera,
        settings: &RenderSettings,
        read: bool,
    ) -> Result<(Vec<Frame>, RenderOutput), RenderError> {
        let frames = self.render_batches(
            scene,
            std::slice::from_ref(camera),
            settings,
            None,
            false,
            read,
        )?;
        let work = self
            .work
            .take()
            .expect("a render fills the working buffers");
        let output = RenderOutput {
            work,
            camera: *camera,
            num_splats: scene.len(),
        };
        Ok((frames, output))
    }

    /// Take back the buffers of a [`RenderOutput`] whose backward pass is done (the next render reuses them).
    pub fn reclaim(&mut self, output: RenderOutput) {
        if self.work.is_none() {
            self.work = Some(output.work);
        }
    }

    /// Render every camera with `meshes` and, from the same projection and sorts, without them (the splats
    /// alone: what a UAV's prior map of a static site shows from that pose). Returns `(with, without)` per camera;
    /// one extra rasterisation per camera instead of a second render.
    pub fn render_with_prior(
        &mut self,
        scene: &GpuScene,
        cameras: &[Camera],
        settings: &RenderSettings,
        meshes: &MeshScene,
    ) -> Result<Vec<(Frame, Frame)>, RenderError> {
        if meshes.is_empty() {
            let frames = self.render(scene, cameras, settings, None)?;
            return Ok(frames.into_iter().map(|f| (f.clone(), f)).collect());
        }
        let frames = self.render_batches(scene, cameras, settings, Some(meshes), true, true)?;
        let mut it = frames.into_iter();
        let mut out = Vec::with_capacity(cameras.len());
        while let (Some(a), Some(b)) = (it.next(), it.next()) {
            out.push((a, b));
        }
        Ok(out)
    }
}
