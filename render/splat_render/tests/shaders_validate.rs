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
    validate_all(&splat_render::forward::shader_sources(), 5);
}

#[test]
fn every_backward_shader_validates() {
    validate_all(&splat_render::backward::shader_sources(), 3);
}

#[test]
fn the_mesh_shader_validates() {
    validate("mesh", splat_render::mesh::shader_source());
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
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/src/forward/shaders");
    let mut files: Vec<String> = std::fs::read_dir(dir)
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
    files.sort();
    let mut named: Vec<String> = splat_render::forward::shader_sources()
        .into_iter()
        .map(|(n, _)| n.to_string())
        .collect();
    named.sort();
    assert_eq!(files, named);
}
