//! Fuzz the COLMAP binary readers: any bytes must give a model or a typed error, never a panic or a huge
//! allocation. Run with `cargo +nightly fuzz run binary_reader` from `recon/sparse_model`.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let p = Path::new("fuzz.bin");
    let _ = sparse_model::read_cameras_bin(p, data);
    let _ = sparse_model::read_images_bin(p, data);
    let _ = sparse_model::read_points3d_bin(p, data);
});
