//! The command line's definition (clap derive): the subcommands and their flags. The binary (`src/main.rs`) parses
//! it and calls the library; the [command-line reference](../docs/src/reference/cli.md) is generated from it
//! ([`crate::reference`]).

use crate::{
    bench, dataset, detector, eval_tracks, fit_channel, import_site, mesh, ppo, reconstruct,
    render, run, serve, simulate, sweep, train, validate,
};
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "swarmtwin",
    version,
    about = "Drone photos -> reconstructed site -> UAV swarm simulator"
)]
pub struct Cli {
    /// More log output (-v: info from every stage, -vv: also COLMAP's own logs).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
    /// Stage 1: image folder -> metric, gravity-aligned COLMAP sparse model in SITE_DIR.
    Reconstruct(reconstruct::Args),
    /// Stage 2: train Gaussian splats on a reconstructed site -> SITE_DIR/splats.ply and train.json.
    Train(train::Args),
    /// Stage 3: render splats (and meshes) offscreen for a set of cameras: RGB + depth PNGs and render.json.
    Render(render::Args),
    /// Stage 4: the site's collision mesh (TSDF of depth renders) -> SITE_DIR/collision.ply, heightfield, the splats
    /// without their floaters (splats_clean.ply), site.toml.
    Mesh(mesh::Args),
    /// A site from a survey product instead of photos: a LAS/LAZ point cloud, a GeoTIFF DEM (+ orthophoto), a
    /// textured mesh or a 3D Tiles tileset -> SITE_DIR/site.toml, splats.ply, collision mesh, heightfield,
    /// import.json.
    ImportSite(import_site::Args),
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
    /// Train the learned aircraft detector on datasets of a site's labelled frames -> DET_DIR/model.onnx (for
    /// `--detectors onnx:DET_DIR/model.onnx`), det.json.
    TrainDetector(detector::TrainArgs),
    /// Score a trained detector on a dataset it never saw: COCO mAP@0.5 and mAP@[.5:.95], by box area and by
    /// distance -> det_eval.json, detections.json, pr.png.
    EvalDetector(detector::EvalArgs),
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
