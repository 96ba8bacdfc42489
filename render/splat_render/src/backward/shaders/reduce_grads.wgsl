// Sum each splat's per-intersection gradients (its slots are contiguous, from its prefix-sum offset) in a fixed
// order, giving per-splat dL/d(mean2d, conic, opacity, colour). Runs over the visible splats of a one-camera render
// (pair = splat); culled splats keep the zeros their buffer starts with.

@group(0) @binding(0) var<uniform> cam: Camera;
@group(0) @binding(1) var<storage, read> sorted_by_depth: array<KeyValue>;
@group(0) @binding(2) var<storage, read> tile_counts: array<u32>;
@group(0) @binding(3) var<storage, read> tile_offsets: array<u32>;
@group(0) @binding(4) var<storage, read> grad_isect: array<vec4<f32>>;
// Per splat id, the three vec4s of `grad_isect`'s layout.
@group(0) @binding(5) var<storage, read_write> grad2d: array<vec4<f32>>;
// [0] visible splats
@group(0) @binding(6) var<storage, read> visible_count: array<u32>;

@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    if i >= visible_count[0] {
        return;
    }
    let splat = sorted_by_depth[i].value;
    var s0 = vec4<f32>(0.0);
    var s1 = vec4<f32>(0.0);
    var s2 = vec4<f32>(0.0);
    let start = tile_offsets[i];
    let end = min(start + tile_counts[i], cam.scene.z);
    for (var k = start; k < end; k++) {
        s0 += grad_isect[k * 3u];
        s1 += grad_isect[k * 3u + 1u];
        s2 += grad_isect[k * 3u + 2u];
    }
    grad2d[splat * 3u] = s0;
    grad2d[splat * 3u + 1u] = s1;
    grad2d[splat * 3u + 2u] = s2;
}
