//! A splat scene on the GPU: raw parameters in chunks, each chunk's arrays within one storage binding.

use gaussians::Gaussians;
use wgpu::util::DeviceExt;

use crate::context::GpuContext;
use crate::error::RenderError;
use crate::gpu_types::{ChunkUniform, ProjectedGpu};
use crate::gpu_util::{self, Binding, Resource};

pub(crate) struct Chunk {
    pub count: u32,
    pub bind_group: wgpu::BindGroup,
}

/// Uploaded splats (made by [`super::SplatRenderer::upload`]).
pub struct GpuScene {
    chunks: Vec<Chunk>,
    len: u32,
    sh_degree: u32,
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
            let storage = wgpu::BufferUsages::STORAGE;
            let info_buf = init(
                "chunk info",
                bytemuck::bytes_of(&info),
                wgpu::BufferUsages::UNIFORM,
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
                count: info.count,
                bind_group,
            });
            offset = end;
        }
        Ok(Self {
            chunks,
            len: g.len() as u32,
            sh_degree: g.sh_degree,
        })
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
