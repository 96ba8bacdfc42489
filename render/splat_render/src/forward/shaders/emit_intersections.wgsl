// Stage 2b: one (tile id, slot) intersection per covered tile, written in depth order at the splat's
// exclusive-prefix offset, so a stable sort by tile keeps depth order inside each tile. Also writes the total
// intersection count (the counted sort's length, clamped to the capacity by the sort) and the indirect dispatch
// of the tile-range pass.

@group(0) @binding(0) var<uniform> cam: Camera;
@group(0) @binding(1) var<storage, read> projected: array<Projected>;
@group(0) @binding(2) var<storage, read> sorted_by_depth: array<KeyValue>;
@group(0) @binding(3) var<storage, read> tile_counts: array<u32>;
@group(0) @binding(4) var<storage, read> tile_offsets: array<u32>;
@group(0) @binding(5) var<storage, read_write> intersections: array<KeyValue>;
// [0] total intersections (may exceed capacity: the host then grows the buffers and renders again),
// [1..4] indirect dispatch (x, y, z) for the range pass.
@group(0) @binding(6) var<storage, read_write> totals: array<u32>;
// The splat of each intersection slot; the tile sort carries the slot, so the backward pass can write
// per-intersection gradients where each splat's slots are contiguous.
@group(0) @binding(7) var<storage, read_write> isect_splat: array<u32>;

@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    let n = cam.scene.x;
    if i >= n {
        return;
    }
    if i == n - 1u {
        let total = tile_offsets[i] + tile_counts[i];
        totals[0] = total;
        let groups = (min(total, cam.scene.z) + WORKGROUP - 1u) / WORKGROUP;
        totals[1] = min(groups, 65535u);
        totals[2] = (groups + 65534u) / 65535u;
        totals[3] = 1u;
    }
    let count = tile_counts[i];
    if count == 0u {
        return;
    }
    let splat = sorted_by_depth[i].value;
    let p = projected[splat];
    let rect = tile_rect(p.xy_depth_opacity.xy, p.conic_radius.w, cam.size.zw);
    var k = tile_offsets[i];
    let capacity = cam.scene.z;
    for (var ty = rect.y; ty < rect.w; ty++) {
        for (var tx = rect.x; tx < rect.z; tx++) {
            if k < capacity {
                intersections[k] = KeyValue(ty * cam.size.z + tx, k);
                isect_splat[k] = splat;
            }
            k++;
        }
    }
}
