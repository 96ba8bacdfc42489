// Backward of stage 1 for one chunk: per-splat dL/d(mean2d, conic, opacity, colour) to the raw parameters, through
// the sigmoid, the SH colour (and its max(., 0) clamp; the view direction is held constant), the conic inverse, the
// low-pass, the clamped EWA Jacobian, R S S^T R^T and the quaternion normalisation. Mirrors
// `reference_backward.rs`.

@group(0) @binding(0) var<uniform> cam: Camera;
@group(0) @binding(1) var<storage, read> projected: array<Projected>;
@group(0) @binding(2) var<storage, read> grad2d: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> g_means: array<vec4<f32>>;   // xyz, opacity logit
@group(0) @binding(4) var<storage, read_write> g_scales: array<vec4<f32>>;  // log-scale xyz, |dL/d mean2d| (NDC)
@group(0) @binding(5) var<storage, read_write> g_quats: array<vec4<f32>>;   // w, x, y, z

@group(1) @binding(0) var<uniform> chunk: Chunk;
@group(1) @binding(1) var<storage, read> means: array<vec4<f32>>;
@group(1) @binding(2) var<storage, read> log_scales: array<vec4<f32>>;
@group(1) @binding(3) var<storage, read> quats: array<vec4<f32>>;
@group(1) @binding(4) var<storage, read> sh: array<f32>;

// The chunk's SH gradients (chunked like `sh`, so no binding holds more than one chunk's): [local splat][coeff][rgb].
@group(2) @binding(0) var<storage, read_write> g_sh: array<f32>;

fn sh_basis(k: u32, d: vec3<f32>) -> f32 {
    let x = d.x;
    let y = d.y;
    let z = d.z;
    switch k {
        case 0u: { return 0.28209479177387814; }
        case 1u: { return -0.4886025119029199 * y; }
        case 2u: { return 0.4886025119029199 * z; }
        case 3u: { return -0.4886025119029199 * x; }
        case 4u: { return 1.0925484305920792 * x * y; }
        case 5u: { return -1.0925484305920792 * y * z; }
        case 6u: { return 0.31539156525252005 * (2.0 * z * z - x * x - y * y); }
        case 7u: { return -1.0925484305920792 * x * z; }
        case 8u: { return 0.5462742152960396 * (x * x - y * y); }
        case 9u: { return -0.5900435899266435 * y * (3.0 * x * x - y * y); }
        case 10u: { return 2.890611442640554 * x * y * z; }
        case 11u: { return -0.4570457994644658 * y * (4.0 * z * z - x * x - y * y); }
        case 12u: { return 0.3731763325901154 * z * (2.0 * z * z - 3.0 * x * x - 3.0 * y * y); }
        case 13u: { return -0.4570457994644658 * x * (4.0 * z * z - x * x - y * y); }
        case 14u: { return 1.445305721320277 * z * (x * x - y * y); }
        default: { return -0.5900435899266435 * x * (x * x - 3.0 * y * y); }
    }
}

// The gradient of `sh_basis(k, d)` with respect to d's components (d held unnormalised).
fn sh_basis_grad(k: u32, d: vec3<f32>) -> vec3<f32> {
    let x = d.x;
    let y = d.y;
    let z = d.z;
    switch k {
        case 1u: { return vec3<f32>(0.0, -0.4886025119029199, 0.0); }
        case 2u: { return vec3<f32>(0.0, 0.0, 0.4886025119029199); }
        case 3u: { return vec3<f32>(-0.4886025119029199, 0.0, 0.0); }
        case 4u: { return 1.0925484305920792 * vec3<f32>(y, x, 0.0); }
        case 5u: { return -1.0925484305920792 * vec3<f32>(0.0, z, y); }
        case 6u: { return 0.31539156525252005 * vec3<f32>(-2.0 * x, -2.0 * y, 4.0 * z); }
        case 7u: { return -1.0925484305920792 * vec3<f32>(z, 0.0, x); }
        case 8u: { return 0.5462742152960396 * vec3<f32>(2.0 * x, -2.0 * y, 0.0); }
        case 9u: { return -0.5900435899266435 * vec3<f32>(6.0 * x * y, 3.0 * x * x - 3.0 * y * y, 0.0); }
        case 10u: { return 2.890611442640554 * vec3<f32>(y * z, x * z, x * y); }
        case 11u: { return -0.4570457994644658 * vec3<f32>(-2.0 * x * y, 4.0 * z * z - x * x - 3.0 * y * y, 8.0 * y * z); }
        case 12u: { return 0.3731763325901154 * vec3<f32>(-6.0 * x * z, -6.0 * y * z, 6.0 * z * z - 3.0 * x * x - 3.0 * y * y); }
        case 13u: { return -0.4570457994644658 * vec3<f32>(4.0 * z * z - 3.0 * x * x - y * y, -2.0 * x * y, 8.0 * x * z); }
        case 14u: { return 1.445305721320277 * vec3<f32>(2.0 * x * z, -2.0 * y * z, x * x - y * y); }
        case 15u: { return -0.5900435899266435 * vec3<f32>(3.0 * x * x - 3.0 * y * y, -6.0 * x * y, 0.0); }
        default: { return vec3<f32>(0.0); }
    }
}


// dL/dq for R(q / |q|) given G = dL/dR (column-major: G[c][r] = dL/dR_rc); q = (w, x, y, z).
fn quat_backward(q: vec4<f32>, g: mat3x3<f32>) -> vec4<f32> {
    let len = length(q);
    let n = q / len;
    let w = n.x;
    let x = n.y;
    let y = n.z;
    let z = n.w;
    let dw = 2.0 * (g[0][1] * z - g[0][2] * y - g[1][0] * z + g[1][2] * x + g[2][0] * y - g[2][1] * x);
    let dx = 2.0 * (g[0][1] * y + g[0][2] * z + g[1][0] * y - 2.0 * g[1][1] * x + g[1][2] * w + g[2][0] * z
        - g[2][1] * w - 2.0 * g[2][2] * x);
    let dy = 2.0 * (-2.0 * g[0][0] * y + g[0][1] * x - g[0][2] * w + g[1][0] * x + g[1][2] * z + g[2][0] * w
        + g[2][1] * z - 2.0 * g[2][2] * y);
    let dz = 2.0 * (-2.0 * g[0][0] * z + g[0][1] * w + g[0][2] * x - g[1][0] * w - 2.0 * g[1][1] * z
        + g[2][0] * x + g[2][1] * y + g[1][2] * y);
    let dn = vec4<f32>(dw, dx, dy, dz);
    return (dn - n * dot(n, dn)) / len;
}

@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let local = linear_index(gid, nwg);
    if local >= chunk.count {
        return;
    }
    let id = chunk.offset + local;
    let pr = projected[id];
    // SH stored at `chunk.coeffs` per channel, evaluated up to the active degree (the rest get zero gradient).
    let nk = (chunk.sh_degree + 1u) * (chunk.sh_degree + 1u);
    let base = local * chunk.coeffs * 3u;
    g_means[id] = vec4<f32>(0.0);
    g_scales[id] = vec4<f32>(0.0);
    g_quats[id] = vec4<f32>(0.0);
    for (var k = 0u; k < chunk.coeffs * 3u; k++) {
        g_sh[base + k] = 0.0;
    }
    if pr.conic_radius.w <= 0.0 {
        return;
    }
    let g0 = grad2d[id * 3u];
    let g1 = grad2d[id * 3u + 1u];
    let g2 = grad2d[id * 3u + 2u];
    let d_mean2d = g0.xy;
    let d_conic = vec3<f32>(g0.z, g0.w, g1.x);
    let d_opacity = g1.y;
    let d_colour = g2.xyz;

    let m = means[local];
    let q = quats[local];
    let scale = exp(log_scales[local].xyz);
    let opacity = pr.xy_depth_opacity.w;
    let d_logit = d_opacity * opacity * (1.0 - opacity);

    // SH: colour = max(0.5 + sum_k basis_k sh_k, 0); a clamped channel has colour exactly 0 and gets no gradient.
    let dir = normalize(m.xyz - cam.centre.xyz);
    var raw = vec3<f32>(0.5);
    for (var k = 0u; k < nk; k++) {
        raw += sh_basis(k, dir) * vec3<f32>(sh[base + 3u * k], sh[base + 3u * k + 1u], sh[base + 3u * k + 2u]);
    }
    let keep = select(vec3<f32>(0.0), vec3<f32>(1.0), raw >= vec3<f32>(0.0));
    var d_dir = vec3<f32>(0.0);
    for (var k = 0u; k < nk; k++) {
        let b = sh_basis(k, dir);
        let dc = d_colour * keep;
        let gk = dc * b;
        g_sh[base + 3u * k] = gk.x;
        g_sh[base + 3u * k + 1u] = gk.y;
        g_sh[base + 3u * k + 2u] = gk.z;
        let coeff = vec3<f32>(sh[base + 3u * k], sh[base + 3u * k + 1u], sh[base + 3u * k + 2u]);
        d_dir += sh_basis_grad(k, dir) * dot(dc, coeff);
    }
    // dir = (m - centre) / |m - centre|.
    let d_mean_dir = (d_dir - dir * dot(dir, d_dir)) / length(m.xyz - cam.centre.xyz);

    // Conic = inverse(cov2d): dL/dcov2d = -Q G Q, G the symmetric gradient of Q.
    let qm = mat2x2<f32>(vec2<f32>(pr.conic_radius.x, pr.conic_radius.y), vec2<f32>(pr.conic_radius.y, pr.conic_radius.z));
    let gq = mat2x2<f32>(vec2<f32>(d_conic.x, 0.5 * d_conic.y), vec2<f32>(0.5 * d_conic.y, d_conic.z));
    let d_cov = (qm * gq * qm) * -1.0;

    let w = mat3x3<f32>(cam.view[0].xyz, cam.view[1].xyz, cam.view[2].xyz);
    let p = (cam.view * vec4<f32>(m.xyz, 1.0)).xyz;
    let fx = cam.focal.x;
    let fy = cam.focal.y;
    let tx_c = clamp(p.x / p.z, -cam.tan_clamp.x, cam.tan_clamp.x);
    let ty_c = clamp(p.y / p.z, -cam.tan_clamp.y, cam.tan_clamp.y);
    let clamped_x = abs(p.x / p.z) > cam.tan_clamp.x;
    let clamped_y = abs(p.y / p.z) > cam.tan_clamp.y;
    let tx = tx_c * p.z;
    let ty = ty_c * p.z;
    let z2 = p.z * p.z;
    let j = mat3x3<f32>(
        vec3<f32>(fx / p.z, 0.0, 0.0),
        vec3<f32>(0.0, fy / p.z, 0.0),
        vec3<f32>(-fx * tx / z2, -fy * ty / z2, 0.0),
    );
    let m2 = mat3x3<f32>(
        vec3<f32>(d_cov[0][0], d_cov[0][1], 0.0),
        vec3<f32>(d_cov[1][0], d_cov[1][1], 0.0),
        vec3<f32>(0.0),
    );
    let rot = quat_to_mat(q / length(q));
    let rs = rot * mat3x3<f32>(vec3<f32>(scale.x, 0.0, 0.0), vec3<f32>(0.0, scale.y, 0.0), vec3<f32>(0.0, 0.0, scale.z));
    let sigma_c = w * (rs * transpose(rs)) * transpose(w);
    let d_sigma_c = transpose(j) * m2 * j;
    let d_j = 2.0 * m2 * j * sigma_c;
    let dj00 = d_j[0][0];
    let dj11 = d_j[1][1];
    let dj02 = d_j[2][0];
    let dj12 = d_j[2][1];
    var d_p = vec3<f32>(0.0);
    d_p.z += dj00 * (-fx / z2) + dj11 * (-fy / z2);
    if clamped_x {
        d_p.z += dj02 * (fx * tx_c / z2);
    } else {
        d_p.x += dj02 * (-fx / z2);
        d_p.z += dj02 * (2.0 * fx * tx / (z2 * p.z));
    }
    if clamped_y {
        d_p.z += dj12 * (fy * ty_c / z2);
    } else {
        d_p.y += dj12 * (-fy / z2);
        d_p.z += dj12 * (2.0 * fy * ty / (z2 * p.z));
    }
    d_p.x += d_mean2d.x * fx / p.z;
    d_p.y += d_mean2d.y * fy / p.z;
    d_p.z += -(d_mean2d.x * fx * p.x + d_mean2d.y * fy * p.y) / z2;
    let d_mean = transpose(w) * d_p + d_mean_dir;

    let d_sigma = transpose(w) * d_sigma_c * w;
    let d_m = 2.0 * d_sigma * rs;
    let d_scale = vec3<f32>(dot(d_m[0], rot[0]), dot(d_m[1], rot[1]), dot(d_m[2], rot[2]));
    let d_r = mat3x3<f32>(d_m[0] * scale.x, d_m[1] * scale.y, d_m[2] * scale.z);
    let d_q = quat_backward(q, d_r);

    // Screen-space gradient in NDC units (x W/2, y H/2), accumulated by the densification strategy.
    let ndc = d_mean2d * vec2<f32>(0.5 * f32(cam.size.x), 0.5 * f32(cam.size.y));
    g_means[id] = vec4<f32>(d_mean, d_logit);
    g_scales[id] = vec4<f32>(d_scale * scale, length(ndc));
    g_quats[id] = d_q;
}
