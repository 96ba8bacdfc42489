//! naga parses and validates every WGSL shader on the CPU (no adapter needed).

fn validate(name: &str, source: &str) {
    let module = naga::front::wgsl::parse_str(source)
        .unwrap_or_else(|e| panic!("{name}.wgsl does not parse:\n{}", e.emit_to_string(source)));
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::empty(),
    )
    .validate(&module)
    .unwrap_or_else(|e| {
        panic!(
            "{name}.wgsl does not validate:\n{}",
            e.emit_to_string(source)
        )
    });
}

fn validate_all(sources: &[(&str, String)], expected: usize) {
    assert_eq!(sources.len(), expected);
    for (name, source) in sources {
        validate(name, source);
    }
}

#[test]
fn every_forward_shader_validates() {
    validate_all(&splat_render::forward::shader_sources(), 6);
    // The rasteriser as a GPU runs it (one pixel per invocation) and other divisors of the tile side.
    for rows in [1, 2, 16] {
        validate_all(&splat_render::forward::shader_sources_for(rows), 6);
    }
}

#[test]
fn every_backward_shader_validates() {
    validate_all(&splat_render::backward::shader_sources(), 3);
}

#[test]
fn every_loss_shader_validates() {
    validate_all(&splat_render::loss::shader_sources(), 5);
}

#[test]
fn the_optimiser_shader_validates() {
    validate_all(&splat_render::optim::shader_sources(), 2);
}

#[test]
fn the_mesh_shader_validates() {
    validate("mesh", &splat_render::mesh::shader_source());
}

#[test]
fn every_wgsl_file_is_covered() {
    // A new shader file must be added to `shader_sources` (and so to this test).
    let files = |dir: &str| -> Vec<String> {
        let mut f: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| {
                e.unwrap()
                    .file_name()
                    .to_string_lossy()
                    .trim_end_matches(".wgsl")
                    .to_string()
            })
            .filter(|n| n != "common")
            .collect();
        f.sort();
        f
    };
    let named = |v: Vec<(&str, String)>| -> Vec<String> {
        let mut n: Vec<String> = v.into_iter().map(|(n, _)| n.to_string()).collect();
        n.sort();
        n
    };
    assert_eq!(
        files(concat!(env!("CARGO_MANIFEST_DIR"), "/src/backward/shaders")),
        named(splat_render::backward::shader_sources())
    );
    assert_eq!(
        files(concat!(env!("CARGO_MANIFEST_DIR"), "/src/forward/shaders")),
        named(splat_render::forward::shader_sources())
    );
    assert_eq!(
        files(concat!(env!("CARGO_MANIFEST_DIR"), "/src/loss/shaders")),
        named(splat_render::loss::shader_sources())
    );
    assert_eq!(
        files(concat!(env!("CARGO_MANIFEST_DIR"), "/src/optim/shaders")),
        named(splat_render::optim::shader_sources())
    );
}

/// Size and field offsets of WGSL struct `name` as naga lays it out (uniform/storage layout rules).
fn wgsl_layout(source: &str, name: &str) -> (u32, Vec<(String, u32)>) {
    let module = naga::front::wgsl::parse_str(source).expect("parses");
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).expect("layout");
    let (handle, ty) = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("no struct {name} in the WGSL"));
    let naga::TypeInner::Struct { members, .. } = &ty.inner else {
        panic!("{name} is not a struct");
    };
    let fields = members
        .iter()
        .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
        .collect();
    (layouter[handle].size, fields)
}

/// A Rust mirror's size and `(field, offset)` list equal the WGSL struct's.
macro_rules! assert_mirrors {
    ($source:expr, $wgsl:literal, $rust:ty, [$($field:ident),+ $(,)?]) => {{
        let (size, fields) = wgsl_layout($source, $wgsl);
        let rust: Vec<(String, u32)> =
            vec![$((stringify!($field).to_string(), std::mem::offset_of!($rust, $field) as u32)),+];
        assert_eq!(fields, rust, "{} vs {}: field offsets", $wgsl, stringify!($rust));
        assert_eq!(size as usize, size_of::<$rust>(), "{} vs {}: size", $wgsl, stringify!($rust));
    }};
}

#[test]
fn rust_mirrors_match_naga_layouts_of_the_wgsl_structs() {
    use splat_render::gpu_types::{CameraUniform, ChunkUniform, ProjectedGpu};
    let sources = splat_render::forward::shader_sources();
    let project = &sources.iter().find(|(n, _)| *n == "project").unwrap().1;
    assert_mirrors!(
        project,
        "Camera",
        CameraUniform,
        [
            view, centre, focal, clip, tan_clamp, background, size, scene, batch, pad
        ]
    );
    assert_mirrors!(
        project,
        "Projected",
        ProjectedGpu,
        [xy_depth_opacity, conic_radius, colour]
    );
    assert_mirrors!(
        project,
        "Chunk",
        ChunkUniform,
        [offset, count, sh_degree, coeffs]
    );
    assert_mirrors!(project, "KeyValue", lampshade::KeyValue, [key, value]);
    let loss = splat_render::loss::shader_sources();
    assert_mirrors!(
        loss[0].1.as_str(),
        "LossParams",
        splat_render::loss::LossParams,
        [width, height, lambda, pad]
    );
    let optim = splat_render::optim::shader_sources();
    assert_mirrors!(
        optim[0].1.as_str(),
        "OptimStep",
        splat_render::gpu_types::OptimStepUniform,
        [
            lr_position,
            lr_opacity,
            lr_scale,
            lr_rotation,
            lr_sh0,
            lr_sh_rest,
            beta1,
            beta2,
            epsilon,
            bias1,
            bias2,
            opacity_reg,
            scale_reg,
            count,
            noise_scale,
            accumulate,
            sh_active,
            pad0,
            pad1,
            pad2
        ]
    );
    // The mesh shader reads the same camera struct.
    assert_mirrors!(
        splat_render::mesh::shader_source().as_str(),
        "Camera",
        CameraUniform,
        [
            view, centre, focal, clip, tan_clamp, background, size, scene, batch, pad
        ]
    );
}

#[test]
fn the_generated_constants_are_the_rust_ones() {
    let c = splat_render::types::wgsl_constants();
    assert!(c.contains(&format!(
        "const TILE: u32 = {}u;",
        splat_render::types::TILE
    )));
    assert!(c.contains("const ALPHA_MAX: f32 = 0.99;"), "{c}");
    assert!(c.contains("const T_MIN: f32 = 0.0001;"), "{c}");
}
