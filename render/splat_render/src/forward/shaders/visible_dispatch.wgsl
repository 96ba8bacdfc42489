// Stage 1b: after the visible pairs are compacted, the indirect dispatch (x, y, z) of the passes that run over them.

@group(0) @binding(0) var<storage, read> visible_count: array<u32>;
@group(0) @binding(1) var<storage, read_write> args: array<u32>;

@compute @workgroup_size(1)
fn main() {
    let groups = (visible_count[0] + WORKGROUP - 1u) / WORKGROUP;
    args[0] = min(groups, 65535u);
    args[1] = (groups + 65534u) / 65535u;
    args[2] = 1u;
}
