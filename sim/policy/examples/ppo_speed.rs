#![allow(unsafe_code)]
//! `cargo run -p policy --example ppo_speed [SCENARIO] [ENVS]`: the confrontation bench row alone.
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let scenario = args.get(1).map(String::as_str).unwrap_or("fission_fusion");
    let envs = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(16);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .unwrap();
    // SAFETY: no other thread reads the environment yet (the pool's threads do not).
    unsafe { std::env::set_var("RAYON_NUM_THREADS", "1") };
    let b = policy::bench::confrontation(scenario, envs, 3).unwrap();
    println!("{}", serde_json::to_string(&b).unwrap());
}
