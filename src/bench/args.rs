//! The flags of `swarmtwin bench`, shared by every stage's benchmark.

#[derive(clap::Args, Clone)]
pub struct Args {
    /// Which stage: sim | render | train | mesh | rpc | ppo | perception | python | sweep.
    pub stage: String,
    /// Print one JSON object per measurement (otherwise a table).
    #[arg(long)]
    pub json: bool,
    /// UAV counts to measure (sim).
    #[arg(long, value_delimiter = ',', default_values_t = [20usize, 1_000, 10_000, 100_000])]
    pub sizes: Vec<usize>,
    /// Splat counts to measure (render).
    #[arg(long, value_delimiter = ',', default_values_t = [10_000usize, 100_000, 1_000_000])]
    pub splats: Vec<usize>,
    /// Frame sizes WxH (render); 256x144 renders a batch of --cameras cameras, the others one camera.
    #[arg(long, value_delimiter = ',', default_values_t = ["256x144".to_string(), "640x480".into(), "1920x1080".into()])]
    pub resolutions: Vec<String>,
    /// Cameras per batch at 256x144 (render).
    #[arg(long, default_value_t = 20)]
    pub cameras: usize,
    /// Training steps for the synthetic scene (train).
    #[arg(long, default_value_t = 600)]
    pub synthetic_steps: u32,
    /// Training steps on the banana photos (train; 0 skips it).
    #[arg(long, default_value_t = 1000)]
    pub banana_steps: u32,
    /// Also train the banana photos from our own reconstruction (train).
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub banana_ours: bool,
    /// Drone surveys to reconstruct and train at each of --presets (train): brighton (18 photos, shipped in
    /// `datasets/`) and caliterra (75 photos, `../shared/datasets`, reconstructed at 800 px); `none` for neither.
    #[arg(long, value_delimiter = ',', default_values_t = ["brighton".to_string(), "caliterra".into()])]
    pub surveys: Vec<String>,
    /// Training presets each survey is trained at, on one reconstruction (train): demo, default, quality.
    #[arg(long, value_delimiter = ',', default_values_t = ["demo".to_string(), "default".into(), "quality".into()])]
    pub presets: Vec<String>,
    /// Seed of the survey rows' training (train).
    #[arg(long, default_value_t = 0)]
    pub survey_seed: u64,
    /// The site whose collision mesh is measured (mesh) or whose splats the cameras render (perception, and the last
    /// row of render); default: the
    /// demo's site.
    #[arg(long, default_value = "out/demo/site")]
    pub site: std::path::PathBuf,
    /// Random rays to cast (mesh).
    #[arg(long, default_value_t = 1_000_000)]
    pub rays: usize,
    /// Threads for the ray casts (mesh).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Concurrent clients (rpc).
    #[arg(long, value_delimiter = ',', default_values_t = [1usize, 16, 64])]
    pub clients: Vec<usize>,
    /// Parallel environment counts to time (ppo).
    #[arg(long, value_delimiter = ',', default_values_t = [16usize, 64])]
    pub envs: Vec<usize>,
    /// Scenarios whose confrontation environment is timed (ppo).
    #[arg(long, value_delimiter = ',', default_values_t = ["fission_fusion".to_string()])]
    pub scenarios: Vec<String>,
    /// Timed training iterations per row (ppo), after one warm-up iteration.
    #[arg(long, default_value_t = 3)]
    pub iterations: usize,
    /// Start pools of the confrontation environment to time (ppo): 0 re-flies every approach; a pool is filled
    /// before the timed iterations (its fill time is reported apart).
    #[arg(long, value_delimiter = ',', default_values_t = [0u64, 1024])]
    pub start_pools: Vec<u64>,
    /// Training autopilot steps (s) to time besides the scenario's own (ppo), e.g. 0.1.
    #[arg(long, value_delimiter = ',')]
    pub train_dt_autopilot: Vec<f64>,
    /// Skip the pendulum check's full 300k-step run (ppo).
    #[arg(long)]
    pub no_pendulum: bool,
    /// Simulated seconds of the 20-UAV fission-fusion run with camera perception at 2 Hz (perception).
    #[arg(long, default_value_t = 10.0)]
    pub perception_seconds: f64,
    /// Runs per measurement (sweep; the figure is 10000).
    #[arg(long, default_value_t = 2000)]
    pub sweep_runs: usize,
    /// Ray worker counts of the local cluster to time (sweep).
    #[arg(long, value_delimiter = ',', default_values_t = [1usize, 2])]
    pub workers: Vec<usize>,
    /// Rasterisers to measure (render, perception): gpu (the wgpu passes on the environment's adapter, lavapipe
    /// here) and cpu (the native renderer); auto measures what `auto` picks.
    #[arg(long, value_delimiter = ',', default_values_t = [splat_render::RendererKind::Gpu, splat_render::RendererKind::Cpu])]
    pub renderers: Vec<splat_render::RendererKind>,
    /// Detectors to measure (perception): change, egomotion, onnx (the built-in colour model at the camera's size,
    /// `perception::detector::onnx_model::colour_model`), or onnx:PATH (your model).
    #[arg(long, value_delimiter = ',', default_value = "change,egomotion,onnx")]
    pub detectors: Vec<String>,
    /// Camera sizes to measure (perception).
    #[arg(long, value_delimiter = ',', default_value = "128x72,256x144")]
    pub camera_sizes: Vec<String>,
    /// Seconds to time each measurement for, at least (render, rpc).
    #[arg(long, default_value_t = 2.0)]
    pub min_seconds: f64,
}
