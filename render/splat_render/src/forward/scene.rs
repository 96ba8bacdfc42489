//! A splat scene on the GPU: raw parameters in chunks, each chunk's arrays within one storage binding.

use std::sync::atomic::Ordering::Relaxed;

use gaussians::Gaussians;
use wgpu::util::DeviceExt;

use crate::context::GpuContext;
use crate::error::RenderError;
use crate::gpu_types::{ChunkUniform, ProjectedGpu};
use crate::gpu_util::{self, Binding, Resource};

pub(crate) struct Chunk {
    pub offset: u32,
    pub count: u32,
    pub bind_group: wgpu::BindGroup,
    /// The chunk's uniform ([`ChunkUniform`]) and parameter arrays: `means` (xyz, opacity logit), `log_scales`
    /// (xyz, 0), `rotations` (w, x, y, z), `sh` (`[splat][coefficient][rgb]` at the stored degree). Storage and
    /// copy buffers, so that the GPU-resident training step (the `optim` module) updates them in place.
    pub info: wgpu::Buffer,
    pub means: wgpu::Buffer,
    pub log_scales: wgpu::Buffer,
    pub rotations: wgpu::Buffer,
    pub sh: wgpu::Buffer,
}

/// Uploaded splats (made by [`super::SplatRenderer::upload`]). SH are stored at the uploaded degree and evaluated
/// at the active degree ([`GpuScene::set_active_degree`]; the stored degree until set), so a training run keeps
/// every band on the GPU while its degree schedule is below the top.
pub struct GpuScene {
    chunks: Vec<Chunk>,
    len: u32,
    sh_degree: u32,
    active_degree: std::sync::atomic::AtomicU32,
}

pub(super) fn chunk_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    use Binding::*;
    gpu_util::layout(
        device,
        "splat chunk",
        wgpu::ShaderStages::COMPUTE,
        &[Uniform, StorageRead, StorageRead, StorageRead, StorageRead],
    )
}

impl GpuScene {
    /// Upload `g`. Means, log scales, quaternions (16 B each) and SH (12·(degree+1)² B) are split into chunks so
    /// that no binding exceeds the adapter's limit; the per-splat working buffers (48 B projected) must fit one
    /// binding, which bounds a scene at about 2.8 M splats on lavapipe's 128 MiB.
    pub(super) fn upload(
        ctx: &GpuContext,
        layout: &wgpu::BindGroupLayout,
        g: &Gaussians,
        chunk_limit: u64,
    ) -> Result<Self, RenderError> {
        if g.is_empty() {
            return Err(RenderError::EmptyScene);
        }
        let limit = ctx.max_binding();
        let projected_bytes = g.len() as u64 * size_of::<ProjectedGpu>() as u64;
        if projected_bytes > limit || g.len() > u32::MAX as usize / 2 {
            return Err(RenderError::TooManySplats {
                count: g.len(),
                bytes: projected_bytes,
                limit,
            });
        }
        let coeffs = g.coeffs_per_splat();
        let per_splat = (16u64).max(12 * coeffs as u64);
        let chunk_len = ((chunk_limit.min(limit) / per_splat) as usize / 256 * 256).max(256);
        let mut chunks = Vec::new();
        let mut offset = 0usize;
        while offset < g.len() {
            let end = (offset + chunk_len).min(g.len());
            let range = offset..end;
            let means: Vec<[f32; 4]> = range
                .clone()
                .map(|i| {
                    let m = g.means[i];
                    [m.x, m.y, m.z, g.opacity_logits[i]]
                })
                .collect();
            let scales: Vec<[f32; 4]> = range
                .clone()
                .map(|i| g.log_scales[i].extend(0.0).to_array())
                .collect();
            let quats: Vec<[f32; 4]> = range
                .clone()
                .map(|i| {
                    let q = g.rotations[i];
                    [q.w, q.x, q.y, q.z]
                })
                .collect();
            let sh: &[[f32; 3]] = &g.sh[offset * coeffs..end * coeffs];
            let info = ChunkUniform {
                offset: offset as u32,
                count: (end - offset) as u32,
                sh_degree: g.sh_degree,
                coeffs: coeffs as u32,
            };
            let d = &ctx.device;
            let init = |label: &str, contents: &[u8], usage: wgpu::BufferUsages| {
                d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some(label),
                    contents,
                    usage,
                })
            };
            let storage = wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_SRC
                | wgpu::BufferUsages::COPY_DST;
            let info_buf = init(
                "chunk info",
                bytemuck::bytes_of(&info),
                wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            );
            let means_buf = init("means", bytemuck::cast_slice(&means), storage);
            let scales_buf = init("log scales", bytemuck::cast_slice(&scales), storage);
            let quats_buf = init("rotations", bytemuck::cast_slice(&quats), storage);
            let sh_buf = init("sh", bytemuck::cast_slice(sh), storage);
            let bind_group = gpu_util::bind_group(
                d,
                "splat chunk",
                layout,
                &[
                    Resource::Buffer(&info_buf),
                    Resource::Buffer(&means_buf),
                    Resource::Buffer(&scales_buf),
                    Resource::Buffer(&quats_buf),
                    Resource::Buffer(&sh_buf),
                ],
            );
            chunks.push(Chunk {
                offset: info.offset,
                count: info.count,
                bind_group,
                info: info_buf,
                means: means_buf,
                log_scales: scales_buf,
                rotations: quats_buf,
                sh: sh_buf,
            });
            offset = end;
        }
        Ok(Self {
            chunks,
            len: g.len() as u32,
            sh_degree: g.sh_degree,
            active_degree: std::sync::atomic::AtomicU32::new(g.sh_degree),
        })
    }

    /// Evaluate SH up to `degree` (at most the stored degree) in the renders and gradients that follow; the
    /// stored coefficients above it are kept, ignored, and get zero gradient.
    pub fn set_active_degree(&self, ctx: &GpuContext, degree: u32) -> Result<(), RenderError> {
        if degree > self.sh_degree {
            return Err(RenderError::Gpu(format!(
                "active SH degree {degree} above the scene's stored degree {}",
                self.sh_degree
            )));
        }
        if degree != self.active_degree() {
            for c in &self.chunks {
                let info = ChunkUniform {
                    offset: c.offset,
                    count: c.count,
                    sh_degree: degree,
                    coeffs: (self.sh_degree + 1).pow(2),
                };
                ctx.queue
                    .write_buffer(&c.info, 0, bytemuck::bytes_of(&info));
            }
            self.active_degree.store(degree, Relaxed);
        }
        Ok(())
    }

    /// The degree renders evaluate.
    pub fn active_degree(&self) -> u32 {
        self.active_degree.load(Relaxed)
    }

    /// SH coefficients stored per splat and colour channel, `(stored degree + 1)²`.
    pub fn coeffs(&self) -> u32 {
        (self.sh_degree + 1).pow(2)
    }

    /// Read the parameters back (after GPU updates): the splats at the stored degree.
    pub fn download(&self, ctx: &GpuContext) -> Result<Gaussians, RenderError> {
        let k = self.coeffs() as usize;
        let mut g = Gaussians::with_degree(self.sh_degree);
        for c in &self.chunks {
            let n = c.count as u64;
            let means: Vec<[f32; 4]> =
                bytemuck::pod_collect_to_vec(&gpu_util::copy_and_read(ctx, &c.means, n * 16)?);
            let scales: Vec<[f32; 4]> =
                bytemuck::pod_collect_to_vec(&gpu_util::copy_and_read(ctx, &c.log_scales, n * 16)?);
            let quats: Vec<[f32; 4]> =
                bytemuck::pod_collect_to_vec(&gpu_util::copy_and_read(ctx, &c.rotations, n * 16)?);
            let sh: Vec<[f32; 3]> = bytemuck::pod_collect_to_vec(&gpu_util::copy_and_read(
                ctx,
                &c.sh,
                n * k as u64 * 12,
            )?);
            for i in 0..c.count as usize {
                let [x, y, z, o] = means[i];
                let [w, qx, qy, qz] = quats[i];
                g.push(
                    glam::Vec3::new(x, y, z),
                    glam::Vec4::from(scales[i]).truncate(),
                    glam::Quat::from_xyzw(qx, qy, qz, w),
                    o,
                    &sh[i * k..(i + 1) * k],
                );
            }
        }
        Ok(g)
    }

    pub fn len(&self) -> u32 {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn sh_degree(&self) -> u32 {
        self.sh_degree
    }

    /// Number of parameter chunks (more than one only for scenes over one binding).
    pub fn num_chunks(&self) -> usize {
        self.chunks.len()
    }

    pub(crate) fn chunks(&self) -> &[Chunk] {
        &self.chunks
    }
}
