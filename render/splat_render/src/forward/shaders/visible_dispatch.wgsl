// Stage 1b: after the visible pairs are compacted, the indirect dispatch (x, y, z) of the passes that run over them.

@group(0) @binding(0) var<storage, read> visible_count: array<u32>;
@group(0) @binding(1) var<storage, read_write> args: array<u32>;

@compute @workgroup_size(1)
fn main() {
    let a = dispatch_1d(visible_count[0]);
    args[0] = a.x;
    args[1] = a.y;
    args[2] = a.z;
}
