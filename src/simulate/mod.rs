//! `swarmtwin simulate SCENARIO [--site SITE_DIR] [--seed N] -o RUN_DIR`.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use site::{GroundPlane, Obstacles, Site, SiteMesh};

mod key;
mod plan;
mod seeds;

pub use key::{RUN_KEY_FILE, is_finished, run_key};
pub use plan::{Flown, Runner, fly_all, fly_plan, parallel_jobs};
pub use seeds::{metric_names, seed_list, spreads_json};

/// One run's arguments: the CLI's flags, and what the library's callers set in code. A plan on Ray carries them
/// as JSON (the code-only detector and the flags of the plan itself are not carried).
#[derive(clap::Args, Clone, serde::Serialize, serde::Deserialize)]
pub struct Args {
    /// A built-in scenario (fission_fusion, sea_reconnaissance) or a .toml scenario file (`base = "..."` + overrides).
    pub scenario: String,
    /// A reconstructed site: its collision mesh and heightfield (`site.toml`, from `swarmtwin mesh`) when present,
    /// else its ground plane (z = 0). The swarm starts `world.altitude` above the site's surface.
    #[arg(long)]
    pub site: Option<PathBuf>,
    /// Seed of the run (default: the scenario's `seed`); with `--seeds N`, the first of N consecutive seeds.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Fly N seeds (from --seed, default the scenario's) into RUN_DIR/seed_<s>/ and write RUN_DIR/summary.json:
    /// each metric's mean, spread and 95 % interval over the seeds.
    #[arg(long)]
    pub seeds: Option<u64>,
    /// Run folder to write.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Skip the PNG figures.
    #[arg(long)]
    pub no_plots: bool,
    /// A trained confrontation policy (`swarmtwin train-policy`): its actions guide every sub-swarm on top of
    /// the heuristic, in place of the heuristic alone.
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// Where the swarm's threat picture comes from (overrides `perception.mode` of the scenario): the true states,
    /// or the UAVs' cameras rendered from the site's splats (needs `--site` with `splats.ply`).
    #[arg(long, value_enum)]
    pub perception: Option<PerceptionMode>,
    /// Weather and light for camera perception: clear, fog or dusk (overrides `perception.conditions`).
    #[arg(long)]
    pub conditions: Option<String>,
    /// Write every UAV's camera stream (PNG per camera and tick) and a mosaic per tick to RUN_DIR/frames.
    #[arg(long)]
    pub record_frames: bool,
    /// The radio channel model (overrides `channel.mode`): the paper's linear SINR or the realistic channel
    /// (path loss, shadowing, fading, line of sight from the site).
    #[arg(long, value_enum)]
    pub channel: Option<ChannelArg>,
    /// Camera frame size WxH for camera perception (overrides `perception.camera.width/height`).
    #[arg(long)]
    pub camera_size: Option<String>,
    /// Perception ticks per simulated second (overrides `perception.rate_hz`).
    #[arg(long)]
    pub perception_hz: Option<f64>,
    /// Which rasteriser renders the camera frames: auto (the wgpu passes on a GPU, the native CPU renderer on a
    /// CPU adapter such as lavapipe or without one), gpu, cpu.
    #[arg(long, default_value_t = splat_render::RendererKind::Auto)]
    pub renderer: splat_render::RendererKind,
    /// The detector of camera perception (overrides `perception.detection.detector`): change (against the
    /// empty-site render: an oracle upper bound), egomotion (the UAV's own previous frame warped by its motion; no
    /// map), onnx:PATH (your YOLOv5/v8-style model; settings in `[perception.detection.onnx]`).
    #[arg(long)]
    pub detector: Option<String>,
    /// A detector built in code (the Python package's callable): used in place of `perception.detection.detector`,
    /// which then reads `python`.
    #[arg(skip)]
    #[serde(skip)]
    pub custom_detector: Option<DetectorFactory>,
    /// Config overrides merged over the scenario's (`swarm::with_overrides`: `{section: {field: value}}` or
    /// dotted keys); the Python package's `config=`.
    #[arg(skip)]
    pub overrides: toml::Table,
    /// With --seeds N: how many seeds fly at once (0: one per core for ground-truth runs; one at a time for camera
    /// runs, whose renderer already takes every core). The metrics are the same whatever the number.
    #[arg(long, default_value_t = 0)]
    #[serde(skip)]
    pub jobs: usize,
    /// With --seeds N: fly the seeds as tasks on the Ray cluster whose head is at HOST:PORT (as `ray start --head
    /// --port PORT` prints; every node needs the site at the same path). The metrics are the same as here.
    #[arg(long)]
    #[serde(skip)]
    pub address: Option<String>,
    /// No progress bar of its own (a run flown beside others).
    #[arg(skip)]
    pub no_progress: bool,
}

/// Makes a detector for a run (each run gets its own: detectors keep per-run state).
pub type DetectorFactory = Arc<dyn Fn() -> Box<dyn perception::Detector> + Send + Sync>;

#[derive(
    clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum ChannelArg {
    Paper,
    Realistic,
}

#[derive(
    clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum PerceptionMode {
    GroundTruth,
    Camera,
}

impl Args {
    /// A run of `scenario` in `site` writing to `output`, everything else at its default.
    pub fn defaults(scenario: &str, site: Option<PathBuf>, output: PathBuf) -> Self {
        Self {
            scenario: scenario.to_string(),
            site,
            seed: None,
            seeds: None,
            output,
            no_plots: false,
            policy: None,
            perception: None,
            conditions: None,
            record_frames: false,
            channel: None,
            camera_size: None,
            perception_hz: None,
            renderer: splat_render::RendererKind::Auto,
            detector: None,
            custom_detector: None,
            overrides: toml::Table::new(),
            jobs: 0,
            address: None,
            no_progress: false,
        }
    }
}

/// A finished run: the scenario it flew (resolved config), its result and the site's picture for the plots.
pub struct Simulated {
    pub scenario: Box<dyn swarm::Scenario>,
    pub result: swarm::RunResult,
    pub backdrop: Option<swarm::plots::Backdrop>,
}

/// The splats camera perception renders ([`site::splats_file`]): those `mesh` left the floaters out of, else the
/// site's trained splats, else its initial ones.
pub fn site_splats(site: Option<&PathBuf>) -> Result<PathBuf> {
    let Some(dir) = site else {
        anyhow::bail!(
            "camera perception renders the site: pass --site SITE_DIR (with splats.ply from `swarmtwin train`)"
        );
    };
    if let Some(p) = site::splats_file(dir) {
        return Ok(p);
    }
    anyhow::bail!(
        "camera perception needs the site's splats: {} has no splats.ply; run `swarmtwin train {}` first",
        dir.display(),
        dir.display()
    )
}

/// The camera sensor for a run: the site's splats on the path `renderer` resolves to, the run's perception config
/// (scaled).
pub fn camera_sensor(
    cfg: &swarm::SimConfig,
    site: Option<&PathBuf>,
    obstacles: Arc<dyn Obstacles>,
    record: Option<PathBuf>,
    renderer: splat_render::RendererKind,
    detector: Option<Box<dyn perception::Detector>>,
) -> Result<perception::CameraSensor> {
    let path = site_splats(site)?;
    let splats = gaussians::read_ply(&path)
        .with_context(|| format!("reading the site's splats {}", path.display()))?;
    let scaled = cfg.scaled();
    let sensor = perception::CameraSensor::new(
        &splats,
        perception::SensorOptions {
            perception: scaled.perception.clone(),
            seed: cfg.seed,
            obstacles,
            record,
            renderer,
            detector,
        },
    )
    .map_err(|e| match e {
        perception::SensorError::Detector(d) => {
            anyhow::anyhow!("camera perception's detector: {d}")
        }
        other => other.into(),
    })?;
    tracing::info!(
        "camera perception: {} splats from {} on {}, detector {}",
        splats.len(),
        path.display(),
        sensor.renderer_description(),
        sensor.detector_name()
    );
    Ok(sensor)
}

/// What a site folder gives the simulator: its obstacles and, when it has one, a picture for the plots.
pub struct SiteForSim {
    pub obstacles: Arc<dyn Obstacles>,
    pub backdrop: Option<swarm::plots::Backdrop>,
}

/// The obstacles of a site folder: the whole site (`site.toml`: collision mesh + heightfield, validated) when
/// `swarmtwin mesh` has run, else a bare `collision.ply` / `collision.obj`, else the site's ground plane z = 0.
pub fn site_for_sim(site: Option<&PathBuf>) -> Result<SiteForSim> {
    let Some(dir) = site else {
        return Ok(SiteForSim {
            obstacles: Arc::new(GroundPlane::default()),
            backdrop: None,
        });
    };
    if !dir.is_dir() {
        anyhow::bail!(
            "site folder {} does not exist; run `swarmtwin reconstruct IMAGES -o {}` first",
            dir.display(),
            dir.display()
        );
    }
    if Site::exists(dir) {
        let s = Site::open(dir)?;
        let backdrop = s
            .manifest
            .files
            .orthophoto
            .as_ref()
            .and_then(|p| image::open(dir.join(p)).ok())
            .map(|img| {
                let img = img.to_rgb8();
                let b = &s.manifest.bounds;
                swarm::plots::Backdrop {
                    width: img.width(),
                    height: img.height(),
                    rgb: img.into_raw(),
                    bounds: [
                        b.min[0] as f64,
                        b.min[1] as f64,
                        b.max[0] as f64,
                        b.max[1] as f64,
                    ],
                }
            });
        let obstacles: Arc<dyn Obstacles> = s.geometry();
        tracing::info!("site {}: {}", dir.display(), obstacles.describe());
        return Ok(SiteForSim {
            obstacles,
            backdrop,
        });
    }
    for name in ["collision.ply", "collision.obj"] {
        let mesh = dir.join(name);
        if mesh.is_file() {
            return Ok(SiteForSim {
                obstacles: Arc::new(SiteMesh::load(&mesh)?),
                backdrop: None,
            });
        }
    }
    let site = sparse_model::Reconstruction::open(dir)
        .with_context(|| format!("opening site {}", dir.display()))?;
    tracing::warn!(
        "site {} has no collision mesh (run `swarmtwin mesh {}`): flying over its ground plane z = 0",
        dir.display(),
        dir.display()
    );
    if !site.frame.is_metric() {
        tracing::warn!(
            "site {} has an arbitrary scale (no GPS); the ground plane z = 0 is only approximate",
            dir.display()
        );
    }
    Ok(SiteForSim {
        obstacles: Arc::new(GroundPlane::default()),
        backdrop: None,
    })
}

/// `--camera-size WxH`: both positive and even (the renderer's frames and the video encoders downstream take
/// even sizes).
pub fn parse_camera_size(size: &str) -> Result<(u32, u32)> {
    let (w, h): (u32, u32) = size
        .split_once('x')
        .and_then(|(w, h)| Some((w.trim().parse().ok()?, h.trim().parse().ok()?)))
        .with_context(|| format!("--camera-size {size:?}: write WIDTHxHEIGHT, e.g. 256x144"))?;
    if w == 0 || h == 0 || w % 2 == 1 || h % 2 == 1 {
        anyhow::bail!(
            "--camera-size {size}: width and height must be positive and even, e.g. 256x144 or 128x72"
        );
    }
    Ok((w, h))
}

/// `--perception-hz`: a positive, finite rate.
pub fn check_perception_hz(hz: Option<f64>) -> Result<()> {
    match hz {
        Some(hz) if !(hz.is_finite() && hz > 0.0) => anyhow::bail!(
            "--perception-hz {hz}: the camera rate must be a positive number of ticks per simulated second, e.g. 2"
        ),
        _ => Ok(()),
    }
}

/// The scenario a run flies: the scenario (built-in or file) at `a.seed`, `a.overrides` and the flags merged
/// over its config, validated. Nothing is flown; validate and sweeps key finished runs on this.
pub fn resolve(a: &Args) -> Result<Box<dyn swarm::Scenario>> {
    check_perception_hz(a.perception_hz)?;
    let mut scenario = swarm::load(&a.scenario, a.seed)?;
    scenario = swarm::with_overrides(scenario, a.overrides.clone())?;
    let mut cfg = scenario.config().clone();
    match a.perception {
        Some(PerceptionMode::Camera) => cfg.perception.mode = swarm::threats::ThreatSource::Camera,
        Some(PerceptionMode::GroundTruth) => {
            cfg.perception.mode = swarm::threats::ThreatSource::GroundTruth
        }
        None => {}
    }
    if let Some(name) = &a.conditions {
        cfg.perception.conditions = swarm::perception::Conditions::preset(name).with_context(|| {
            format!(
                "unknown --conditions {name}: use one of {}, or set [perception.conditions] in a scenario file",
                swarm::perception::Conditions::PRESETS.join(", ")
            )
        })?;
    }
    if let Some(size) = &a.camera_size {
        let (w, h) = parse_camera_size(size)?;
        cfg.perception.camera.width = w;
        cfg.perception.camera.height = h;
    }
    if let Some(hz) = a.perception_hz {
        cfg.perception.rate_hz = hz;
    }
    if let Some(d) = &a.detector {
        d.parse::<swarm::perception::DetectorSpec>()
            .map_err(|e| anyhow::anyhow!("--detector: {e}"))?;
        cfg.perception.detection.detector = d.trim().to_string();
    }
    if a.custom_detector.is_some() {
        cfg.perception.detection.detector = "python".into();
    }
    match a.channel {
        Some(ChannelArg::Paper) => cfg.channel.mode = swarm::config::ChannelMode::Paper,
        Some(ChannelArg::Realistic) => cfg.channel.mode = swarm::config::ChannelMode::Realistic,
        None => {}
    }
    // In a site with a collision mesh the realistic channel takes line of sight from the mesh.
    if a.site.as_ref().is_some_and(|d| Site::exists(d)) {
        cfg.channel.realistic.los = radio::LosMode::Raycast;
    }
    cfg.validate()?;
    Ok(scenario.with_config(cfg))
}

/// Fly the run `a` describes (scenario, overrides, flags, site, sensor, policy) with a progress bar; `stop()` and
/// [`crate::interrupt::requested`] are asked after every step and end the run early with an error. With camera perception the
/// sensor's outputs are written to `a.output`.
pub fn simulate(a: &Args, mut stop: impl FnMut() -> bool) -> Result<Simulated> {
    let scenario = resolve(a)?;
    let site = site_for_sim(a.site.as_ref())?;
    let obstacles = site.obstacles.clone();
    let cfg = scenario.config().clone();
    let camera = cfg.perception.mode == swarm::threats::ThreatSource::Camera;
    if camera && 1.0 / cfg.time.dt_swarm < cfg.perception.rate_hz {
        tracing::warn!(
            "perception.rate_hz = {} but one swarm step is {} s: the cameras tick once per step",
            cfg.perception.rate_hz,
            cfg.time.dt_swarm
        );
    }
    let sensor: Option<Box<dyn swarm::perception::Sensor>> = if camera {
        Some(Box::new(camera_sensor(
            &cfg,
            a.site.as_ref(),
            obstacles.clone(),
            a.record_frames.then(|| a.output.join("frames")),
            a.renderer,
            a.custom_detector.as_ref().map(|f| f()),
        )?))
    } else {
        None
    };
    let trained = match &a.policy {
        Some(dir) => Some(crate::ppo::load_policy(dir, scenario.name())?),
        None => None,
    };
    let policy = trained.as_ref().map(|p| p as &dyn swarm::ConfrontPolicy);
    let n = (scenario.config().time.duration / scenario.config().time.dt_swarm).round() as u64;
    let bar = if a.no_progress {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(n)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "simulate [{bar:30}] {pos}/{len} steps {elapsed_precise} {msg}",
        )
        .expect("valid"),
    );
    bar.set_message(scenario.name().to_string());
    let result =
        swarm::run_scenario_until(scenario.as_ref(), obstacles, policy, sensor, |_, k, _| {
            bar.set_position(k as u64);
            if stop() || crate::interrupt::requested() {
                std::ops::ControlFlow::Break(())
            } else {
                std::ops::ControlFlow::Continue(())
            }
        });
    bar.finish();
    let Some(mut result) = result else {
        anyhow::bail!("interrupted: the run of {} was stopped", scenario.name());
    };
    if let Some(cam) = result.world.camera.as_mut() {
        if let Some(e) = &cam.error {
            anyhow::bail!(
                "camera perception failed {e}; nothing was written to {}",
                a.output.display()
            );
        }
        let detection = cam
            .sensor
            .finish(&a.output)
            .map_err(|e| anyhow::anyhow!("writing the perception outputs: {e}"))?;
        result.extra.insert("detection".into(), detection);
    }
    Ok(Simulated {
        scenario,
        result,
        backdrop: site.backdrop,
    })
}

/// Write a finished run to `a.output` (metrics.json, timeline, trajectories, resolved config; plots unless
/// `a.no_plots`); returns its summary (`metrics.json`).
pub fn write(a: &Args, s: &Simulated) -> Result<serde_json::Value> {
    let _ = std::fs::remove_file(a.output.join(RUN_KEY_FILE));
    swarm::output::write_run(&a.output, s.scenario.as_ref(), &s.result)?;
    // The key last: a folder with metrics but no key (a crash in between) is flown again.
    let key = run_key(a, s.scenario.as_ref())?;
    let summary = swarm::output::summary_json(s.scenario.as_ref(), &s.result);
    if !a.no_plots {
        let plots = swarm::plots::write_plots(&a.output, &s.result, s.backdrop.as_ref())
            .with_context(|| {
                format!(
                    "metrics were written to {}, but the plots failed",
                    a.output.display()
                )
            })?;
        for p in plots {
            tracing::info!("plot {}", p.display());
        }
    }
    crate::write_atomic(&a.output.join(RUN_KEY_FILE), format!("{key}\n").as_bytes())?;
    Ok(summary)
}

/// `simulate --seeds N`: every seed into its own folder (a finished one with the same key is reused), flown
/// `--jobs` at once ([`fly_all`]), then `summary.json` over them.
fn run_seeds(a: Args, n: u64) -> Result<serde_json::Value> {
    let seeds = seed_list(a.seed, &a.scenario, n)?;
    let mut runs: Vec<Option<serde_json::Value>> = Vec::new();
    let mut todo = Vec::new();
    for &seed in &seeds {
        let one = Args {
            seed: Some(seed),
            seeds: None,
            output: a.output.join(format!("seed_{seed}")),
            ..a.clone()
        };
        let key = run_key(&one, resolve(&one)?.as_ref())?;
        if is_finished(&one.output, &key) {
            println!("simulate: reusing {}", one.output.display());
            runs.push(Some(crate::read_json(&one.output.join("metrics.json"))?));
        } else {
            runs.push(None);
            todo.push((format!("seed {seed}"), one));
        }
    }
    let runner = Runner::new(a.address.as_deref(), a.jobs);
    let plan = a.output.join("plan.jsonl");
    let mut flown = fly_plan("simulate", todo, &runner, &plan)?.into_iter();
    let runs: Vec<serde_json::Value> = runs
        .into_iter()
        .map(|r| {
            r.or_else(|| flown.next().map(|f| f.metrics))
                .expect("one result per run flown")
        })
        .collect();
    let scenario = resolve(&a)?;
    let summary = serde_json::json!({
        "scenario": scenario.name(),
        "seeds": seeds,
        "metrics": spreads_json(scenario.as_ref(), &runs),
    });
    let path = a.output.join("summary.json");
    crate::write_atomic(
        &path,
        format!("{}\n", serde_json::to_string_pretty(&summary)?).as_bytes(),
    )?;
    println!(
        "\n{:<28} {:>10} {:>10} {:>22} {:>6}",
        "metric", "mean", "std", "95 % interval", "unset"
    );
    for (k, v) in summary["metrics"].as_object().into_iter().flatten() {
        let f = |x: &serde_json::Value| x.as_f64().map_or("-".to_string(), |x| format!("{x:.3}"));
        println!(
            "{k:<28} {:>10} {:>10} {:>22} {:>6}",
            f(&v["mean"]),
            f(&v["std"]),
            format!("[{}, {}]", f(&v["ci95"][0]), f(&v["ci95"][1])),
            v["unset"]
        );
    }
    println!("summary: {}", path.display());
    Ok(summary)
}

pub fn run(a: Args) -> Result<serde_json::Value> {
    if let Some(n) = a.seeds {
        return run_seeds(a, n);
    }
    if a.address.is_some() {
        anyhow::bail!(
            "--address flies the seeds of --seeds N on a Ray cluster: add --seeds N, or leave --address out"
        );
    }
    let s = simulate(&a, || false)?;
    let summary = write(&a, &s)?;
    let scenario = &s.scenario;
    let g = |k: &str| summary.get(k).cloned().unwrap_or_default();
    println!(
        "{}: fission at {} s, fusion at {} s, sizes {} + {}, min parent distance {:.2}, collisions {} (site {}), lowest {:.1} above ground, final polarization {:.3}",
        scenario.name(),
        g("fission_time_s"),
        g("fusion_time_s"),
        g("parent_size"),
        g("subswarm_sizes"),
        g("min_parent_distance_m").as_f64().unwrap_or(f64::NAN),
        g("collisions"),
        g("site_collisions"),
        g("min_height_above_ground_m").as_f64().unwrap_or(f64::NAN),
        g("final_polarization").as_f64().unwrap_or(f64::NAN)
    );
    println!(
        "run: {} (metrics.json, timeline.csv, trajectories.csv, plots)",
        a.output.display()
    );
    Ok(summary)
}
