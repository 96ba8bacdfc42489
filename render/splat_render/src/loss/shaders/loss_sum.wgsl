// The loss's sums: one workgroup adds every pixel's `terms` in a fixed order (each invocation a strided run, then a
// tree over the workgroup), so the same image gives the same bits every time (no atomics).

@group(0) @binding(0) var<uniform> params: LossParams;
@group(0) @binding(1) var<storage, read> terms: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read_write> sums: array<vec4<f32>>;

const LANES: u32 = 256u;
var<workgroup> lane: array<vec4<f32>, LANES>;

@compute @workgroup_size(256)
fn main(@builtin(local_invocation_index) i: u32) {
    let n = params.width * params.height;
    var s = vec4<f32>(0.0);
    for (var p = i; p < n; p += LANES) {
        s += terms[p];
    }
    lane[i] = s;
    workgroupBarrier();
    for (var half = LANES / 2u; half > 0u; half /= 2u) {
        if i < half {
            lane[i] += lane[i + half];
        }
        workgroupBarrier();
    }
    if i == 0u {
        sums[0] = lane[0];
    }
}
