// Stage 2b: one (tile id, slot) intersection per tile a visible pair covers, written in depth order at the pair's
// exclusive-prefix offset, so a stable sort by tile keeps depth order inside each tile. Tile ids run over the whole
// batch (each camera's start at its `batch.y`). Also writes the total intersection count (the counted sort's
// length, clamped to the capacity by the sort) and the indirect dispatch of the tile-range pass.

@group(0) @binding(0) var<storage, read> cams: array<Camera>;
@group(0) @binding(1) var<storage, read> projected: array<Projected>;
@group(0) @binding(2) var<storage, read> sorted_by_depth: array<KeyValue>;
@group(0) @binding(3) var<storage, read> tile_counts: array<u32>;
@group(0) @binding(4) var<storage, read> tile_offsets: array<u32>;
@group(0) @binding(5) var<storage, read_write> intersections: array<KeyValue>;
// [0] total intersections (may exceed capacity: the host then grows the buffers and renders again),
// [1..4] indirect dispatch (x, y, z) for the range pass.
@group(0) @binding(6) var<storage, read_write> totals: array<u32>;
// The (camera, splat) pair of each intersection slot; the tile sort carries the slot, so the backward pass can
// write per-intersection gradients where each splat's slots are contiguous.
@group(0) @binding(7) var<storage, read_write> isect_splat: array<u32>;
// [0] visible pairs
@group(0) @binding(8) var<storage, read> visible_count: array<u32>;

@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    let n = visible_count[0];
    let capacity = cams[0].scene.z;
    if i >= n {
        return;
    }
    if i == n - 1u {
        let total = tile_offsets[i] + tile_counts[i];
        totals[0] = total;
        let args = dispatch_1d(min(total, capacity));
        totals[1] = args.x;
        totals[2] = args.y;
        totals[3] = args.z;
    }
    let count = tile_counts[i];
    if count == 0u {
        return;
    }
    let pair = sorted_by_depth[i].value;
    let cam = cams[pair / cams[0].scene.x];
    let p = projected[pair];
    let rect = splat_tile_rect(p, cam.size.zw);
    var k = tile_offsets[i];
    for (var ty = rect.y; ty < rect.w; ty++) {
        for (var tx = rect.x; tx < rect.z; tx++) {
            if k < capacity {
                intersections[k] = KeyValue(cam.batch.y + ty * cam.size.z + tx, k);
                isect_splat[k] = pair;
            }
            k++;
        }
    }
}
