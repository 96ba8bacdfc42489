// The GPU-resident optimiser step for one parameter chunk, one thread per splat, in the CPU path's order
// (`reference_optim.rs` holds the same expressions; the SH are `adam_sh.wgsl`'s, one thread per value):
// 1. the regularisers' gradients added to the loss gradients (from the parameters before the step);
// 2. Adam on (mean xyz, opacity logit), log-scale xyz and the quaternion;
// 3. densification statistics: |dL/d mean2d| summed and counted where it is positive;
// 4. MCMC position noise from the updated parameters and this step's draw `noise[id]`;
// 5. the first non-finite splat (index * 8 + group) into `bad` (atomicMin: order-independent).
//
// The step's struct and bindings (shared with `adam_sh.wgsl`) are in this folder's `common.wgsl`.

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

    // 5. The first non-finite parameter: group 0 means, 1 log-scales, 2 rotations, 3 opacity (4 SH: adam_sh.wgsl).
    var group = 8u;
    if !finite(vec4<f32>(new_mean.xyz, 0.0)) {
        group = 0u;
    } else if !finite(b.p) {
        group = 1u;
    } else if !finite(c.p) {
        group = 2u;
    } else if !finite(vec4<f32>(new_mean.w)) {
        group = 3u;
    }
    if group < 8u {
        atomicMin(&bad, id * 8u + group);
    }
}
