//! The batch's passes (`project` to `rasterize`, in the module's order): a batch of cameras sized to the budgets,
//! its work buffers grown to fit, its dispatches encoded and read back.

use super::*;

impl SplatRenderer {
    /// Validate the cameras, then render them in batches that fit the read-back budget and the per-binding limit.
    /// With `prior`, each camera yields two frames (with meshes, then without), adjacent.
    pub(super) fn render_batches(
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
    pub(super) fn batch_end(
        &self,
        scene: &GpuScene,
        cameras: &[Camera],
        start: usize,
        prior: bool,
    ) -> usize {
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
