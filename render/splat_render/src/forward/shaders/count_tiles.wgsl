// Stage 2a: tiles touched by each visible (camera, splat) pair, in depth order (the input of the exclusive prefix
// sum). Dispatched indirectly over the visible pairs.

@group(0) @binding(0) var<storage, read> cams: array<Camera>;
@group(0) @binding(1) var<storage, read> projected: array<Projected>;
@group(0) @binding(2) var<storage, read> sorted_by_depth: array<KeyValue>;
@group(0) @binding(3) var<storage, read_write> tile_counts: array<u32>;
// [0] visible pairs
@group(0) @binding(4) var<storage, read> visible_count: array<u32>;

@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    if i >= visible_count[0] {
        return;
    }
    let pair = sorted_by_depth[i].value;
    let cam = cams[pair / cams[0].scene.x];
    tile_counts[i] = tile_count(projected[pair], cam.size.zw);
}
