// Stage 5: one workgroup per 16x16 tile, one invocation per pixel. Splats are loaded 256 at a time into workgroup
// memory and blended front to back: alpha = min(0.99, o exp(power)), skipped below 1/255, and a pixel stops before
// its transmittance would fall under 1e-4. An opaque mesh layer (colour, camera z) ends blending at its depth and
// takes the place of the background.

@group(0) @binding(0) var<uniform> cam: Camera;
@group(0) @binding(1) var<storage, read> projected: array<Projected>;
@group(0) @binding(2) var<storage, read> sorted: array<KeyValue>;
@group(0) @binding(3) var<storage, read> ranges: array<vec2<u32>>;
@group(0) @binding(4) var<storage, read_write> out_rgba: array<vec4<f32>>;
// expected depth, median depth (camera z; 0 where nothing was hit)
@group(0) @binding(5) var<storage, read_write> out_depth: array<vec2<f32>>;
@group(0) @binding(6) var mesh_layer: texture_2d<f32>;
// Per pixel: 1 + the sorted index of the last splat blended (0: none), for the backward pass.
@group(0) @binding(7) var<storage, read_write> out_last: array<u32>;
@group(0) @binding(8) var<storage, read> isect_splat: array<u32>;

var<workgroup> batch_xy_opacity: array<vec4<f32>, 256>;  // mean2d, depth, opacity
var<workgroup> batch_conic: array<vec4<f32>, 256>;
var<workgroup> batch_colour: array<vec4<f32>, 256>;
var<workgroup> done_count: atomic<u32>;

@compute @workgroup_size(16, 16)
fn main(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(local_invocation_id) lid: vec3<u32>,
    @builtin(local_invocation_index) lindex: u32,
) {
    let width = cam.size.x;
    let height = cam.size.y;
    let pix = wid.xy * TILE + lid.xy;
    let inside = pix.x < width && pix.y < height;
    let centre = vec2<f32>(pix) + vec2<f32>(0.5);
    let tile = wid.y * cam.size.z + wid.x;
    let range = ranges[tile];

    // Where the mesh layer is empty (w <= 0) the background stays behind the splats.
    var mesh = vec4<f32>(cam.background.xyz, -1.0);
    if inside && cam.scene.y != 0u {
        let layer = textureLoad(mesh_layer, vec2<i32>(pix), 0);
        if layer.w > 0.0 {
            mesh = layer;
        }
    }
    let has_mesh = mesh.w > 0.0;

    var t = 1.0;
    var rgb = vec3<f32>(0.0);
    var depth_sum = 0.0;
    var median = 0.0;
    var done = !inside;
    var last = 0u;
    if lindex == 0u {
        atomicStore(&done_count, 0u);
    }
    workgroupBarrier();
    if done {
        atomicAdd(&done_count, 1u);
    }

    var start = range.x;
    loop {
        workgroupBarrier();
        if start >= range.y || workgroupUniformLoad(&done_count) >= 256u {
            break;
        }
        let k = start + lindex;
        if k < range.y {
            let p = projected[isect_splat[sorted[k].value]];
            batch_xy_opacity[lindex] = p.xy_depth_opacity;
            batch_conic[lindex] = p.conic_radius;
            batch_colour[lindex] = p.colour;
        }
        workgroupBarrier();
        let n = min(256u, range.y - start);
        for (var j = 0u; j < n && !done; j++) {
            let xyo = batch_xy_opacity[j];
            if has_mesh && xyo.z > mesh.w {
                done = true;
                atomicAdd(&done_count, 1u);
                break;
            }
            let conic = batch_conic[j].xyz;
            let d = xyo.xy - centre;
            let power = -0.5 * (conic.x * d.x * d.x + conic.z * d.y * d.y) - conic.y * d.x * d.y;
            if power > 0.0 {
                continue;
            }
            let alpha = min(0.99, xyo.w * exp(power));
            if alpha < 1.0 / 255.0 {
                continue;
            }
            let next = t * (1.0 - alpha);
            if next < 1e-4 {
                done = true;
                atomicAdd(&done_count, 1u);
                break;
            }
            rgb += batch_colour[j].xyz * (alpha * t);
            last = start + j + 1u;
            depth_sum += xyo.z * (alpha * t);
            if t >= 0.5 && next < 0.5 {
                median = xyo.z;
            }
            t = next;
        }
        start += 256u;
    }

    if inside {
        var alpha = 1.0 - t;
        var depth = 0.0;
        if has_mesh {
            if t >= 0.5 {
                median = mesh.w;
            }
            depth = depth_sum + t * mesh.w;
            alpha = 1.0;
        } else if alpha > 1e-6 {
            depth = depth_sum / alpha;
        }
        let idx = pix.y * width + pix.x;
        out_rgba[idx] = vec4<f32>(rgb + t * mesh.xyz, alpha);
        out_depth[idx] = vec2<f32>(depth, median);
        out_last[idx] = last;
    }
}
