// Loss, pass 4 of 4: the vertical window sums of the partials give dSSIM/dx = (b1 + 2 x b2 + y b12) / 3; with the L1
// part, dL/dx = (1 - λ) sign(x - y) / (3 n) - λ dSSIM/dx. Per pixel `terms` = (|x - y| summed over channels,
// (clamp(x, 0, 1) - y)² summed, SSIM summed, 0) for the fixed-order sum of `loss_sum`.

@group(0) @binding(0) var<uniform> params: LossParams;
@group(0) @binding(1) var<storage, read> render: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> photo: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> h_m1: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> h_m2: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> h_m12: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> grad: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read_write> terms: array<vec4<f32>>;

@compute @workgroup_size(16, 16)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    if gid.x >= params.width || gid.y >= params.height {
        return;
    }
    var w = SSIM_WINDOW;
    var b1 = vec3<f32>(0.0);
    var b2 = vec3<f32>(0.0);
    var b12 = vec3<f32>(0.0);
    for (var i = 0; i < SSIM_TAPS; i++) {
        let r = i32(gid.y) + i - SSIM_RADIUS;
        if r < 0 || r >= i32(params.height) {
            continue;
        }
        let q = u32(r) * params.width + gid.x;
        b1 += w[i] * h_m1[q].xyz;
        b2 += w[i] * h_m2[q].xyz;
        b12 += w[i] * h_m12[q].xyz;
    }
    let p = gid.y * params.width + gid.x;
    let x = render[p].xyz;
    let y = photo[p].xyz;
    let d = x - y;
    let n3 = f32(params.width * params.height * 3u);
    let d_ssim = (b1 + 2.0 * x * b2 + y * b12) / 3.0;
    grad[p] = vec4<f32>(sign(d) * (1.0 - params.lambda) / n3 - params.lambda * d_ssim, 0.0);
    let e = clamp(x, vec3<f32>(0.0), vec3<f32>(1.0)) - y;
    let ad = abs(d);
    terms[p] = vec4<f32>(ad.x + ad.y + ad.z, dot(e, e), h_m1[p].w, 0.0);
}
