// Stage 4: [start, end) of each tile's run in the tile-sorted intersection list (tiles of the whole batch).

@group(0) @binding(0) var<storage, read> cams: array<Camera>;
@group(0) @binding(1) var<storage, read> sorted: array<KeyValue>;
@group(0) @binding(2) var<storage, read> totals: array<u32>;
@group(0) @binding(3) var<storage, read_write> ranges: array<vec2<u32>>;

@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    let n = min(totals[0], cams[0].scene.z);
    if i >= n {
        return;
    }
    let tile = sorted[i].key;
    if i == 0u || sorted[i - 1u].key != tile {
        ranges[tile].x = i;
    }
    if i == n - 1u || sorted[i + 1u].key != tile {
        ranges[tile].y = i + 1u;
    }
}
