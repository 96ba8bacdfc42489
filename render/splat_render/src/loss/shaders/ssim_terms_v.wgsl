// SSIM, pass 2 of 4: the vertical window sums finish the five local moments; per pixel and channel the SSIM
// s = A B / (C D) (A = 2 μx μy + C1, B = 2 σxy + C2, C = μx² + μy² + C1, D = σx² + σy² + C2) and its partials with
// respect to the raw moments (μx, E[x²], E[xy]) divided by the pixel count, which pass 3 and 4 blur back. The
// per-pixel SSIM summed over channels goes in `d_m1.w`.

@group(0) @binding(0) var<uniform> params: LossParams;
@group(0) @binding(1) var<storage, read> mx: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> my: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> exx: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> eyy: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> exy: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> d_m1: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read_write> d_m2: array<vec4<f32>>;
@group(0) @binding(8) var<storage, read_write> d_m12: array<vec4<f32>>;

@compute @workgroup_size(16, 16)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    if gid.x >= params.width || gid.y >= params.height {
        return;
    }
    var w = SSIM_WINDOW;
    var ux = vec3<f32>(0.0);
    var uy = vec3<f32>(0.0);
    var xx = vec3<f32>(0.0);
    var yy = vec3<f32>(0.0);
    var xy = vec3<f32>(0.0);
    for (var i = 0; i < SSIM_TAPS; i++) {
        let r = i32(gid.y) + i - SSIM_RADIUS;
        if r < 0 || r >= i32(params.height) {
            continue;
        }
        let q = u32(r) * params.width + gid.x;
        ux += w[i] * mx[q].xyz;
        uy += w[i] * my[q].xyz;
        xx += w[i] * exx[q].xyz;
        yy += w[i] * eyy[q].xyz;
        xy += w[i] * exy[q].xyz;
    }
    let n = f32(params.width * params.height);
    let sxx = xx - ux * ux;
    let syy = yy - uy * uy;
    let sxy = xy - ux * uy;
    let a = 2.0 * ux * uy + SSIM_C1;
    let b = 2.0 * sxy + SSIM_C2;
    let c = ux * ux + uy * uy + SSIM_C1;
    let d = sxx + syy + SSIM_C2;
    let s = a * b / (c * d);
    let ds_dux = 2.0 * uy * b / (c * d) - s * 2.0 * ux / c;
    let ds_dsxx = -s / d;
    let ds_dsxy = 2.0 * a / (c * d);
    let p = gid.y * params.width + gid.x;
    d_m1[p] = vec4<f32>((ds_dux - 2.0 * ux * ds_dsxx - uy * ds_dsxy) / n, s.x + s.y + s.z);
    d_m2[p] = vec4<f32>(ds_dsxx / n, 0.0);
    d_m12[p] = vec4<f32>(ds_dsxy / n, 0.0);
}
