// What the optimiser's two kernels share (prepended to `adam_step.wgsl` and `adam_sh.wgsl`): the step's constants
// (`OptimStepUniform` in `gpu_types.rs`), the bindings, and helpers.

struct OptimStep {
    lr_position: f32,
    lr_opacity: f32,
    lr_scale: f32,
    lr_rotation: f32,
    lr_sh0: f32,
    lr_sh_rest: f32,
    beta1: f32,
    beta2: f32,
    epsilon: f32,
    bias1: f32,
    bias2: f32,
    opacity_reg: f32,
    scale_reg: f32,
    count: f32,        // splats in the scene (the regularisers' mean)
    noise_scale: f32,  // 0: no noise
    accumulate: u32,   // 1: add to the densification statistics
    sh_active: u32,    // SH values per splat up to the active degree, 3 (degree + 1)^2
    pad0: u32,
    pad1: u32,
    pad2: u32,
}

@group(0) @binding(0) var<uniform> step: OptimStep;
@group(0) @binding(1) var<storage, read> g_means: array<vec4<f32>>;   // xyz, opacity logit
@group(0) @binding(2) var<storage, read> g_scales: array<vec4<f32>>;  // log-scale xyz, |dL/d mean2d|
@group(0) @binding(3) var<storage, read> g_quats: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> stats: array<vec2<f32>>; // sum |dL/d mean2d|, count
@group(0) @binding(5) var<storage, read> noise: array<vec4<f32>>;     // standard normal draws (xyz)
@group(0) @binding(6) var<storage, read_write> bad: atomic<u32>;

@group(1) @binding(0) var<uniform> chunk: Chunk;
@group(1) @binding(1) var<storage, read_write> means: array<vec4<f32>>;
@group(1) @binding(2) var<storage, read_write> log_scales: array<vec4<f32>>;
@group(1) @binding(3) var<storage, read_write> quats: array<vec4<f32>>;
@group(1) @binding(4) var<storage, read_write> sh: array<f32>;
// Per splat of the chunk: m, v of (mean, opacity), of the log-scale, of the quaternion.
@group(1) @binding(5) var<storage, read_write> moments: array<vec4<f32>>;
// Per SH value of the chunk: (m, v).
@group(1) @binding(6) var<storage, read_write> sh_moments: array<vec2<f32>>;

@group(2) @binding(0) var<storage, read_write> g_sh: array<f32>;

fn sigmoid(x: f32) -> f32 {
    return 1.0 / (1.0 + exp(-x));
}

// Adam on one value with moments (m, v): returns (p, m, v) after the step.
fn adam1(p: f32, mv: vec2<f32>, g: f32, lr: f32) -> vec3<f32> {
    let m2 = step.beta1 * mv.x + (1.0 - step.beta1) * g;
    let v2 = step.beta2 * mv.y + (1.0 - step.beta2) * g * g;
    return vec3<f32>(p - lr * (m2 / step.bias1) / (sqrt(v2 / step.bias2) + step.epsilon), m2, v2);
}

