// Stage 5: one workgroup per TILE x TILE tile of each camera (workgroup z = the camera's entry in `cams`; the grid is
// the batch's largest tile grid, and a camera's workgroups past its own tiles return at once). Each invocation
// blends ROWS pixels of one tile column, TILE / ROWS rows apart, so every splat read from workgroup memory serves
// ROWS pixels (on CPU adapters those reads, not the arithmetic, bound the pass). Splats are loaded TILE * TILE at a
// time and blended front to back: alpha = min(ALPHA_MAX, o exp(power)), skipped below ALPHA_MIN, and a pixel stops
// before its transmittance would fall under T_MIN (constants from `types.rs`). An opaque mesh layer (colour,
// camera z) ends blending at its depth and takes the place of the background.

@group(0) @binding(0) var<storage, read> cams: array<Camera>;
@group(0) @binding(1) var<storage, read> projected: array<Projected>;
@group(0) @binding(2) var<storage, read> sorted: array<KeyValue>;
@group(0) @binding(3) var<storage, read> ranges: array<vec2<u32>>;
@group(0) @binding(4) var<storage, read_write> out_rgba: array<vec4<f32>>;
// expected depth, median depth (camera z; 0 where nothing was hit)
@group(0) @binding(5) var<storage, read_write> out_depth: array<vec2<f32>>;
// One layer per camera of the batch.
@group(0) @binding(6) var mesh_layer: texture_2d_array<f32>;
// Per pixel: 1 + the sorted index of the last splat blended (0: none), for the backward pass.
@group(0) @binding(7) var<storage, read_write> out_last: array<u32>;
@group(0) @binding(8) var<storage, read> isect_splat: array<u32>;

// ROWS (pixels per invocation) is prepended by the host: `forward::raster_rows`.
const THREADS: u32 = TILE * TILE / ROWS;
const BATCH: u32 = TILE * TILE;

var<workgroup> batch_xy_opacity: array<vec4<f32>, BATCH>;  // mean2d, depth, opacity
var<workgroup> batch_conic: array<vec4<f32>, BATCH>;
var<workgroup> batch_colour: array<vec4<f32>, BATCH>;
// Pixels of the tile that are done (outside the image, opaque, or behind the mesh).
var<workgroup> done_count: atomic<u32>;

// One pixel's blending state.
struct Pixel {
    centre: vec2<f32>,
    mesh: vec4<f32>,  // colour, camera z (w <= 0: no mesh, colour = background)
    t: f32,
    rgb: vec3<f32>,
    depth_sum: f32,
    median: f32,
    last: u32,
    done: bool,
}

// `px` after blending splat `j` of the batch (`index`: its 1-based position in the tile's list).
fn blend(px: Pixel, xyo: vec4<f32>, conic: vec3<f32>, index: u32, j: u32) -> Pixel {
    var p = px;
    if p.done {
        return p;
    }
    if p.mesh.w > 0.0 && xyo.z > p.mesh.w {
        p.done = true;
        return p;
    }
    let d = xyo.xy - p.centre;
    let power = -0.5 * (conic.x * d.x * d.x + conic.z * d.y * d.y) - conic.y * d.x * d.y;
    if power > 0.0 {
        return p;
    }
    let alpha = min(ALPHA_MAX, xyo.w * exp(power));
    if alpha < ALPHA_MIN {
        return p;
    }
    let next = p.t * (1.0 - alpha);
    if next < T_MIN {
        p.done = true;
        return p;
    }
    p.rgb += batch_colour[j].xyz * (alpha * p.t);
    p.last = index;
    p.depth_sum += xyo.z * (alpha * p.t);
    if p.t >= 0.5 && next < 0.5 {
        p.median = xyo.z;
    }
    p.t = next;
    return p;
}

@compute @workgroup_size(TILE, TILE / ROWS)
fn main(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(local_invocation_id) lid: vec3<u32>,
    @builtin(local_invocation_index) lindex: u32,
) {
    let cam = cams[wid.z];
    if wid.x >= cam.size.z || wid.y >= cam.size.w {
        return;
    }
    let width = cam.size.x;
    let height = cam.size.y;
    let tile = cam.batch.y + wid.y * cam.size.z + wid.x;
    let range = ranges[tile];

    var px: array<Pixel, ROWS>;
    var open = 0u;
    for (var q = 0u; q < ROWS; q++) {
        let pix = wid.xy * TILE + vec2<u32>(lid.x, lid.y + q * (TILE / ROWS));
        let inside = pix.x < width && pix.y < height;
        // Where the mesh layer is empty (w <= 0) the background stays behind the splats.
        var mesh = vec4<f32>(cam.background.xyz, -1.0);
        if inside && cam.scene.y != 0u {
            let layer = textureLoad(mesh_layer, vec2<i32>(pix), i32(cam.batch.x), 0);
            if layer.w > 0.0 {
                mesh = layer;
            }
        }
        px[q] = Pixel(vec2<f32>(pix) + vec2<f32>(0.5), mesh, 1.0, vec3<f32>(0.0), 0.0, 0.0, 0u, !inside);
        open += u32(inside);
    }
    if lindex == 0u {
        atomicStore(&done_count, 0u);
    }
    workgroupBarrier();
    atomicAdd(&done_count, ROWS - open);

    var start = range.x;
    loop {
        workgroupBarrier();
        if start >= range.y || workgroupUniformLoad(&done_count) >= TILE * TILE {
            break;
        }
        for (var m = 0u; m < ROWS; m++) {
            let slot = lindex + m * THREADS;
            let k = start + slot;
            if k < range.y {
                let p = projected[isect_splat[sorted[k].value]];
                batch_xy_opacity[slot] = p.xy_depth_opacity;
                batch_conic[slot] = p.conic_radius;
                batch_colour[slot] = p.colour;
            }
        }
        workgroupBarrier();
        let n = min(BATCH, range.y - start);
        for (var j = 0u; j < n && open > 0u; j++) {
            let xyo = batch_xy_opacity[j];
            let conic = batch_conic[j].xyz;
            var newly = 0u;
            for (var q = 0u; q < ROWS; q++) {
                let was_done = px[q].done;
                px[q] = blend(px[q], xyo, conic, start + j + 1u, j);
                newly += u32(px[q].done && !was_done);
            }
            if newly > 0u {
                open -= newly;
                atomicAdd(&done_count, newly);
            }
        }
        start += BATCH;
    }

    for (var q = 0u; q < ROWS; q++) {
        let pix = wid.xy * TILE + vec2<u32>(lid.x, lid.y + q * (TILE / ROWS));
        if pix.x >= width || pix.y >= height {
            continue;
        }
        let p = px[q];
        var alpha = 1.0 - p.t;
        var depth = 0.0;
        var median = p.median;
        if p.mesh.w > 0.0 {
            if p.t >= 0.5 {
                median = p.mesh.w;
            }
            depth = p.depth_sum + p.t * p.mesh.w;
            alpha = 1.0;
        } else if alpha > 1e-6 {
            depth = p.depth_sum / alpha;
        }
        let idx = cam.batch.z + pix.y * width + pix.x;
        out_rgba[idx] = vec4<f32>(p.rgb + p.t * p.mesh.xyz, alpha);
        out_depth[idx] = vec2<f32>(depth, median);
        out_last[idx] = p.last;
    }
}
