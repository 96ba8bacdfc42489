// SSIM, pass 1 of 4: per pixel and channel, the horizontal window sums of x, y, x², y², xy (x: the render, y: the
// photo), zero outside the image. Images are one vec4 per pixel (rgb in xyz) at `y * width + x`.

@group(0) @binding(0) var<uniform> params: LossParams;
@group(0) @binding(1) var<storage, read> render: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> photo: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> mx: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> my: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read_write> exx: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> eyy: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read_write> exy: array<vec4<f32>>;

@compute @workgroup_size(16, 16)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    if gid.x >= params.width || gid.y >= params.height {
        return;
    }
    var w = SSIM_WINDOW;
    var a = vec3<f32>(0.0);
    var b = vec3<f32>(0.0);
    var aa = vec3<f32>(0.0);
    var bb = vec3<f32>(0.0);
    var ab = vec3<f32>(0.0);
    let row = gid.y * params.width;
    for (var i = 0; i < SSIM_TAPS; i++) {
        let xx = i32(gid.x) + i - SSIM_RADIUS;
        if xx < 0 || xx >= i32(params.width) {
            continue;
        }
        let x = render[row + u32(xx)].xyz;
        let y = photo[row + u32(xx)].xyz;
        a += w[i] * x;
        b += w[i] * y;
        aa += w[i] * (x * x);
        bb += w[i] * (y * y);
        ab += w[i] * (x * y);
    }
    let p = row + gid.x;
    mx[p] = vec4<f32>(a, 0.0);
    my[p] = vec4<f32>(b, 0.0);
    exx[p] = vec4<f32>(aa, 0.0);
    eyy[p] = vec4<f32>(bb, 0.0);
    exy[p] = vec4<f32>(ab, 0.0);
}
