// Opaque triangle meshes drawn into the mesh layer that the splat rasteriser depth-tests against: rgb = shaded
// colour, a = camera-space z (the clear value -1 means "no mesh here"). Uses the splat passes' `Camera` uniform
// (`common.wgsl`, prepended with the constants).
// Clip space is wgpu's, reversed-Z with an infinite far plane (z_ndc = near / z), so the depth test is `Greater`.

@group(0) @binding(0) var<uniform> cam: Camera;

struct VertexIn {
    @location(0) position: vec3<f32>,  // scene frame
    @location(1) normal: vec3<f32>,
    @location(2) colour: vec3<f32>,
}

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) colour: vec3<f32>,
    @location(3) z: f32,
}

@vertex
fn vs_main(v: VertexIn) -> VertexOut {
    let p = (cam.view * vec4<f32>(v.position, 1.0)).xyz;
    let u = cam.focal.x * p.x + cam.focal.z * p.z;
    let w = cam.focal.y * p.y + cam.focal.w * p.z;
    var out: VertexOut;
    out.clip = vec4<f32>(
        2.0 * u / f32(cam.size.x) - p.z,
        p.z - 2.0 * w / f32(cam.size.y),
        cam.clip.x,
        p.z,
    );
    out.world = v.position;
    out.normal = v.normal;
    out.colour = v.colour;
    out.z = p.z;
    return out;
}

@fragment
fn fs_main(f: VertexOut) -> @location(0) vec4<f32> {
    // Head-light shading: ambient plus the cosine to the viewing ray, two-sided.
    let ray = normalize(f.world - cam.centre.xyz);
    let n = normalize(f.normal);
    let shade = MESH_AMBIENT + (1.0 - MESH_AMBIENT) * abs(dot(n, ray));
    return vec4<f32>(f.colour * shade, f.z);
}
