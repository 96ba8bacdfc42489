// Shared declarations of the splat passes (after the constants `types::wgsl_constants` generates). Rust mirrors:
// `gpu_types.rs` (naga layouts checked against them in `tests/shaders_validate.rs`).
//
// Frames: `view` maps the scene frame (metric ENU) to COLMAP/OpenCV camera axes (x right, y down, z forward);
// pixel (i, j) has its centre at (i + 0.5, j + 0.5).

struct Camera {
    view: mat4x4<f32>,      // camera-from-world, column-major
    centre: vec4<f32>,      // camera centre in the world (xyz)
    focal: vec4<f32>,       // fx, fy, cx, cy in pixels
    clip: vec4<f32>,        // near, far, low-pass variance (px^2), unused
    tan_clamp: vec4<f32>,   // 1.3 tan(fov_x / 2), 1.3 tan(fov_y / 2), unused, unused
    background: vec4<f32>,  // rgb, unused
    size: vec4<u32>,        // width, height, tiles_x, tiles_y
    scene: vec4<u32>,       // splat count, has_mesh (0/1), intersection capacity, cameras in the batch
    batch: vec4<u32>,       // this camera's index in the batch, its first tile id, its first pixel, unused
    pad: array<vec4<u32>, 4>,  // to 256 bytes: the same buffer is a storage array and dynamic-offset uniforms
}

// One projected (camera, splat) pair, at `camera * splat count + splat`; radius 0 means culled.
struct Projected {
    xy_depth_opacity: vec4<f32>,  // mean2d (px), camera-space z, activated opacity
    conic_radius: vec4<f32>,      // inverse 2-D covariance (a, b, c), radius in px
    colour: vec4<f32>,            // rgb (SH evaluated for this camera), unused
}

struct KeyValue {
    key: u32,
    value: u32,
}

const WORKGROUP: u32 = 256u;
const CULLED: u32 = 0xffffffffu;

// Linear invocation index of a 1-D dispatch split over x and y (x holds at most 65535 workgroups).
fn linear_index(gid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return gid.x + gid.y * nwg.x * WORKGROUP;
}

// Indirect dispatch (x, y, z) of a 1-D kernel over `count` items (`gpu_util::groups_1d` on the host).
fn dispatch_1d(count: u32) -> vec3<u32> {
    let groups = (count + WORKGROUP - 1u) / WORKGROUP;
    return vec3<u32>(min(groups, 65535u), (groups + 65534u) / 65535u, 1u);
}

// Tile rectangle [min, max) covered by the box of half-size `extent` around `xy` (`types::tile_box`).
fn tile_box(xy: vec2<f32>, extent: vec2<f32>, tiles: vec2<u32>) -> vec4<u32> {
    let lo = vec2<u32>(clamp(floor((xy - extent) / f32(TILE)), vec2<f32>(0.0), vec2<f32>(tiles)));
    let hi = vec2<u32>(clamp(ceil((xy + extent) / f32(TILE)), vec2<f32>(0.0), vec2<f32>(tiles)));
    return vec4<u32>(lo, hi);
}

// Tiles a projected splat is listed in: those its 3-sigma square touches, cut to the bounding box of the ellipse
// where its alpha can reach ALPHA_MIN (d^T conic d <= 2 ln(opacity / ALPHA_MIN), widened by 1 % + 0.01 px against
// rounding), so dropping the other tiles changes no pixel. Mirrors `types::splat_tile_rect`.
fn splat_tile_rect(p: Projected, tiles: vec2<u32>) -> vec4<u32> {
    let xy = p.xy_depth_opacity.xy;
    let square = tile_box(xy, vec2<f32>(p.conic_radius.w), tiles);
    let conic = p.conic_radius.xyz;
    let q = 2.0 * log(max(p.xy_depth_opacity.w / ALPHA_MIN, 1.0));
    let det = conic.x * conic.z - conic.y * conic.y;
    let extent = sqrt(q * vec2<f32>(conic.z, conic.x) / det) * 1.01 + vec2<f32>(0.01);
    let ellipse = tile_box(xy, extent, tiles);
    let lo = max(square.xy, ellipse.xy);
    return vec4<u32>(lo, max(min(square.zw, ellipse.zw), lo));
}

fn tile_count(p: Projected, tiles: vec2<u32>) -> u32 {
    if p.conic_radius.w <= 0.0 {
        return 0u;
    }
    let rect = splat_tile_rect(p, tiles);
    return (rect.z - rect.x) * (rect.w - rect.y);
}

// One chunk of splat parameters (bindings of group 1 in the projection passes).
struct Chunk {
    offset: u32,     // index of the chunk's first splat in the scene
    count: u32,      // splats in this chunk
    sh_degree: u32,  // the active degree: renders and gradients evaluate SH up to it
    coeffs: u32,     // SH coefficients stored per colour channel, (stored degree + 1)^2
}

// Rotation matrix of a normalised quaternion q = (w, x, y, z).
fn quat_to_mat(q: vec4<f32>) -> mat3x3<f32> {
    let w = q.x;
    let x = q.y;
    let y = q.z;
    let z = q.w;
    return mat3x3<f32>(
        vec3<f32>(1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)),
        vec3<f32>(2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + w * x)),
        vec3<f32>(2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)),
    );
}
