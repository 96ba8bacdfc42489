// The GPU-resident optimiser step for one parameter chunk, one thread per splat, in the CPU path's order
// (`reference_optim.rs` holds the same expressions):
// 1. the regularisers' gradients added to the loss gradients (from the parameters before the step);
// 2. Adam on every group: (mean xyz, opacity logit), log-scale xyz, quaternion, SH (coefficient 0 at lr_sh0,
//    the rest at lr_sh_rest; coefficients above the active degree have zero gradient and zero moments);
// 3. densification statistics: |dL/d mean2d| summed and counted where it is positive;
// 4. MCMC position noise from the updated parameters and this step's draw `noise[id]`;
// 5. the first non-finite splat (index * 8 + group) into `bad` (atomicMin: order-independent).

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

// Adam on four values at once; `m`, `v` updated in place through the returned struct.
struct Adam4 {
    p: vec4<f32>,
    m: vec4<f32>,
    v: vec4<f32>,
}

fn adam4(p: vec4<f32>, m: vec4<f32>, v: vec4<f32>, g: vec4<f32>, lr: vec4<f32>) -> Adam4 {
    let m2 = step.beta1 * m + (1.0 - step.beta1) * g;
    let v2 = step.beta2 * v + (1.0 - step.beta2) * g * g;
    let p2 = p - lr * (m2 / step.bias1) / (sqrt(v2 / step.bias2) + step.epsilon);
    return Adam4(p2, m2, v2);
}

fn finite(v: vec4<f32>) -> bool {
    // NaN fails every comparison; infinities exceed the largest float.
    return all(abs(v) <= vec4<f32>(3.4028235e38));
}

@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let local = linear_index(gid, nwg);
    if local >= chunk.count {
        return;
    }
    let id = chunk.offset + local;
    let mo = means[local];
    let ls = log_scales[local];
    let q = quats[local];

    // 1. Regularisers.
    var gm = g_means[id];
    let gs = g_scales[id];
    var gls = gs.xyz;
    if step.opacity_reg != 0.0 {
        let o = sigmoid(mo.w);
        gm.w += step.opacity_reg * o * (1.0 - o) / step.count;
    }
    if step.scale_reg != 0.0 {
        gls += step.scale_reg * exp(ls.xyz) / (3.0 * step.count);
    }

    // 2. Adam.
    let mb = local * 6u;
    let a = adam4(mo, moments[mb], moments[mb + 1u], gm, vec4<f32>(vec3<f32>(step.lr_position), step.lr_opacity));
    let b = adam4(vec4<f32>(ls.xyz, 0.0), moments[mb + 2u], moments[mb + 3u], vec4<f32>(gls, 0.0),
        vec4<f32>(vec3<f32>(step.lr_scale), 0.0));
    let c = adam4(q, moments[mb + 4u], moments[mb + 5u], g_quats[id], vec4<f32>(step.lr_rotation));
    moments[mb] = a.m;
    moments[mb + 1u] = a.v;
    moments[mb + 2u] = b.m;
    moments[mb + 3u] = b.v;
    moments[mb + 4u] = c.m;
    moments[mb + 5u] = c.v;
    var new_mean = a.p;
    log_scales[local] = b.p;
    quats[local] = c.p;

    let values = chunk.coeffs * 3u;
    let sb = local * values;
    var sh_ok = true;
    for (var j = 0u; j < values; j++) {
        let lr = select(step.lr_sh_rest, step.lr_sh0, j < 3u);
        let mv = sh_moments[sb + j];
        let g = g_sh[sb + j];
        let m2 = step.beta1 * mv.x + (1.0 - step.beta1) * g;
        let v2 = step.beta2 * mv.y + (1.0 - step.beta2) * g * g;
        let p = sh[sb + j] - lr * (m2 / step.bias1) / (sqrt(v2 / step.bias2) + step.epsilon);
        sh_moments[sb + j] = vec2<f32>(m2, v2);
        sh[sb + j] = p;
        sh_ok = sh_ok && abs(p) <= 3.4028235e38;
    }

    // 3. Densification statistics (the loss gradient's, not the regularisers').
    if step.accumulate != 0u && gs.w > 0.0 {
        stats[id] += vec2<f32>(gs.w, 1.0);
    }

    // 4. Position noise (reference_optim::position_noise).
    if step.noise_scale > 0.0 {
        let o2 = sigmoid(new_mean.w);
        let gate = 1.0 / (1.0 + exp(-100.0 * ((1.0 - o2) - 0.995)));
        if gate >= 1e-6 {
            let r = quat_to_mat(normalize(c.p));
            let s = exp(b.p.xyz);
            let cov = r * mat3x3<f32>(vec3<f32>(s.x * s.x, 0.0, 0.0), vec3<f32>(0.0, s.y * s.y, 0.0),
                vec3<f32>(0.0, 0.0, s.z * s.z)) * transpose(r);
            new_mean = vec4<f32>(new_mean.xyz + cov * noise[id].xyz * (gate * step.noise_scale), new_mean.w);
        }
    }
    means[local] = new_mean;

    // 5. The first non-finite parameter: group 0 means, 1 log-scales, 2 rotations, 3 opacity, 4 SH.
    var group = 8u;
    if !finite(vec4<f32>(new_mean.xyz, 0.0)) {
        group = 0u;
    } else if !finite(b.p) {
        group = 1u;
    } else if !finite(c.p) {
        group = 2u;
    } else if !finite(vec4<f32>(new_mean.w)) {
        group = 3u;
    } else if !sh_ok {
        group = 4u;
    }
    if group < 8u {
        atomicMin(&bad, id * 8u + group);
    }
}
