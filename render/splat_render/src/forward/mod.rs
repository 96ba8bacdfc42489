//! The GPU forward rasteriser (`shared/design/splatting.md` §3), one batch of cameras per submission:
//!
//! 1. `project` (per splat chunk): EWA projection, culling, SH colour, depth key;
//! 2. radix sort of all splats by depth (lampshade, 32-bit keys; culled splats sort last);
//! 3. `count_tiles` + exclusive prefix sum: each splat's slot in the intersection list;
//! 4. `emit_intersections`: (tile, splat) pairs in depth order, then a stable radix sort by tile id on
//!    `⌈log2 tiles⌉` bits, so each tile's run stays front to back;
//! 5. `tile_ranges`, then `rasterize`: one workgroup per 16×16 tile.
//!
//! Buffers are kept between calls and grown when a batch needs more. The intersection list is sized from the
//! previous frames; when a frame needs more, it is grown and the batch rendered again. Every storage binding
//! stays under the adapter's `max_storage_buffer_binding_size` (128 MiB on lavapipe): splat parameters are split
//! into chunks, each with its own buffers.

mod gpu_types;
mod scene;

pub use gpu_types::{CAMERA_STRIDE, CameraUniform, ChunkUniform, ProjectedGpu, TILE, tiles};
pub use scene::GpuScene;

use glam::Vec3;
use lampshade::{KeyValueSorter, Scanner};

use crate::camera::Camera;
use crate::context::GpuContext;
use crate::error::RenderError;
use crate::gpu_util::{self, Binding, Resource};
use crate::mesh::{MeshPass, MeshScene};
use crate::reference::{Frame, RenderSettings};

/// The WGSL sources of the forward passes, each prefixed with `common.wgsl` (naga validates them in a test).
pub fn shader_sources() -> Vec<(&'static str, String)> {
    gpu_util::with_common(&[
        ("project", include_str!("shaders/project.wgsl")),
        ("count_tiles", include_str!("shaders/count_tiles.wgsl")),
        (
            "emit_intersections",
            include_str!("shaders/emit_intersections.wgsl"),
        ),
        ("tile_ranges", include_str!("shaders/tile_ranges.wgsl")),
        ("rasterize", include_str!("shaders/rasterize.wgsl")),
    ])
}

/// Byte sizes of one pixel in the two output buffers (rgba f32, expected + median depth f32).
const RGBA_BYTES: u64 = 16;
const DEPTH_BYTES: u64 = 8;
const KEY_VALUE_BYTES: u64 = 8;
/// Cameras' outputs read back per submission at most (bytes), so huge batches are split.
const STAGING_BUDGET: u64 = 256 << 20;

pub(crate) struct Pipelines {
    project: wgpu::ComputePipeline,
    count_tiles: wgpu::ComputePipeline,
    emit: wgpu::ComputePipeline,
    ranges: wgpu::ComputePipeline,
    raster: wgpu::ComputePipeline,
    project_layout: wgpu::BindGroupLayout,
    count_layout: wgpu::BindGroupLayout,
    emit_layout: wgpu::BindGroupLayout,
    ranges_layout: wgpu::BindGroupLayout,
    raster_layout: wgpu::BindGroupLayout,
    pub(crate) chunk_layout: wgpu::BindGroupLayout,
}

/// Working buffers for one camera at a time, reused across the cameras of a batch and across calls.
pub(crate) struct Work {
    pub(crate) num_splats: u32,
    pub(crate) capacity: u32,
    pub(crate) max_pixels: u32,
    pub(crate) max_tiles: u32,
    pub(crate) max_cameras: u32,
    pub(crate) cameras: wgpu::Buffer,
    pub(crate) projected: wgpu::Buffer,
    pub(crate) depth_keys: wgpu::Buffer,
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
    pub(crate) project_group: wgpu::BindGroup,
    pub(crate) count_group: wgpu::BindGroup,
    pub(crate) emit_group: wgpu::BindGroup,
    pub(crate) ranges_group: wgpu::BindGroup,
    /// Raster bind group and the mesh layer size it was made with.
    pub(crate) raster_group: Option<(wgpu::BindGroup, (u32, u32))>,
}

/// Renders splat scenes (and optional meshes) for batches of cameras.
pub struct SplatRenderer {
    pub(crate) ctx: GpuContext,
    pub(crate) pipelines: Pipelines,
    pub(crate) backward: Option<crate::backward::BackwardPass>,
    /// The single camera of the last render (what a backward pass differentiates).
    pub(crate) last_single: Option<(Camera, u32)>,
    depth_sorter: KeyValueSorter,
    tile_sorter: KeyValueSorter,
    scanner: Scanner,
    mesh: MeshPass,
    pub(crate) work: Option<Work>,
    /// Intersections per splat the last frames needed (the next buffer size guess).
    intersections_per_splat: f32,
    /// Largest splat-parameter binding in bytes (the adapter's limit unless lowered to test chunking).
    chunk_limit: u64,
}

impl SplatRenderer {
    pub fn new(ctx: &GpuContext) -> Self {
        let device = &ctx.device;
        let cs = wgpu::ShaderStages::COMPUTE;
        use Binding::*;
        let project_layout = gpu_util::layout(
            device,
            "project",
            cs,
            &[DynamicUniform, StorageReadWrite, StorageReadWrite],
        );
        let chunk_layout = scene::chunk_layout(device);
        let count_layout = gpu_util::layout(
            device,
            "count_tiles",
            cs,
            &[DynamicUniform, StorageRead, StorageRead, StorageReadWrite],
        );
        let emit_layout = gpu_util::layout(
            device,
            "emit_intersections",
            cs,
            &[
                DynamicUniform,
                StorageRead,
                StorageRead,
                StorageRead,
                StorageRead,
                StorageReadWrite,
                StorageReadWrite,
                StorageReadWrite,
            ],
        );
        let ranges_layout = gpu_util::layout(
            device,
            "tile_ranges",
            cs,
            &[DynamicUniform, StorageRead, StorageRead, StorageReadWrite],
        );
        let raster_layout = gpu_util::layout(
            device,
            "rasterize",
            cs,
            &[
                DynamicUniform,
                StorageRead,
                StorageRead,
                StorageRead,
                StorageReadWrite,
                StorageReadWrite,
                Texture,
                StorageReadWrite,
                StorageRead,
            ],
        );
        let sources = shader_sources();
        let pipelines = Pipelines {
            project: gpu_util::named_pipeline(
                device,
                &sources,
                "project",
                &[&project_layout, &chunk_layout],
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
            scanner: Scanner::new_for_adapter(device, &ctx.queue, &ctx.adapter_info),
            mesh: MeshPass::new(ctx),
            work: None,
            backward: None,
            last_single: None,
            intersections_per_splat: 4.0,
            chunk_limit: ctx.max_binding(),
        }
    }

    pub fn context(&self) -> &GpuContext {
        &self.ctx
    }

    /// Upload a splat scene for rendering. Splat parameters are split into chunks so that no binding exceeds the
    /// adapter's limit; the per-splat working buffers (48 B each) must fit one binding, which bounds a scene at about
    /// 2.8 M splats on lavapipe's 128 MiB.
    pub fn upload(&self, g: &gaussians::Gaussians) -> Result<GpuScene, RenderError> {
        GpuScene::upload(&self.ctx, &self.pipelines.chunk_layout, g, self.chunk_limit)
    }

    /// Split splat parameters into chunks of at most `bytes` per binding (below the adapter's limit), e.g. to test
    /// the chunked path with small scenes.
    pub fn set_chunk_limit(&mut self, bytes: u64) {
        self.chunk_limit = bytes.min(self.ctx.max_binding());
    }

    /// Render every camera; frames come back in camera order.
    pub fn render(
        &mut self,
        scene: &GpuScene,
        cameras: &[Camera],
        settings: &RenderSettings,
        meshes: Option<&MeshScene>,
    ) -> Result<Vec<Frame>, RenderError> {
        let frames = self.render_batches(scene, cameras, settings, meshes, false)?;
        self.last_single = (cameras.len() == 1 && meshes.is_none_or(|m| m.is_empty()))
            .then(|| (cameras[0], scene.len()));
        Ok(frames)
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
        let frames = self.render_batches(scene, cameras, settings, Some(meshes), true)?;
        self.last_single = None;
        let mut it = frames.into_iter();
        let mut out = Vec::with_capacity(cameras.len());
        while let (Some(a), Some(b)) = (it.next(), it.next()) {
            out.push((a, b));
        }
        Ok(out)
    }

    /// Validate the cameras, then render them in groups that fit the read-back budget. With `prior`, each camera
    /// yields two frames (with meshes, then without), adjacent.
    fn render_batches(
        &mut self,
        scene: &GpuScene,
        cameras: &[Camera],
        settings: &RenderSettings,
        meshes: Option<&MeshScene>,
        prior: bool,
    ) -> Result<Vec<Frame>, RenderError> {
        let per_camera = if prior { 2 } else { 1 };
        let max_side = self.ctx.limits.max_texture_dimension_2d.min(1 << 14);
        let max_pixels = self.ctx.max_binding() / RGBA_BYTES;
        for (index, cam) in cameras.iter().enumerate() {
            if cam.width == 0
                || cam.height == 0
                || cam.width > max_side
                || cam.height > max_side
                || cam.width as u64 * cam.height as u64 > max_pixels
            {
                return Err(RenderError::BadCameraSize {
                    index,
                    width: cam.width,
                    height: cam.height,
                    max: max_side,
                });
            }
            cam.validate(index)?;
        }
        let mut frames = Vec::with_capacity(cameras.len());
        let mut start = 0;
        while start < cameras.len() {
            // As many cameras as fit the read-back budget (at least one).
            let mut end = start;
            let mut bytes = 0u64;
            while end < cameras.len() {
                let px = cameras[end].width as u64 * cameras[end].height as u64;
                let b = px * (RGBA_BYTES + DEPTH_BYTES) * per_camera;
                if end > start && bytes + b > STAGING_BUDGET {
                    break;
                }
                bytes += b;
                end += 1;
            }
            frames.extend(self.render_group(
                scene,
                &cameras[start..end],
                settings,
                meshes,
                prior,
            )?);
            start = end;
        }
        Ok(frames)
    }

    fn render_group(
        &mut self,
        scene: &GpuScene,
        cameras: &[Camera],
        settings: &RenderSettings,
        meshes: Option<&MeshScene>,
        prior: bool,
    ) -> Result<Vec<Frame>, RenderError> {
        loop {
            let (frames, worst) = self.try_render_group(scene, cameras, settings, meshes, prior)?;
            let capacity = self.work.as_ref().map_or(0, |w| w.capacity);
            if worst <= capacity as u64 {
                let per_splat = worst as f32 / scene.len().max(1) as f32;
                self.intersections_per_splat = self.intersections_per_splat.max(per_splat * 1.1);
                return Ok(frames);
            }
            let limit = self.ctx.max_binding() / KEY_VALUE_BYTES;
            if worst > limit {
                return Err(RenderError::TooManyIntersections {
                    count: worst,
                    limit,
                });
            }
            tracing::debug!(needed = worst, capacity, "growing the intersection buffers");
            self.intersections_per_splat = (worst as f32 * 1.25) / scene.len().max(1) as f32;
        }
    }

    /// Render once with the current capacity; returns the frames and the largest intersection count any camera
    /// needed (frames are wrong when that exceeds the capacity).
    fn try_render_group(
        &mut self,
        scene: &GpuScene,
        cameras: &[Camera],
        settings: &RenderSettings,
        meshes: Option<&MeshScene>,
        prior: bool,
    ) -> Result<(Vec<Frame>, u64), RenderError> {
        let n = scene.len();
        let max_pixels = cameras
            .iter()
            .map(|c| c.width * c.height)
            .max()
            .unwrap_or(1);
        let max_tiles = cameras
            .iter()
            .map(|c| {
                let (x, y) = tiles(c.width, c.height);
                x * y
            })
            .max()
            .unwrap_or(1);
        let limit = (self.ctx.max_binding() / KEY_VALUE_BYTES) as u32;
        let want =
            ((n as f32 * self.intersections_per_splat) as u64).clamp(1 << 14, limit as u64) as u32;
        let has_mesh = meshes.is_some_and(|m| !m.is_empty());
        // With a prior, a second uniform per camera (after the first `cameras.len()`) rasterises without meshes.
        let prior = prior && has_mesh;
        let uniform_count = cameras.len() * if prior { 2 } else { 1 };
        self.ensure_work(n, want, max_pixels, max_tiles, uniform_count as u32);
        let (mesh_w, mesh_h) = if has_mesh {
            (
                cameras.iter().map(|c| c.width).max().unwrap_or(1),
                cameras.iter().map(|c| c.height).max().unwrap_or(1),
            )
        } else {
            (1, 1)
        };
        self.mesh.ensure_target(&self.ctx, mesh_w, mesh_h);
        let work = self.work.as_mut().expect("work buffers");
        let capacity = work.capacity;

        // Uniforms for every camera at 256-byte strides.
        let mut uniforms = vec![0u8; CAMERA_STRIDE as usize * uniform_count];
        for k in 0..uniform_count {
            let cam = &cameras[k % cameras.len()];
            let u = CameraUniform::new(cam, settings, n, has_mesh && k < cameras.len(), capacity);
            let at = k * CAMERA_STRIDE as usize;
            uniforms[at..at + size_of::<CameraUniform>()].copy_from_slice(bytemuck::bytes_of(&u));
        }
        self.ctx.queue.write_buffer(&work.cameras, 0, &uniforms);
        if work
            .raster_group
            .as_ref()
            .is_none_or(|(_, size)| *size != (mesh_w, mesh_h))
        {
            let g = gpu_util::bind_group(
                &self.ctx.device,
                "rasterize",
                &self.pipelines.raster_layout,
                &[
                    Resource::BufferHead(&work.cameras, size_of::<CameraUniform>() as u64),
                    Resource::Buffer(&work.projected),
                    Resource::Buffer(&work.intersections_sorted),
                    Resource::Buffer(&work.ranges),
                    Resource::Buffer(&work.out_rgba),
                    Resource::Buffer(&work.out_depth),
                    Resource::Texture(self.mesh.layer_view()),
                    Resource::Buffer(&work.out_last),
                    Resource::Buffer(&work.isect_splat),
                ],
            );
            work.raster_group = Some((g, (mesh_w, mesh_h)));
        }

        // Output frames in order: per camera its frame (and, with a prior, the prior right after it).
        let outputs: Vec<&Camera> = cameras
            .iter()
            .flat_map(|c| std::iter::repeat_n(c, if prior { 2 } else { 1 }))
            .collect();
        let pixel_offsets: Vec<u64> = outputs
            .iter()
            .scan(0u64, |acc, c| {
                let at = *acc;
                *acc += c.width as u64 * c.height as u64;
                Some(at)
            })
            .collect();
        let total_pixels: u64 = outputs
            .iter()
            .map(|c| c.width as u64 * c.height as u64)
            .sum();
        let staging_bytes = total_pixels * (RGBA_BYTES + DEPTH_BYTES) + 4 * cameras.len() as u64;
        let staging = self.ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("frames read-back"),
            size: staging_bytes.next_multiple_of(16),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let depth_base = total_pixels * RGBA_BYTES;
        let totals_base = total_pixels * (RGBA_BYTES + DEPTH_BYTES);
        let tile_bits = (32 - (max_tiles.max(2) - 1).leading_zeros()).max(1);

        let mut encoder = self.ctx.device.create_command_encoder(&Default::default());
        for (i, cam) in cameras.iter().enumerate() {
            let offset = [(i as u64 * CAMERA_STRIDE) as u32];
            let pixels = cam.width as u64 * cam.height as u64;
            let (tx, ty) = tiles(cam.width, cam.height);
            encoder.clear_buffer(&work.totals, 0, None);
            encoder.clear_buffer(&work.ranges, 0, None);
            if has_mesh && let Some(m) = meshes {
                self.mesh
                    .record(&mut encoder, &work.cameras, offset[0], cam, m);
            }
            {
                let mut pass = encoder.begin_compute_pass(&Default::default());
                pass.set_pipeline(&self.pipelines.project);
                pass.set_bind_group(0, &work.project_group, &offset);
                for chunk in scene.chunks() {
                    pass.set_bind_group(1, &chunk.bind_group, &[]);
                    let (gx, gy) = gpu_util::groups_1d(chunk.count);
                    pass.dispatch_workgroups(gx, gy, 1);
                }
            }
            self.depth_sorter
                .record_sort(&mut encoder, &work.depth_keys, &work.depth_sorted, n)
                .map_err(|e| RenderError::Gpu(format!("depth sort: {e}")))?;
            let (gx, gy) = gpu_util::groups_1d(n);
            {
                let mut pass = encoder.begin_compute_pass(&Default::default());
                pass.set_pipeline(&self.pipelines.count_tiles);
                pass.set_bind_group(0, &work.count_group, &offset);
                pass.dispatch_workgroups(gx, gy, 1);
            }
            self.scanner
                .record_exclusive_scan(&mut encoder, &work.tile_counts, &work.tile_offsets, n)
                .map_err(|e| RenderError::Gpu(format!("prefix sum: {e}")))?;
            {
                let mut pass = encoder.begin_compute_pass(&Default::default());
                pass.set_pipeline(&self.pipelines.emit);
                pass.set_bind_group(0, &work.emit_group, &offset);
                pass.dispatch_workgroups(gx, gy, 1);
            }
            encoder.copy_buffer_to_buffer(&work.totals, 0, &staging, totals_base + 4 * i as u64, 4);
            self.tile_sorter
                .record_sort_counted_with_key_bits(
                    &mut encoder,
                    &work.intersections,
                    &work.intersections_sorted,
                    &work.totals,
                    capacity,
                    tile_bits,
                )
                .map_err(|e| RenderError::Gpu(format!("tile sort: {e}")))?;
            {
                let mut pass = encoder.begin_compute_pass(&Default::default());
                pass.set_pipeline(&self.pipelines.ranges);
                pass.set_bind_group(0, &work.ranges_group, &offset);
                pass.dispatch_workgroups_indirect(&work.totals, 4);
            }
            let passes = if prior { 2 } else { 1 };
            for p in 0..passes {
                // Pass 1 (prior): the uniform without meshes, over the same sorted intersections.
                let uniform = [(((i + p * cameras.len()) as u64) * CAMERA_STRIDE) as u32];
                let out = pixel_offsets[i * passes + p];
                {
                    let mut pass = encoder.begin_compute_pass(&Default::default());
                    pass.set_pipeline(&self.pipelines.raster);
                    let (g, _) = work.raster_group.as_ref().expect("raster bind group");
                    pass.set_bind_group(0, g, &uniform);
                    pass.dispatch_workgroups(tx, ty, 1);
                }
                encoder.copy_buffer_to_buffer(
                    &work.out_rgba,
                    0,
                    &staging,
                    out * RGBA_BYTES,
                    pixels * RGBA_BYTES,
                );
                encoder.copy_buffer_to_buffer(
                    &work.out_depth,
                    0,
                    &staging,
                    depth_base + out * DEPTH_BYTES,
                    pixels * DEPTH_BYTES,
                );
            }
        }
        self.ctx.queue.submit([encoder.finish()]);
        let bytes = gpu_util::read_back(&self.ctx, &staging, staging_bytes)?;

        let totals: &[u32] = bytemuck::cast_slice(&bytes[totals_base as usize..]);
        let worst = totals[..cameras.len()].iter().copied().max().unwrap_or(0) as u64;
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
        Ok((frames, worst))
    }

    /// Make sure the working buffers hold `num_splats` splats, `capacity` intersections, `max_pixels` pixels and
    /// `max_tiles` tiles per camera, and `max_cameras` camera uniforms; (re)create what is too small.
    fn ensure_work(
        &mut self,
        num_splats: u32,
        capacity: u32,
        max_pixels: u32,
        max_tiles: u32,
        max_cameras: u32,
    ) {
        if let Some(w) = &self.work
            && w.num_splats == num_splats
            && w.capacity >= capacity
            && w.max_pixels >= max_pixels
            && w.max_tiles >= max_tiles
            && w.max_cameras >= max_cameras
        {
            return;
        }
        let old = self.work.take();
        let keep = |f: fn(&Work) -> u32, want: u32| old.as_ref().map_or(want, |w| f(w).max(want));
        let capacity = if old.as_ref().is_some_and(|w| w.capacity < capacity) {
            capacity
        } else {
            keep(|w| w.capacity, capacity)
        };
        let max_pixels = keep(|w| w.max_pixels, max_pixels);
        let max_tiles = keep(|w| w.max_tiles, max_tiles);
        let max_cameras = keep(|w| w.max_cameras, max_cameras);
        let d = &self.ctx.device;
        let none = wgpu::BufferUsages::empty();
        let n = num_splats as u64;
        let cameras = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("camera uniforms"),
            size: CAMERA_STRIDE * max_cameras as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let projected =
            gpu_util::storage(d, "projected", n * size_of::<ProjectedGpu>() as u64, none);
        let depth_keys = gpu_util::storage(d, "depth keys", n * KEY_VALUE_BYTES, none);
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
        let isect_splat = gpu_util::storage(d, "intersection splats", capacity as u64 * 4, none);
        let out_last = gpu_util::storage(d, "out last", max_pixels as u64 * 4, none);
        let totals = gpu_util::storage(d, "totals", 16, wgpu::BufferUsages::INDIRECT);
        let ranges = gpu_util::storage(d, "tile ranges", max_tiles as u64 * 8, none);
        let out_rgba = gpu_util::storage(d, "out rgba", max_pixels as u64 * RGBA_BYTES, none);
        let out_depth = gpu_util::storage(d, "out depth", max_pixels as u64 * DEPTH_BYTES, none);
        let cam = || Resource::BufferHead(&cameras, size_of::<CameraUniform>() as u64);
        let p = &self.pipelines;
        let project_group = gpu_util::bind_group(
            d,
            "project",
            &p.project_layout,
            &[
                cam(),
                Resource::Buffer(&projected),
                Resource::Buffer(&depth_keys),
            ],
        );
        let count_group = gpu_util::bind_group(
            d,
            "count_tiles",
            &p.count_layout,
            &[
                cam(),
                Resource::Buffer(&projected),
                Resource::Buffer(&depth_sorted),
                Resource::Buffer(&tile_counts),
            ],
        );
        let emit_group = gpu_util::bind_group(
            d,
            "emit_intersections",
            &p.emit_layout,
            &[
                cam(),
                Resource::Buffer(&projected),
                Resource::Buffer(&depth_sorted),
                Resource::Buffer(&tile_counts),
                Resource::Buffer(&tile_offsets),
                Resource::Buffer(&intersections),
                Resource::Buffer(&totals),
                Resource::Buffer(&isect_splat),
            ],
        );
        let ranges_group = gpu_util::bind_group(
            d,
            "tile_ranges",
            &p.ranges_layout,
            &[
                cam(),
                Resource::Buffer(&intersections_sorted),
                Resource::Buffer(&totals),
                Resource::Buffer(&ranges),
            ],
        );
        // Lavapipe reports reads of never-written memory: start every buffer cleared.
        let mut encoder = d.create_command_encoder(&Default::default());
        for b in [
            &projected,
            &depth_keys,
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
            num_splats,
            capacity,
            max_pixels,
            max_tiles,
            max_cameras,
            cameras,
            projected,
            depth_keys,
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
            count_group,
            emit_group,
            ranges_group,
            raster_group: None,
        });
    }
}
