// Backward of stage 5 for one camera: per tile, walk each pixel's blended splats back to front from its last
// contributor, recovering T_i = T_{i+1} / (1 - alpha_i), and write each intersection's gradient
// (dL/d mean2d, conic, opacity, colour) to its slot. One invocation per tile row (16 pixels), so the sum over a
// tile's pixels is a fixed-order loop plus a fixed-order sum over rows: deterministic, no atomics.

@group(0) @binding(0) var<uniform> cam: Camera;
@group(0) @binding(1) var<storage, read> projected: array<Projected>;
@group(0) @binding(2) var<storage, read> sorted: array<KeyValue>;
@group(0) @binding(3) var<storage, read> ranges: array<vec2<u32>>;
@group(0) @binding(4) var<storage, read> isect_splat: array<u32>;
@group(0) @binding(5) var<storage, read> out_rgba: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read> out_last: array<u32>;
@group(0) @binding(7) var<storage, read> dl_drgb: array<vec4<f32>>;
// Per intersection slot: (d mean2d.xy, d conic.a, d conic.b), (d conic.c, d opacity, 0, 0), (d colour.rgb, 0).
@group(0) @binding(8) var<storage, read_write> grad_isect: array<vec4<f32>>;

const BATCH: u32 = 16u;

var<workgroup> b_xyo: array<vec4<f32>, 16>;
var<workgroup> b_conic: array<vec4<f32>, 16>;
var<workgroup> b_colour: array<vec4<f32>, 16>;
var<workgroup> partial: array<array<vec4<f32>, 48>, 16>;  // [batch splat][row * 3 + part]

@compute @workgroup_size(16)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) row: u32) {
    let width = cam.size.x;
    let height = cam.size.y;
    let tile = wid.y * cam.size.z + wid.x;
    let range = ranges[tile];
    let py = wid.y * TILE + row;
    let bg = cam.background.xyz;

    // The row's pixel states, back to front.
    var t: array<f32, 16>;
    var behind: array<vec3<f32>, 16>;
    var last: array<u32, 16>;
    var dl: array<vec3<f32>, 16>;
    for (var i = 0u; i < TILE; i++) {
        let px = wid.x * TILE + i;
        last[i] = 0u;
        t[i] = 1.0;
        behind[i] = vec3<f32>(0.0);
        dl[i] = vec3<f32>(0.0);
        if px < width && py < height {
            let idx = py * width + px;
            last[i] = out_last[idx];
            t[i] = 1.0 - out_rgba[idx].w;
            behind[i] = bg * t[i];
            dl[i] = dl_drgb[idx].xyz;
        }
    }

    var end = range.y;
    loop {
        if end <= range.x {
            break;
        }
        let begin = max(range.x, select(0u, end - BATCH, end >= BATCH));
        let n = end - begin;
        // Load: batch entry j is sorted index end - 1 - j (back to front).
        if row < n {
            let p = projected[isect_splat[sorted[end - 1u - row].value]];
            b_xyo[row] = p.xy_depth_opacity;
            b_conic[row] = p.conic_radius;
            b_colour[row] = p.colour;
        }
        workgroupBarrier();
        for (var j = 0u; j < n; j++) {
            let k = end - 1u - j;
            let xyo = b_xyo[j];
            let conic = b_conic[j].xyz;
            let colour = b_colour[j].xyz;
            var g_mean = vec2<f32>(0.0);
            var g_conic = vec3<f32>(0.0);
            var g_opacity = 0.0;
            var g_colour = vec3<f32>(0.0);
            for (var i = 0u; i < TILE; i++) {
                if k >= last[i] {
                    continue;
                }
                let centre = vec2<f32>(f32(wid.x * TILE + i) + 0.5, f32(py) + 0.5);
                let d = xyo.xy - centre;
                let power = -0.5 * (conic.x * d.x * d.x + conic.z * d.y * d.y) - conic.y * d.x * d.y;
                if power > 0.0 {
                    continue;
                }
                let gauss = exp(power);
                let alpha = min(ALPHA_MAX, xyo.w * gauss);
                if alpha < ALPHA_MIN {
                    continue;
                }
                let ti = t[i] / (1.0 - alpha);
                t[i] = ti;
                g_colour += dl[i] * (alpha * ti);
                let d_alpha = dot(dl[i], colour * ti - behind[i] / (1.0 - alpha));
                behind[i] += colour * (alpha * ti);
                if xyo.w * gauss > ALPHA_MAX {
                    continue;
                }
                g_opacity += d_alpha * gauss;
                let d_power = d_alpha * alpha;
                g_mean += d_power * vec2<f32>(-(conic.x * d.x + conic.y * d.y), -(conic.y * d.x + conic.z * d.y));
                g_conic += d_power * vec3<f32>(-0.5 * d.x * d.x, -d.x * d.y, -0.5 * d.y * d.y);
            }
            partial[j][row * 3u] = vec4<f32>(g_mean, g_conic.x, g_conic.y);
            partial[j][row * 3u + 1u] = vec4<f32>(g_conic.z, g_opacity, 0.0, 0.0);
            partial[j][row * 3u + 2u] = vec4<f32>(g_colour, 0.0);
        }
        workgroupBarrier();
        if row < n {
            var s0 = vec4<f32>(0.0);
            var s1 = vec4<f32>(0.0);
            var s2 = vec4<f32>(0.0);
            for (var r = 0u; r < TILE; r++) {
                s0 += partial[row][r * 3u];
                s1 += partial[row][r * 3u + 1u];
                s2 += partial[row][r * 3u + 2u];
            }
            let slot = sorted[end - 1u - row].value;
            grad_isect[slot * 3u] = s0;
            grad_isect[slot * 3u + 1u] = s1;
            grad_isect[slot * 3u + 2u] = s2;
        }
        workgroupBarrier();
        end = begin;
    }
}
