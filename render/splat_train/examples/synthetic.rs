//! Train the synthetic ring scene and print the bench figures: `cargo run --release -p splat_train --example
//! synthetic -- [SIZE] [STEPS]`.
fn main() {
    let mut args = std::env::args().skip(1);
    let size = args.next().and_then(|s| s.parse().ok()).unwrap_or(128);
    let steps = args.next().and_then(|s| s.parse().ok()).unwrap_or(600);
    let ctx = splat_render::GpuContext::new().expect("a wgpu adapter");
    let b = splat_train::bench::synthetic_run(splat_train::Device::Gpu(&ctx), size, steps, 0)
        .expect("training");
    println!("{}", serde_json::to_string(&b).expect("json"));
}
