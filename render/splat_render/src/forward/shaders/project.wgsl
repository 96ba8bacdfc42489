// Stage 1: project each splat of one chunk for every camera of the batch (workgroup z = camera): EWA with the
// clamped Jacobian, low-pass, 3-sigma radius, frustum and screen culling, SH colour. Writes the pair's projection,
// its depth sort key and whether it is visible (the mask the visible pairs are compacted by before the sort).

@group(0) @binding(0) var<storage, read> cams: array<Camera>;
@group(0) @binding(1) var<storage, read_write> projected: array<Projected>;
@group(0) @binding(2) var<storage, read_write> depth_keys: array<KeyValue>;
@group(0) @binding(3) var<storage, read_write> visible: array<u32>;

@group(1) @binding(0) var<uniform> chunk: Chunk;
@group(1) @binding(1) var<storage, read> means: array<vec4<f32>>;       // xyz, opacity logit
@group(1) @binding(2) var<storage, read> log_scales: array<vec4<f32>>;  // xyz, unused
@group(1) @binding(3) var<storage, read> quats: array<vec4<f32>>;       // w, x, y, z (unnormalised)
@group(1) @binding(4) var<storage, read> sh: array<f32>;                // [splat][coefficient][rgb]

const C0: f32 = 0.28209479177387814;
const C1: f32 = 0.4886025119029199;

fn sh_coeff(base: u32, k: u32) -> vec3<f32> {
    let i = base + 3u * k;
    return vec3<f32>(sh[i], sh[i + 1u], sh[i + 2u]);
}

// max(0.5 + sum_k basis_k(dir) coeff_k, 0); the basis of `gaussians::sh::basis`.
fn sh_colour(base: u32, degree: u32, d: vec3<f32>) -> vec3<f32> {
    var c = vec3<f32>(0.5) + C0 * sh_coeff(base, 0u);
    if degree >= 1u {
        c += -C1 * d.y * sh_coeff(base, 1u) + C1 * d.z * sh_coeff(base, 2u) - C1 * d.x * sh_coeff(base, 3u);
    }
    if degree >= 2u {
        let xx = d.x * d.x;
        let yy = d.y * d.y;
        let zz = d.z * d.z;
        c += 1.0925484305920792 * d.x * d.y * sh_coeff(base, 4u)
            - 1.0925484305920792 * d.y * d.z * sh_coeff(base, 5u)
            + 0.31539156525252005 * (2.0 * zz - xx - yy) * sh_coeff(base, 6u)
            - 1.0925484305920792 * d.x * d.z * sh_coeff(base, 7u)
            + 0.5462742152960396 * (xx - yy) * sh_coeff(base, 8u);
        if degree >= 3u {
            c += -0.5900435899266435 * d.y * (3.0 * xx - yy) * sh_coeff(base, 9u)
                + 2.890611442640554 * d.x * d.y * d.z * sh_coeff(base, 10u)
                - 0.4570457994644658 * d.y * (4.0 * zz - xx - yy) * sh_coeff(base, 11u)
                + 0.3731763325901154 * d.z * (2.0 * zz - 3.0 * xx - 3.0 * yy) * sh_coeff(base, 12u)
                - 0.4570457994644658 * d.x * (4.0 * zz - xx - yy) * sh_coeff(base, 13u)
                + 1.445305721320277 * d.z * (xx - yy) * sh_coeff(base, 14u)
                - 0.5900435899266435 * d.x * (xx - 3.0 * yy) * sh_coeff(base, 15u);
        }
    }
    return max(c, vec3<f32>(0.0));
}


@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let local = linear_index(gid, nwg);
    if local >= chunk.count {
        return;
    }
    let cam = cams[gid.z];
    let id = gid.z * cam.scene.x + chunk.offset + local;
    var out: Projected;
    out.conic_radius = vec4<f32>(0.0);
    projected[id] = out;
    depth_keys[id] = KeyValue(CULLED, id);
    visible[id] = 0u;

    let m = means[local];
    let p = (cam.view * vec4<f32>(m.xyz, 1.0)).xyz;
    if !(p.z > cam.clip.x && p.z < cam.clip.y) {
        return;
    }
    let qn = quats[local];
    let qlen = length(qn);
    if !(qlen > 0.0) {
        return;
    }
    let rs = quat_to_mat(qn / qlen) * mat3x3<f32>(
        vec3<f32>(exp(log_scales[local].x), 0.0, 0.0),
        vec3<f32>(0.0, exp(log_scales[local].y), 0.0),
        vec3<f32>(0.0, 0.0, exp(log_scales[local].z)),
    );
    let w = mat3x3<f32>(cam.view[0].xyz, cam.view[1].xyz, cam.view[2].xyz);
    let sigma_cam = w * (rs * transpose(rs)) * transpose(w);

    let fx = cam.focal.x;
    let fy = cam.focal.y;
    let tx = clamp(p.x / p.z, -cam.tan_clamp.x, cam.tan_clamp.x) * p.z;
    let ty = clamp(p.y / p.z, -cam.tan_clamp.y, cam.tan_clamp.y) * p.z;
    let j0 = vec3<f32>(fx / p.z, 0.0, -fx * tx / (p.z * p.z));
    let j1 = vec3<f32>(0.0, fy / p.z, -fy * ty / (p.z * p.z));
    let a = dot(j0, sigma_cam * j0) + cam.clip.z;
    let b = dot(j0, sigma_cam * j1);
    let c = dot(j1, sigma_cam * j1) + cam.clip.z;
    let det = a * c - b * b;
    if !(det > 0.0) {
        return;
    }
    let mid = 0.5 * (a + c);
    let lambda = mid + sqrt(max(mid * mid - det, EIGEN_FLOOR));
    let radius = ceil(SIGMAS * sqrt(lambda));
    let mean2d = vec2<f32>(fx * p.x / p.z + cam.focal.z, fy * p.y / p.z + cam.focal.w);
    let size = vec2<f32>(f32(cam.size.x), f32(cam.size.y));
    if any(mean2d + vec2<f32>(radius) < vec2<f32>(0.0)) || any(mean2d - vec2<f32>(radius) > size) {
        return;
    }
    let opacity = 1.0 / (1.0 + exp(-m.w));
    let dir = normalize(m.xyz - cam.centre.xyz);
    let colour = sh_colour(local * chunk.coeffs * 3u, chunk.sh_degree, dir);
    out.xy_depth_opacity = vec4<f32>(mean2d, p.z, opacity);
    out.conic_radius = vec4<f32>(c / det, -b / det, a / det, radius);
    out.colour = vec4<f32>(colour, 0.0);
    projected[id] = out;
    // Positive f32 bit patterns sort like the values.
    depth_keys[id] = KeyValue(bitcast<u32>(p.z), id);
    visible[id] = 1u;
}
