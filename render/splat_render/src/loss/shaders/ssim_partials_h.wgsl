// SSIM, pass 3 of 4: the horizontal window sums of the three partials (the window is symmetric, so the blur is its
// own transpose); `w` is carried through unblurred.

@group(0) @binding(0) var<uniform> params: LossParams;
@group(0) @binding(1) var<storage, read> d_m1: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> d_m2: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> d_m12: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> h_m1: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read_write> h_m2: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> h_m12: array<vec4<f32>>;

@compute @workgroup_size(16, 16)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    if gid.x >= params.width || gid.y >= params.height {
        return;
    }
    var w = SSIM_WINDOW;
    var a = vec3<f32>(0.0);
    var b = vec3<f32>(0.0);
    var c = vec3<f32>(0.0);
    let row = gid.y * params.width;
    for (var i = 0; i < SSIM_TAPS; i++) {
        let xx = i32(gid.x) + i - SSIM_RADIUS;
        if xx < 0 || xx >= i32(params.width) {
            continue;
        }
        let q = row + u32(xx);
        a += w[i] * d_m1[q].xyz;
        b += w[i] * d_m2[q].xyz;
        c += w[i] * d_m12[q].xyz;
    }
    let p = row + gid.x;
    h_m1[p] = vec4<f32>(a, d_m1[p].w);
    h_m2[p] = vec4<f32>(b, 0.0);
    h_m12[p] = vec4<f32>(c, 0.0);
}
