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

    /// Validate the cameras, then render them in batches that fit the read-back budget and the per-binding limit.
    /// With `prior`, each camera yields two frames (with meshes, then without), adjacent.
    fn render_batches(
        &mut self,
        scene: &GpuScene,
        cameras: &[Camera],
        settings: &RenderSettings,
        meshes: Option<&MeshScene>,
        prior: bool,
        read: bool,
    ) -> Result<Vec<Frame>, RenderError> {
        let per_camera = if prior { 2 } else { 1 };
        let limit = self.ctx.max_binding();
        let max_side = self.ctx.limits.max_texture_dimension_2d.min(MAX_SIDE);
        let max_pixels = limit / RGBA_BYTES / per_camera;
        for (index, cam) in cameras.iter().enumerate() {
            cam.check(index, max_side, max_pixels)?;
        }
        let mut frames = Vec::with_capacity(cameras.len() * per_camera as usize);
        let mut start = 0;
        while start < cameras.len() {
            let end = self.batch_end(scene, cameras, start, prior);
            frames.extend(self.render_group(
                scene,
                &cameras[start..end],
                settings,
                meshes,
                prior,
                read,
            )?);
            start = end;
        }
        Ok(frames)
    }

    /// The end of the batch that starts at `cameras[start]`: as many cameras as the staging budget, the per-pixel
    /// and per-pair bindings and the layer limit allow (at least one).
    fn batch_end(&self, scene: &GpuScene, cameras: &[Camera], start: usize, prior: bool) -> usize {
        let per_camera = if prior { 2 } else { 1 };
        let limit = self.binding_limit;
        let pair_bytes = scene.len() as u64 * size_of::<ProjectedGpu>() as u64;
        let mut end = start;
        let (mut staging, mut pixels) = (0u64, 0u64);
        while end < cameras.len() {
            let px = cameras[end].width as u64 * cameras[end].height as u64 * per_camera;
            let count = (end - start + 1) as u64;
            let fits = staging + px * (RGBA_BYTES + DEPTH_BYTES) <= STAGING_BUDGET
                && (pixels + px) * RGBA_BYTES <= limit
                && count * pair_bytes <= limit
                && count * per_camera <= MAX_BATCH_ENTRIES as u64;
            if end > start && !fits {
                break;
            }
            staging += px * (RGBA_BYTES + DEPTH_BYTES);
            pixels += px;
            end += 1;
        }
        end
    }

    fn render_group(
        &mut self,
        scene: &GpuScene,
        cameras: &[Camera],
        settings: &RenderSettings,
        meshes: Option<&MeshScene>,
        prior: bool,
        read: bool,
    ) -> Result<Vec<Frame>, RenderError> {
        let pairs = scene.len() as u64 * cameras.len() as u64;
        loop {
            let (frames, needed) =
                self.try_render_group(scene, cameras, settings, meshes, prior, read)?;
            let capacity = self.work.as_ref().map_or(0, |w| w.capacity);
            if needed <= capacity as u64 {
                let per_pair = needed as f32 / pairs as f32;
                self.intersections_per_pair = self.intersections_per_pair.max(per_pair * 1.1);
                return Ok(frames);
            }
            let limit = self.binding_limit / KEY_VALUE_BYTES;
            if needed > limit && cameras.len() > 1 {
                // The batch's intersections do not fit one binding: render it in two halves.
                let (a, b) = cameras.split_at(cameras.len() / 2);
                let mut frames = self.render_group(scene, a, settings, meshes, prior, read)?;
                frames.extend(self.render_group(scene, b, settings, meshes, prior, read)?);
                return Ok(frames);
            }
            if needed > limit {
                return Err(RenderError::TooManyIntersections {
                    count: needed,
                    limit,
                });
            }
            tracing::debug!(needed, capacity, "growing the intersection buffers");
            self.intersections_per_pair = (needed as f32 * 1.25) / pairs as f32;
        }
    }

    /// Render one batch with the current capacity; returns the frames and the intersections the batch needed (more
    /// than the capacity: the frames are incomplete and the caller grows the buffers and renders again).
    fn try_render_group(
        &mut self,
        scene: &GpuScene,
        cameras: &[Camera],
        settings: &RenderSettings,
        meshes: Option<&MeshScene>,
        prior: bool,
        read: bool,
    ) -> Result<(Vec<Frame>, u64), RenderError> {
        let n = scene.len();
        let count = cameras.len() as u32;
        // At least one pair: `GpuScene::upload` refuses an empty scene.
        let pairs = n * count;
        let has_mesh = meshes.is_some_and(|m| !m.is_empty());
        // With a prior, a second entry per camera (after the first `count`) rasterises without meshes.
        let passes = if prior && has_mesh { 2 } else { 1 };
        let entries = count as usize * passes;

        // Output frames in order: per camera its frame (and, with a prior, the prior right after it).
        let outputs: Vec<&Camera> = cameras
            .iter()
            .flat_map(|c| std::iter::repeat_n(c, passes))
            .collect();
        let (pixel_offsets, total_pixels) =
            starts(outputs.iter().map(|c| c.width as u64 * c.height as u64));
        let (first_tiles, total_tiles) = starts(cameras.iter().map(|c| {
            let (x, y) = tiles(c.width, c.height);
            (x * y) as u64
        }));
        let total_tiles = total_tiles as u32;
        let (grid_x, grid_y) = cameras.iter().fold((1, 1), |(gx, gy), c| {
            let (x, y) = tiles(c.width, c.height);
            (gx.max(x), gy.max(y))
        });

        let limit = self.binding_limit / KEY_VALUE_BYTES;
        let want = ((pairs as f32 * self.intersections_per_pair) as u64)
            .clamp((1 << 14).min(limit), limit) as u32;
        self.ensure_work(
            pairs,
            want,
            total_pixels as u32,
            total_tiles,
            entries as u32,
        );
        let (mesh_w, mesh_h, layers) = if has_mesh {
            (
                cameras.iter().map(|c| c.width).max().unwrap_or(1),
                cameras.iter().map(|c| c.height).max().unwrap_or(1),
                count,
            )
        } else {
            (1, 1, 1)
        };
        let remade = self.mesh.ensure_target(&self.ctx, mesh_w, mesh_h, layers);
        let work = self.work.as_mut().expect("work buffers");
        let capacity = work.capacity;

        // One camera entry per (camera, pass) at 256-byte strides.
        let mut uniforms = vec![0u8; CAMERA_STRIDE as usize * entries];
        for k in 0..entries {
            let (i, pass) = (k % count as usize, k / count as usize);
            let slot = BatchSlot {
                camera: i as u32,
                first_tile: first_tiles[i] as u32,
                first_pixel: pixel_offsets[i * passes + pass] as u32,
                cameras: count,
            };
            let u = CameraUniform::new(
                &cameras[i],
                settings,
                n,
                has_mesh && pass == 0,
                capacity,
                slot,
            );
            let at = k * CAMERA_STRIDE as usize;
            uniforms[at..at + size_of::<CameraUniform>()].copy_from_slice(bytemuck::bytes_of(&u));
        }
        self.ctx.queue.write_buffer(&work.cameras, 0, &uniforms);
        if remade || work.raster_group.is_none() {
            work.raster_group = Some(gpu_util::bind_group(
                &self.ctx.device,
                "rasterize",
                &self.pipelines.raster_layout,
                &[
                    Resource::Buffer(&work.cameras),
                    Resource::Buffer(&work.projected),
                    Resource::Buffer(&work.intersections_sorted),
                    Resource::Buffer(&work.ranges),
                    Resource::Buffer(&work.out_rgba),
                    Resource::Buffer(&work.out_depth),
                    Resource::Texture(self.mesh.layers_view()),
                    Resource::Buffer(&work.out_last),
                    Resource::Buffer(&work.isect_splat),
                ],
            ));
        }

        // Frames (when `read`) and the intersection total come back in one staging buffer.
        let pixel_bytes = if read {
            total_pixels * (RGBA_BYTES + DEPTH_BYTES)
        } else {
            0
        };
        let staging_bytes = pixel_bytes + 16;
        let staging = gpu_util::staging(&self.ctx.device, "frames read-back", staging_bytes);
        let depth_base = total_pixels * RGBA_BYTES;
        let totals_base = pixel_bytes;
        let tile_bits = (32 - (total_tiles.max(2) - 1).leading_zeros()).max(1);
        let gpu_err = |what: &str| {
            let what = what.to_string();
            move |e: lampshade::Error| RenderError::Gpu(format!("{what}: {e}"))
        };

        let mut encoder = self.ctx.device.create_command_encoder(&Default::default());
        encoder.clear_buffer(&work.totals, 0, None);
        encoder.clear_buffer(&work.ranges, 0, Some(total_tiles as u64 * 8));
        if has_mesh && let Some(m) = meshes {
            self.mesh.record(&mut encoder, &work.cameras, cameras, m);
        }
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            pass.set_pipeline(&self.pipelines.project);
            pass.set_bind_group(0, &work.project_group, &[]);
            for chunk in scene.chunks() {
                pass.set_bind_group(1, &chunk.bind_group, &[]);
                let (gx, gy) = gpu_util::groups_1d(chunk.count);
                pass.dispatch_workgroups(gx, gy, count);
            }
        }
        self.compactor
            .record_compact(
                &mut encoder,
                &work.depth_keys,
                &work.visible,
                &work.visible_keys,
                &work.visible_count,
                pairs,
            )
            .map_err(gpu_err("visible-pair compaction"))?;
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            pass.set_pipeline(&self.pipelines.visible_dispatch);
            pass.set_bind_group(0, &work.visible_group, &[]);
            pass.dispatch_workgroups(1, 1, 1);
        }
        self.depth_sorter
            .record_sort_counted_with_key_bits(
                &mut encoder,
                &work.visible_keys,
                &work.depth_sorted,
                &work.visible_count,
                pairs,
                32,
            )
            .map_err(gpu_err("depth sort"))?;
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            pass.set_pipeline(&self.pipelines.count_tiles);
            pass.set_bind_group(0, &work.count_group, &[]);
            pass.dispatch_workgroups_indirect(&work.visible_args, 0);
        }
        self.scanner
            .record_exclusive_scan(&mut encoder, &work.tile_counts, &work.tile_offsets, pairs)
            .map_err(gpu_err("prefix sum"))?;
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            pass.set_pipeline(&self.pipelines.emit);
            pass.set_bind_group(0, &work.emit_group, &[]);
            pass.dispatch_workgroups_indirect(&work.visible_args, 0);
        }
        encoder.copy_buffer_to_buffer(&work.totals, 0, &staging, totals_base, 4);
        self.tile_sorter
            .record_sort_counted_with_key_bits(
                &mut encoder,
                &work.intersections,
                &work.intersections_sorted,
                &work.totals,
                capacity,
                tile_bits,
            )
            .map_err(gpu_err("tile sort"))?;
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            pass.set_pipeline(&self.pipelines.ranges);
            pass.set_bind_group(0, &work.ranges_group, &[]);
            pass.dispatch_workgroups_indirect(&work.totals, 4);
        }
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            pass.set_pipeline(&self.pipelines.raster);
            let g = work.raster_group.as_ref().expect("raster bind group");
            pass.set_bind_group(0, g, &[]);
            pass.dispatch_workgroups(grid_x, grid_y, entries as u32);
        }
        if read {
            encoder.copy_buffer_to_buffer(
                &work.out_rgba,
                0,
                &staging,
                0,
                total_pixels * RGBA_BYTES,
            );
            encoder.copy_buffer_to_buffer(
                &work.out_depth,
                0,
                &staging,
                depth_base,
                total_pixels * DEPTH_BYTES,
            );
        }
        self.ctx.queue.submit([encoder.finish()]);
        let bytes = gpu_util::read_back(&self.ctx, &staging, staging_bytes)?;

        let needed = u32::from_le_bytes(
            bytes[totals_base as usize..totals_base as usize + 4]
                .try_into()
                .expect("4 bytes"),
        ) as u64;
        if !read {
            return Ok((Vec::new(), needed));
        }
        let rgba: &[[f32; 4]] = bytemuck::cast_slice(&bytes[..depth_base as usize]);
        let depth: &[[f32; 2]] =
            bytemuck::cast_slice(&bytes[depth_base as usize..totals_base as usize]);
        let frames = outputs
            .iter()
            .enumerate()
            .map(|(i, cam)| {
                let at = pixel_offsets[i] as usize;
                let px = (cam.width * cam.height) as usize;
                let rgba = &rgba[at..at + px];
                let depth = &depth[at..at + px];
                Frame {
                    width: cam.width,
                    height: cam.height,
                    rgb: rgba.iter().map(|p| Vec3::new(p[0], p[1], p[2])).collect(),
                    alpha: rgba.iter().map(|p| p[3]).collect(),
                    depth: depth.iter().map(|d| d[0]).collect(),
                    depth_median: depth.iter().map(|d| d[1]).collect(),
                }
            })
            .collect();
        Ok((frames, needed))
    }

    /// Make sure the working buffers hold `max_pairs` (camera, splat) pairs, `capacity` intersections,
    /// `max_pixels` output pixels, `max_tiles` tiles and `max_cameras` camera entries; (re)create what is too small.
    fn ensure_work(
        &mut self,
        max_pairs: u32,
        capacity: u32,
        max_pixels: u32,
        max_tiles: u32,
        max_cameras: u32,
    ) {
        if let Some(w) = &self.work
            && w.max_pairs >= max_pairs
            && w.capacity >= capacity
            && w.max_pixels >= max_pixels
            && w.max_tiles >= max_tiles
            && w.max_cameras >= max_cameras
        {
            return;
        }
        let old = self.work.take();
        let keep = |f: fn(&Work) -> u32, want: u32| old.as_ref().map_or(want, |w| f(w).max(want));
        let max_pairs = keep(|w| w.max_pairs, max_pairs);
        let capacity = keep(|w| w.capacity, capacity);
        let max_pixels = keep(|w| w.max_pixels, max_pixels);
        let max_tiles = keep(|w| w.max_tiles, max_tiles);
        let max_cameras = keep(|w| w.max_cameras, max_cameras);
        drop(old);
        let d = &self.ctx.device;
        let none = wgpu::BufferUsages::empty();
        let n = max_pairs as u64;
        let cameras = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("cameras"),
            size: CAMERA_STRIDE * max_cameras as u64,
            usage: wgpu::BufferUsages::UNIFORM
                | wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let projected =
            gpu_util::storage(d, "projected", n * size_of::<ProjectedGpu>() as u64, none);
        let depth_keys = gpu_util::storage(d, "depth keys", n * KEY_VALUE_BYTES, none);
        let visible = gpu_util::storage(d, "visible", n * 4, none);
        let visible_keys = gpu_util::storage(d, "visible keys", n * KEY_VALUE_BYTES, none);
        let visible_count = gpu_util::storage(d, "visible count", 16, none);
        let visible_args =
            gpu_util::storage(d, "visible dispatch", 16, wgpu::BufferUsages::INDIRECT);
        let depth_sorted = gpu_util::storage(d, "depth sorted", n * KEY_VALUE_BYTES, none);
        let tile_counts = gpu_util::storage(d, "tile counts", n * 4, none);
        let tile_offsets = gpu_util::storage(d, "tile offsets", n * 4, none);
        let intersections =
            gpu_util::storage(d, "intersections", capacity as u64 * KEY_VALUE_BYTES, none);
        let intersections_sorted = gpu_util::storage(
            d,
            "intersections sorted",
            capacity as u64 * KEY_VALUE_BYTES,
            none,
        );
        let isect_splat = gpu_util::storage(d, "intersection pairs", capacity as u64 * 4, none);
        let out_last = gpu_util::storage(d, "out last", max_pixels as u64 * 4, none);
        let totals = gpu_util::storage(d, "totals", 16, wgpu::BufferUsages::INDIRECT);
        let ranges = gpu_util::storage(d, "tile ranges", max_tiles as u64 * 8, none);
        let out_rgba = gpu_util::storage(d, "out rgba", max_pixels as u64 * RGBA_BYTES, none);
        let out_depth = gpu_util::storage(d, "out depth", max_pixels as u64 * DEPTH_BYTES, none);
        let p = &self.pipelines;
        let group = |label, layout, buffers: &[&wgpu::Buffer]| {
            let resources: Vec<Resource> = buffers.iter().map(|b| Resource::Buffer(b)).collect();
            gpu_util::bind_group(d, label, layout, &resources)
        };
        let project_group = group(
            "project",
            &p.project_layout,
            &[&cameras, &projected, &depth_keys, &visible],
        );
        let visible_group = group(
            "visible_dispatch",
            &p.visible_layout,
            &[&visible_count, &visible_args],
        );
        let count_group = group(
            "count_tiles",
            &p.count_layout,
            &[
                &cameras,
                &projected,
                &depth_sorted,
                &tile_counts,
                &visible_count,
            ],
        );
        let emit_group = group(
            "emit_intersections",
            &p.emit_layout,
            &[
                &cameras,
                &projected,
                &depth_sorted,
                &tile_counts,
                &tile_offsets,
                &intersections,
                &totals,
                &isect_splat,
                &visible_count,
            ],
        );
        let ranges_group = group(
            "tile_ranges",
            &p.ranges_layout,
            &[&cameras, &intersections_sorted, &totals, &ranges],
        );
        // Lavapipe reports reads of never-written memory: start every buffer cleared.
        let mut encoder = d.create_command_encoder(&Default::default());
        for b in [
            &cameras,
            &projected,
            &depth_keys,
            &visible,
            &visible_keys,
            &visible_count,
            &visible_args,
            &depth_sorted,
            &tile_counts,
            &tile_offsets,
            &intersections,
            &intersections_sorted,
            &totals,
            &ranges,
            &out_rgba,
            &out_depth,
            &isect_splat,
            &out_last,
        ] {
            encoder.clear_buffer(b, 0, None);
        }
        self.ctx.queue.submit([encoder.finish()]);
        self.work = Some(Work {
            max_pairs,
            capacity,
            max_pixels,
            max_tiles,
            max_cameras,
            cameras,
            projected,
            depth_keys,
            visible,
            visible_keys,
            visible_count,
            visible_args,
            depth_sorted,
            tile_counts,
            tile_offsets,
            intersections,
            intersections_sorted,
            totals,
            ranges,
            out_rgba,
            out_depth,
            isect_splat,
            out_last,
            project_group,
            visible_group,
            count_group,
            emit_group,
            ranges_group,
            raster_group: None,
        });
    }
}

/// Where each of `sizes` starts when they are laid end to end, and their total.
fn starts(sizes: impl Iterator<Item = u64>) -> (Vec<u64>, u64) {
    let mut total = 0;
    let at = sizes
        .map(|s| {
            let at = total;
            total += s;
            at
        })
        .collect();
    (at, total)
}
