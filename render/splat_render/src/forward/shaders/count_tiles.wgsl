// Stage 2a: tiles touched by each splat, in depth order (the input of the exclusive prefix sum).

@group(0) @binding(0) var<uniform> cam: Camera;
@group(0) @binding(1) var<storage, read> projected: array<Projected>;
@group(0) @binding(2) var<storage, read> sorted_by_depth: array<KeyValue>;
@group(0) @binding(3) var<storage, read_write> tile_counts: array<u32>;

@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    if i >= cam.scene.x {
        return;
    }
    let entry = sorted_by_depth[i];
    var n = 0u;
    if entry.key != CULLED {
        n = tile_count(projected[entry.value], cam.size.zw);
    }
    tile_counts[i] = n;
}
