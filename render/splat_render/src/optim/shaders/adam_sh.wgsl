// The GPU-resident optimiser step's SH part for one parameter chunk: the SH values up to the active degree, side
// by side across a workgroup's invocations, Adam with coefficient 0 at lr_sh0 and the rest at lr_sh_rest, and a
// non-finite result reported as group 4 of its splat. Coefficients above the active degree have zero gradient and
// zero moments (Adam would leave them as they are), so they are skipped. `adam_step.wgsl` does the rest.

// Each invocation takes PER_THREAD values, a workgroup's invocations side by side (on CPU adapters every
// workgroup costs a fixed overhead, so few large ones are faster).
const PER_THREAD: u32 = 32u;

@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let t = linear_index(gid, nwg);
    let per_splat = chunk.coeffs * 3u;
    let total = chunk.count * step.sh_active;
    let first = (t / 256u) * 256u * PER_THREAD + t % 256u;
    for (var k = 0u; k < PER_THREAD; k++) {
        let a = first + k * 256u;
        if a >= total {
            return;
        }
        let splat = a / step.sh_active;
        let within = a % step.sh_active;
        let j = splat * per_splat + within;
        let lr = select(step.lr_sh_rest, step.lr_sh0, within < 3u);
        let r = adam1(sh[j], sh_moments[j], g_sh[j], lr);
        sh[j] = r.x;
        sh_moments[j] = r.yz;
        if !(abs(r.x) <= 3.4028235e38) {
            atomicMin(&bad, (chunk.offset + splat) * 8u + 4u);
        }
    }
}
