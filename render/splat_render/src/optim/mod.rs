//! The GPU-resident training step: Adam (with MCMC's regularisers, the densification statistics and MCMC's
//! position noise) applied in place to a [`GpuScene`]'s parameter buffers from the [`GpuGrads`] of
//! [`SplatBackward::backward_on_gpu`], the moments staying in GPU buffers between steps. One dispatch per
//! parameter chunk, no float atomics (the reruns are bit-identical). Densification reads the scene and this state
//! back ([`GpuScene::download`], [`OptimState::download`]) on the steps it changes the splat set, and uploads the
//! result.
//!
//! [`crate::reference_optim`] holds the same formulas on the CPU; `tests/gpu_optim.rs` compares them.

use crate::backward::{GpuGrads, SplatBackward};
use crate::context::GpuContext;
use crate::error::RenderError;
use crate::forward::{GpuScene, SplatRenderer};
use crate::gpu_types::OptimStepUniform;
use crate::gpu_util::{self, Binding, Resource};
use crate::reference_optim::{AdamConsts, Regularisers};

pub fn shader_sources() -> Vec<(&'static str, String)> {
    const COMMON: &str = include_str!("shaders/common.wgsl");
    let step = format!("{COMMON}\n{}", include_str!("shaders/adam_step.wgsl"));
    let sh = format!("{COMMON}\n{}", include_str!("shaders/adam_sh.wgsl"));
    gpu_util::with_common(&[("adam_step", &step), ("adam_sh", &sh)])
}

/// Learning rates of the parameter groups for one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LearningRates {
    pub position: f32,
    pub opacity: f32,
    pub scale: f32,
    pub rotation: f32,
    pub sh0: f32,
    pub sh_rest: f32,
}

/// Everything one optimiser step needs besides the gradients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OptimStep {
    pub lr: LearningRates,
    pub adam: AdamConsts,
    pub regularisers: Regularisers,
    /// Add this step's |dL/d mean2d| to the densification statistics.
    pub accumulate_stats: bool,
    /// MCMC's noise scale (position LR × noise_lr); 0 for none.
    pub noise_scale: f32,
}

/// Adam moments of a scene in the GPU layout, one row per splat.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AdamMoments {
    /// m and v of (mean xyz, opacity logit), of (log-scale xyz, 0) and of the quaternion (w, x, y, z).
    pub splat: Vec<[[f32; 4]; 6]>,
    /// (m, v) per SH value, `[splat][coefficient][rgb]` at the scene's stored degree.
    pub sh: Vec<[f32; 2]>,
}

impl AdamMoments {
    pub fn zeros(splats: usize, coeffs: usize) -> Self {
        Self {
            splat: vec![[[0.0; 4]; 6]; splats],
            sh: vec![[0.0; 2]; splats * coeffs * 3],
        }
    }
}

/// The optimiser pipeline, made once per renderer and backward pass (their layouts).
pub struct Optimizer {
    ctx: GpuContext,
    /// One thread per splat (`adam_step.wgsl`) and one per SH value (`adam_sh.wgsl`).
    pipeline: wgpu::ComputePipeline,
    sh_pipeline: wgpu::ComputePipeline,
    step_layout: wgpu::BindGroupLayout,
    chunk_layout: wgpu::BindGroupLayout,
}

/// One chunk's moment buffers and the bind group of its parameters and moments.
struct ChunkState {
    count: u32,
    moments: wgpu::Buffer,
    sh_moments: wgpu::Buffer,
    group: wgpu::BindGroup,
}

/// The optimiser's state for one [`GpuScene`]: Adam moments (chunked like the scene), densification statistics
/// (sum of |dL/d mean2d| and the count of steps it was positive, per splat) and the step's buffers.
pub struct OptimState {
    len: u32,
    coeffs: u32,
    chunks: Vec<ChunkState>,
    stats: wgpu::Buffer,
    noise: wgpu::Buffer,
    bad: wgpu::Buffer,
    uniform: wgpu::Buffer,
}

impl Optimizer {
    pub fn new(renderer: &SplatRenderer, backward: &SplatBackward) -> Self {
        let ctx = renderer.context().clone();
        let d = &ctx.device;
        use Binding::*;
        let cs = wgpu::ShaderStages::COMPUTE;
        let step_layout = gpu_util::layout(
            d,
            "optimiser step",
            cs,
            &[
                Uniform,
                StorageRead,
                StorageRead,
                StorageRead,
                StorageReadWrite,
                StorageRead,
                StorageReadWrite,
            ],
        );
        let chunk_layout = gpu_util::layout(
            d,
            "optimiser chunk",
            cs,
            &[
                Uniform,
                StorageReadWrite,
                StorageReadWrite,
                StorageReadWrite,
                StorageReadWrite,
                StorageReadWrite,
                StorageReadWrite,
            ],
        );
        let sources = shader_sources();
        let layouts = [&step_layout, &chunk_layout, backward.sh_grad_layout()];
        let pipeline = gpu_util::named_pipeline(d, &sources, "adam_step", &layouts);
        let sh_pipeline = gpu_util::named_pipeline(d, &sources, "adam_sh", &layouts);
        Self {
            ctx,
            pipeline,
            sh_pipeline,
            step_layout,
            chunk_layout,
        }
    }

    /// State for `scene` from `moments` and `stats` (`(sum, count)` per splat), both in scene order.
    pub fn state(
        &self,
        scene: &GpuScene,
        moments: &AdamMoments,
        stats: &[[f32; 2]],
    ) -> Result<OptimState, RenderError> {
        let n = scene.len() as usize;
        let coeffs = scene.coeffs() as usize;
        if moments.splat.len() != n || moments.sh.len() != n * coeffs * 3 || stats.len() != n {
            return Err(RenderError::Gpu(format!(
                "optimiser state for {} splats ({} SH moments, {} statistics) does not fit a scene of {n} splats at {coeffs} coefficients",
                moments.splat.len(),
                moments.sh.len(),
                stats.len()
            )));
        }
        let d = &self.ctx.device;
        let q = &self.ctx.queue;
        let none = wgpu::BufferUsages::empty();
        let chunks = scene
            .chunks()
            .iter()
            .map(|c| {
                let range = c.offset as usize..(c.offset + c.count) as usize;
                let sh_range = range.start * coeffs * 3..range.end * coeffs * 3;
                let m = gpu_util::storage(d, "adam moments", c.count as u64 * 96, none);
                q.write_buffer(&m, 0, bytemuck::cast_slice(&moments.splat[range]));
                let sh = gpu_util::storage(d, "adam sh moments", (sh_range.len() * 8) as u64, none);
                q.write_buffer(&sh, 0, bytemuck::cast_slice(&moments.sh[sh_range]));
                let group = gpu_util::bind_group(
                    d,
                    "optimiser chunk",
                    &self.chunk_layout,
                    &[
                        Resource::Buffer(&c.info),
                        Resource::Buffer(&c.means),
                        Resource::Buffer(&c.log_scales),
                        Resource::Buffer(&c.rotations),
                        Resource::Buffer(&c.sh),
                        Resource::Buffer(&m),
                        Resource::Buffer(&sh),
                    ],
                );
                ChunkState {
                    count: c.count,
                    moments: m,
                    sh_moments: sh,
                    group,
                }
            })
            .collect();
        let stats_buf = gpu_util::storage(d, "densification statistics", n as u64 * 8, none);
        q.write_buffer(&stats_buf, 0, bytemuck::cast_slice(stats));
        let uniform = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("optimiser step"),
            size: size_of::<OptimStepUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Ok(OptimState {
            len: n as u32,
            coeffs: coeffs as u32,
            chunks,
            stats: stats_buf,
            noise: gpu_util::storage(d, "position noise", n as u64 * 16, none),
            bad: gpu_util::storage(d, "first non-finite", 4, none),
            uniform,
        })
    }

    /// One step on `scene` in place with `grads` (from `scene`'s last backward pass); `noise`: per splat a
    /// standard normal draw (xyz) when `step.noise_scale > 0`. Returns the first splat left with a non-finite
    /// parameter and its group name, if any.
    pub fn step(
        &self,
        scene: &GpuScene,
        state: &OptimState,
        grads: &GpuGrads,
        step: &OptimStep,
        noise: Option<&[[f32; 4]]>,
    ) -> Result<Option<(usize, &'static str)>, RenderError> {
        let n = scene.len();
        if state.len != n || grads.len != n || state.coeffs != scene.coeffs() {
            return Err(RenderError::Gpu(format!(
                "optimiser step: state for {} splats, gradients for {}, scene of {n}",
                state.len, grads.len
            )));
        }
        let q = &self.ctx.queue;
        if step.noise_scale > 0.0 {
            match noise {
                Some(eps) if eps.len() == n as usize => {
                    q.write_buffer(&state.noise, 0, bytemuck::cast_slice(eps))
                }
                _ => {
                    return Err(RenderError::Gpu(format!(
                        "optimiser step: position noise needs one draw per splat ({n})"
                    )));
                }
            }
        }
        let u = step_uniform(step, n, scene.active_degree());
        q.write_buffer(&state.uniform, 0, bytemuck::bytes_of(&u));
        q.write_buffer(&state.bad, 0, &u32::MAX.to_le_bytes());
        let group = gpu_util::bind_group(
            &self.ctx.device,
            "optimiser step",
            &self.step_layout,
            &[
                Resource::Buffer(&state.uniform),
                Resource::Buffer(&grads.means_opacity),
                Resource::Buffer(&grads.log_scales_grad2d),
                Resource::Buffer(&grads.rotations),
                Resource::Buffer(&state.stats),
                Resource::Buffer(&state.noise),
                Resource::Buffer(&state.bad),
            ],
        );
        let mut encoder = self.ctx.device.create_command_encoder(&Default::default());
        {
            let mut p = encoder.begin_compute_pass(&Default::default());
            p.set_bind_group(0, &group, &[]);
            for ((chunk, cs), (_, sh_group, _)) in
                scene.chunks().iter().zip(&state.chunks).zip(&grads.sh)
            {
                p.set_bind_group(1, &cs.group, &[]);
                p.set_bind_group(2, sh_group, &[]);
                p.set_pipeline(&self.pipeline);
                let (gx, gy) = gpu_util::groups_1d(chunk.count);
                p.dispatch_workgroups(gx, gy, 1);
                p.set_pipeline(&self.sh_pipeline);
                // `adam_sh.wgsl` takes the active values, PER_THREAD = 32 per invocation.
                let (gx, gy) = gpu_util::groups_1d((chunk.count * u.sh_active).div_ceil(32));
                p.dispatch_workgroups(gx, gy, 1);
            }
        }
        q.submit([encoder.finish()]);
        let bad = gpu_util::copy_and_read(&self.ctx, &state.bad, 4)?;
        let bad = u32::from_le_bytes(bad[..4].try_into().expect("4 bytes"));
        Ok((bad != u32::MAX).then(|| {
            let group = ["means", "log_scales", "rotations", "opacities", "sh"];
            ((bad / 8) as usize, group[(bad % 8) as usize % 5])
        }))
    }
}

/// The uniform of one step (its layout lives in `gpu_types`, which does not depend on this module);
/// `active_degree`: the scene's ([`GpuScene::active_degree`]).
fn step_uniform(s: &OptimStep, splats: u32, active_degree: u32) -> OptimStepUniform {
    OptimStepUniform {
        lr_position: s.lr.position,
        lr_opacity: s.lr.opacity,
        lr_scale: s.lr.scale,
        lr_rotation: s.lr.rotation,
        lr_sh0: s.lr.sh0,
        lr_sh_rest: s.lr.sh_rest,
        beta1: s.adam.beta1,
        beta2: s.adam.beta2,
        epsilon: s.adam.epsilon,
        bias1: s.adam.bias1,
        bias2: s.adam.bias2,
        opacity_reg: s.regularisers.opacity,
        scale_reg: s.regularisers.scale,
        count: splats.max(1) as f32,
        noise_scale: s.noise_scale,
        accumulate: s.accumulate_stats as u32,
        sh_active: 3 * (active_degree + 1).pow(2),
        pad0: 0,
        pad1: 0,
        pad2: 0,
    }
}

impl OptimState {
    /// The moments and statistics back on the CPU, in scene order.
    pub fn download(&self, ctx: &GpuContext) -> Result<(AdamMoments, Vec<[f32; 2]>), RenderError> {
        let mut m = AdamMoments::default();
        let k = self.coeffs as u64 * 3;
        for c in &self.chunks {
            let n = c.count as u64;
            let splat = gpu_util::copy_and_read(ctx, &c.moments, n * 96)?;
            let sh = gpu_util::copy_and_read(ctx, &c.sh_moments, n * k * 8)?;
            m.splat
                .extend(bytemuck::pod_collect_to_vec::<u8, [[f32; 4]; 6]>(&splat));
            m.sh.extend(bytemuck::pod_collect_to_vec::<u8, [f32; 2]>(&sh));
        }
        let stats = gpu_util::copy_and_read(ctx, &self.stats, self.len as u64 * 8)?;
        Ok((m, bytemuck::pod_collect_to_vec(&stats)))
    }
}
