//! `swarmtwin`: drone photos -> reconstructed site -> UAV swarm validation. One subcommand per stage, plus `run`
//! for the whole job. Thin: parse the flags and call the `swarmtwin` library (`src/lib.rs`), which the Python
//! package calls too.

use swarmtwin::{
    bench, dataset, eval_tracks, fit_channel, mesh, ppo, reconstruct, render, run, serve, simulate,
    sweep, train, validate,
};

use anyhow::Result;
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "swarmtwin",
    version,
    about = "Drone photos -> reconstructed site -> UAV swarm simulator"
)]
struct Cli {
    /// More log output (-v: info from every stage, -vv: also COLMAP's own logs).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Stage 1: image folder -> metric, gravity-aligned COLMAP sparse model in SITE_DIR.
    Reconstruct(reconstruct::Args),
    /// Stage 2: train Gaussian splats on a reconstructed site -> SITE_DIR/splats.ply and train.json.
    Train(train::Args),
    /// Stage 3: render splats (and meshes) offscreen for a set of cameras: RGB + depth PNGs and render.json.
    Render(render::Args),
    /// Stage 4: the site's collision mesh (TSDF of depth renders) -> SITE_DIR/collision.ply, heightfield, site.toml.
    Mesh(mesh::Args),
    /// Stage 5: run a swarm scenario (open world, or in a reconstructed site) and write metrics and plots.
    Simulate(simulate::Args),
    /// Build the site and show it: reconstruct, train, mesh, a rendered fly-through, the default scenario in the site.
    Run(run::Args),
    /// The main job: build the site, then validate the swarm in it with ground-truth and camera perception (and the
    /// realistic channel) -> OUT/report.json and a self-contained OUT/report.html.
    Validate(validate::Args),
    /// Labelled frames of a site for training a detector: aircraft placed in view, COCO JSON + YOLO labels, RGB and
    /// depth PNGs -> OUT/annotations.json, data.yaml, dataset.json.
    Dataset(dataset::Args),
    /// Sweeps on Ray: a grid (or random sample) over scenario and config values times seeds -> OUT/results.parquet,
    /// OUT/summary.{csv,png}; an interrupted sweep resumes.
    Sweep(sweep::Args),
    /// An AirSim-compatible RPC server: stock AirSim Python scripts fly the simulator's vehicles.
    Serve(serve::Args),
    /// Train the PPO confrontation policy (or the pendulum check) -> POLICY_DIR/policy.safetensors, training.csv.
    TrainPolicy(ppo::TrainArgs),
    /// Compare a trained policy with the heuristic on the same seeds -> EVAL_DIR/eval.json and box plots.
    EvalPolicy(ppo::EvalArgs),
    /// Tracking metrics (HOTA, MOTA, IDF1, ID switches; TrackEval's definitions) of a run's tracks.json, or of
    /// your own tracker's output in that format, as one JSON object.
    EvalTracks(eval_tracks::Args),
    /// Fit a realistic radio-channel preset (log-distance + Rician K) from measured link data.
    FitChannel(fit_channel::Args),
    /// Benchmarks: one JSON object per measurement with --json.
    Bench(bench::Args),
}

fn main() {
    // Before any thread exists: Mesa's drivers complain without a runtime folder.
    swarmtwin::ensure_runtime_dir();
    let cli = Cli::parse();
    // The commands that run the policy network size the thread pool first (before any thread exists).
    let uses_policy = match &cli.command {
        Command::TrainPolicy(_) | Command::EvalPolicy(_) => true,
        Command::Simulate(a) => a.policy.is_some(),
        Command::Bench(a) => a.stage == "ppo",
        _ => false,
    };
    if uses_policy {
        ppo::configure_threads();
    }
    init_logging(cli.verbose);
    let result: Result<()> = match cli.command {
        Command::Reconstruct(a) => reconstruct::run(a, cli.verbose).map(|_| ()),
        Command::Train(a) => train::run(a).map(|_| ()),
        Command::Render(a) => render::run(a).map(|_| ()),
        Command::Mesh(a) => mesh::run(a, cli.verbose).map(|_| ()),
        Command::Simulate(a) => simulate::run(a).map(|_| ()),
        Command::Run(a) => run::run(a, cli.verbose),
        Command::Validate(a) => match validate::run(a, cli.verbose) {
            // A failed acceptance check: exit status 1 (bad input stays 2).
            Ok(v) if !v.passed => std::process::exit(1),
            r => r.map(|_| ()),
        },
        Command::Dataset(a) => dataset::run(a).map(|_| ()),
        Command::Sweep(a) => match sweep::run(a) {
            Ok(0) => Ok(()),
            Ok(code) => std::process::exit(code),
            Err(e) => Err(e),
        },
        Command::Serve(a) => serve::run(a),
        Command::TrainPolicy(a) => ppo::train(a).map(|_| ()),
        Command::EvalPolicy(a) => ppo::eval(a).map(|_| ()),
        Command::EvalTracks(a) => eval_tracks::run(a),
        Command::FitChannel(a) => fit_channel::run(a),
        Command::Bench(a) => bench::run(a),
    };
    if let Err(e) = result {
        eprintln!("error: {e}");
        for cause in e.chain().skip(1) {
            eprintln!("  caused by: {cause}");
        }
        std::process::exit(2);
    }
}

fn init_logging(verbose: u8) {
    // lampshade logs its (expected) choice of a slower scan path on CPU adapters as a warning.
    let default = match verbose {
        0 => "warn,lampshade=error",
        1 => "info,lampshade=error",
        _ => "debug",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_env("SWARMTWIN_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .init();
}
