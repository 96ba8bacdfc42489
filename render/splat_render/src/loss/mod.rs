//! The photometric training loss `(1 − λ) L1 + λ (1 − SSIM)` on the GPU, on the render a
//! [`RenderOutput`] holds: its value and `dL/d rendered rgb` as an [`ImageGradient`] that
//! [`crate::SplatBackward::backward`] takes without the image leaving the GPU. Same definition as the CPU reference
//! [`crate::reference_loss`] (11-tap Gaussian window, σ 1.5, zero padding, per channel; tested against it in
//! `tests/gpu_loss.rs`): four separable window passes (`shaders/`) and a fixed-order sum, so reruns are bit-identical.

use glam::Vec3;

use crate::error::RenderError;
use crate::forward::{RenderOutput, SplatRenderer};
use crate::gpu_util::{self, Binding, Resource};
pub use crate::reference_loss::LossValue;
use crate::reference_loss::{C1, C2, WINDOW, gaussian_window};

/// Rust mirror of `LossParams` in the loss shaders (16 bytes).
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub struct LossParams {
    pub width: u32,
    pub height: u32,
    pub lambda: f32,
    pub pad: u32,
}

/// The declarations every loss shader starts with: `LossParams` and the SSIM window from [`crate::reference_loss`].
pub fn wgsl_prelude() -> String {
    let taps: Vec<String> = gaussian_window().iter().map(|w| format!("{w:?}")).collect();
    format!(
        "// Generated from render/splat_render/src/loss/mod.rs: do not edit here.\n\
         struct LossParams {{\n    width: u32,\n    height: u32,\n    lambda: f32,\n    pad: u32,\n}}\n\
         const SSIM_TAPS: i32 = {WINDOW};\n\
         const SSIM_RADIUS: i32 = {};\n\
         const SSIM_WINDOW = array<f32, {WINDOW}>({});\n\
         const SSIM_C1: f32 = {C1:?};\n\
         const SSIM_C2: f32 = {C2:?};\n",
        WINDOW / 2,
        taps.join(", ")
    )
}

/// `(name, prelude + body)` for each loss shader.
pub fn shader_sources() -> Vec<(&'static str, String)> {
    [
        (
            "ssim_moments_h",
            include_str!("shaders/ssim_moments_h.wgsl"),
        ),
        ("ssim_terms_v", include_str!("shaders/ssim_terms_v.wgsl")),
        (
            "ssim_partials_h",
            include_str!("shaders/ssim_partials_h.wgsl"),
        ),
        ("loss_grad_v", include_str!("shaders/loss_grad_v.wgsl")),
        ("loss_sum", include_str!("shaders/loss_sum.wgsl")),
    ]
    .into_iter()
    .map(|(name, body)| (name, format!("{}\n{body}", wgsl_prelude())))
    .collect()
}

/// `dL/d rendered rgb` of one camera's render, on the GPU (one vec4 per pixel, rgb in xyz, row-major).
pub struct ImageGradient {
    pub(crate) buffer: wgpu::Buffer,
    pub(crate) width: u32,
    pub(crate) height: u32,
}

impl ImageGradient {
    /// Upload a gradient computed on the CPU (`width * height` values, row-major).
    pub fn from_pixels(
        renderer: &SplatRenderer,
        width: u32,
        height: u32,
        dl: &[Vec3],
    ) -> Result<Self, RenderError> {
        if dl.len() != (width as usize) * (height as usize) {
            return Err(RenderError::Gpu(format!(
                "gradient image: {} pixels for {width}x{height}",
                dl.len()
            )));
        }
        let ctx = renderer.context();
        let buffer = gpu_util::storage(
            &ctx.device,
            "dL/drgb",
            dl.len() as u64 * 16,
            wgpu::BufferUsages::empty(),
        );
        let v: Vec<[f32; 4]> = dl.iter().map(|v| [v.x, v.y, v.z, 0.0]).collect();
        ctx.queue.write_buffer(&buffer, 0, bytemuck::cast_slice(&v));
        Ok(Self {
            buffer,
            width,
            height,
        })
    }

    /// Read the gradient back (tests, debugging): one `[r, g, b, 0]` per pixel.
    pub fn read(&self, ctx: &crate::GpuContext) -> Result<Vec<[f32; 4]>, RenderError> {
        let bytes = self.width as u64 * self.height as u64 * 16;
        let data = gpu_util::copy_and_read(ctx, &self.buffer, bytes)?;
        Ok(bytemuck::pod_collect_to_vec(&data))
    }

    pub fn width(&self) -> u32 {
        self.width
    }

    pub fn height(&self) -> u32 {
        self.height
    }
}

/// Scratch images of one size, reused while the size stays.
struct Scratch {
    width: u32,
    height: u32,
    photo: wgpu::Buffer,
    moments: [wgpu::Buffer; 5],
    partials: [wgpu::Buffer; 3],
    terms: wgpu::Buffer,
    sums: wgpu::Buffer,
    params: wgpu::Buffer,
}

/// The GPU loss pipelines and their scratch images.
pub struct PhotometricLoss {
    ctx: crate::GpuContext,
    layouts: [wgpu::BindGroupLayout; 5],
    pipelines: [wgpu::ComputePipeline; 5],
    scratch: Option<Scratch>,
}

const PASSES: [&str; 5] = [
    "ssim_moments_h",
    "ssim_terms_v",
    "ssim_partials_h",
    "loss_grad_v",
    "loss_sum",
];

impl PhotometricLoss {
    pub fn new(renderer: &SplatRenderer) -> Self {
        use Binding::{StorageRead as R, StorageReadWrite as W, Uniform as U};
        let ctx = renderer.context().clone();
        let d = &ctx.device;
        let kinds: [&[Binding]; 5] = [
            &[U, R, R, W, W, W, W, W],
            &[U, R, R, R, R, R, W, W, W],
            &[U, R, R, R, W, W, W],
            &[U, R, R, R, R, R, W, W],
            &[U, R, W],
        ];
        let layouts = std::array::from_fn(|i| {
            gpu_util::layout(d, PASSES[i], wgpu::ShaderStages::COMPUTE, kinds[i])
        });
        let sources = shader_sources();
        let pipelines = std::array::from_fn(|i| {
            gpu_util::named_pipeline(d, &sources, PASSES[i], &[&layouts[i]])
        });
        Self {
            ctx,
            layouts,
            pipelines,
            scratch: None,
        }
    }

    fn ensure_scratch(&mut self, width: u32, height: u32) {
        let fits = self
            .scratch
            .as_ref()
            .is_some_and(|s| s.width == width && s.height == height);
        if !fits {
            let d = &self.ctx.device;
            let bytes = width as u64 * height as u64 * 16;
            let none = wgpu::BufferUsages::empty();
            let image = |label: &str| gpu_util::storage(d, label, bytes, none);
            self.scratch = Some(Scratch {
                width,
                height,
                photo: image("loss photo"),
                moments: std::array::from_fn(|_| image("loss moments")),
                partials: std::array::from_fn(|_| image("loss partials")),
                terms: image("loss terms"),
                sums: gpu_util::storage(d, "loss sums", 16, none),
                params: d.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("loss params"),
                    size: size_of::<LossParams>() as u64,
                    usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                }),
            });
        }
    }

    /// The loss of `output`'s render against `photo` (its camera's `width * height` pixels, row-major, 0..1) with
    /// D-SSIM weight `lambda`, and its gradient image.
    pub fn compute(
        &mut self,
        output: &RenderOutput,
        photo: &[Vec3],
        lambda: f32,
    ) -> Result<(LossValue, ImageGradient), RenderError> {
        let cam = *output.camera();
        let (width, height) = (cam.width, cam.height);
        let pixels = width as u64 * height as u64;
        if photo.len() as u64 != pixels {
            return Err(RenderError::Gpu(format!(
                "loss: the photo has {} pixels for a {width}x{height} render",
                photo.len()
            )));
        }
        if !(0.0..=1.0).contains(&lambda) {
            return Err(RenderError::Gpu(format!(
                "loss: lambda {lambda} is outside 0..=1"
            )));
        }
        let ctx = self.ctx.clone();
        let d = &ctx.device;
        let none = wgpu::BufferUsages::empty();
        let grad = gpu_util::storage(d, "dL/drgb", pixels * 16, none);
        self.ensure_scratch(width, height);
        let s = self.scratch.as_ref().expect("scratch made above");
        let params = LossParams {
            width,
            height,
            lambda,
            pad: 0,
        };
        ctx.queue
            .write_buffer(&s.params, 0, bytemuck::bytes_of(&params));
        let v: Vec<[f32; 4]> = photo.iter().map(|v| [v.x, v.y, v.z, 0.0]).collect();
        ctx.queue
            .write_buffer(&s.photo, 0, bytemuck::cast_slice(&v));
        let render = &output.work.out_rgba;
        let [m0, m1, m2, m3, m4] = &s.moments;
        let [p0, p1, p2] = &s.partials;
        let b = Resource::Buffer;
        let groups: [Vec<Resource>; 5] = [
            vec![
                b(&s.params),
                b(render),
                b(&s.photo),
                b(m0),
                b(m1),
                b(m2),
                b(m3),
                b(m4),
            ],
            vec![
                b(&s.params),
                b(m0),
                b(m1),
                b(m2),
                b(m3),
                b(m4),
                b(p0),
                b(p1),
                b(p2),
            ],
            vec![b(&s.params), b(p0), b(p1), b(p2), b(m0), b(m1), b(m2)],
            vec![
                b(&s.params),
                b(render),
                b(&s.photo),
                b(m0),
                b(m1),
                b(m2),
                b(&grad),
                b(&s.terms),
            ],
            vec![b(&s.params), b(&s.terms), b(&s.sums)],
        ];
        let mut encoder = d.create_command_encoder(&Default::default());
        for (k, resources) in groups.iter().enumerate() {
            let group = gpu_util::bind_group(d, PASSES[k], &self.layouts[k], resources);
            let mut pass = encoder.begin_compute_pass(&Default::default());
            pass.set_pipeline(&self.pipelines[k]);
            pass.set_bind_group(0, &group, &[]);
            if k == 4 {
                pass.dispatch_workgroups(1, 1, 1);
            } else {
                pass.dispatch_workgroups(width.div_ceil(16), height.div_ceil(16), 1);
            }
        }
        ctx.queue.submit([encoder.finish()]);
        let bytes = gpu_util::copy_and_read(&ctx, &s.sums, 16)?;
        let sums: [f32; 4] = bytemuck::pod_read_unaligned(&bytes);
        let n3 = (pixels * 3) as f32;
        let (l1, mse, ssim) = (sums[0] / n3, sums[1] / n3, sums[2] / n3);
        let value = LossValue {
            value: (1.0 - lambda) * l1 + lambda * (1.0 - ssim),
            l1,
            ssim,
            mse,
        };
        Ok((
            value,
            ImageGradient {
                buffer: grad,
                width,
                height,
            },
        ))
    }
}
