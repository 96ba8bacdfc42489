//! `swarmtwin serve [--settings settings.json] [--site SITE_DIR] [--port 41451] [--bind 127.0.0.1]`: an
//! AirSim-compatible RPC server (`sim/airsim`). Stock AirSim Python scripts connect to it unmodified.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, Result, bail};

#[derive(clap::Args, Clone)]
pub struct Args {
    /// AirSim settings.json (vehicles with X/Y/Z/Yaw spawn offsets, cameras, ClockSpeed; our extension
    /// "Disturbances"). Default: one SimpleFlight vehicle at PlayerStart.
    #[arg(long)]
    pub settings: Option<PathBuf>,
    /// A site (from `swarmtwin mesh`): vehicles collide with its mesh and cameras see its splats.
    #[arg(long)]
    pub site: Option<PathBuf>,
    /// TCP port (default: the settings' ApiServerPort, else 41451).
    #[arg(long)]
    pub port: Option<u16>,
    /// IP address to listen on (0.0.0.0 for every interface: the API has no authentication, as AirSim's has none).
    #[arg(long, default_value = "127.0.0.1")]
    pub bind: String,
    /// Version numbers to report: airsim (1/1) or cosys (4/4). Both clients work with either.
    #[arg(long, default_value = "airsim")]
    pub dialect: String,
    /// Do not render (simGetImages then answers with an error).
    #[arg(long)]
    pub no_images: bool,
    /// Which rasteriser answers simGetImages: auto (the wgpu passes on a GPU, the native CPU renderer on a CPU
    /// adapter such as lavapipe or without one), gpu, cpu.
    #[arg(long, default_value_t = splat_render::RendererKind::Auto)]
    pub renderer: splat_render::RendererKind,
    /// The vehicle model: `autopilot` (swarmtwin's kinematic multirotor) or `quadrotor` (a 6-DoF rigid body with
    /// four rotors under a simple_flight-style cascaded controller; needed by the angle, rate, throttle and PWM
    /// calls and `getRotorStates`).
    #[arg(long, value_enum, default_value_t = VehicleArg::Autopilot)]
    pub vehicle: VehicleArg,
    /// The quadrotor's parameters and gains.
    #[arg(long, value_enum, default_value_t = PresetArg::AirsimGeneric)]
    pub vehicle_preset: PresetArg,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum VehicleArg {
    Autopilot,
    Quadrotor,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum PresetArg {
    /// AirSim's generic quad (1 kg, 0.2275 m arms).
    AirsimGeneric,
    /// A Crazyflie 2.x (30 g).
    Crazyflie,
}

pub fn run(a: Args) -> Result<()> {
    let settings = match &a.settings {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            airsim::Settings::parse(&text, &p.display().to_string())?
        }
        None => airsim::Settings::default_single(),
    };
    let dialect = match a.dialect.as_str() {
        "airsim" => airsim::Dialect::AirSim,
        "cosys" => airsim::Dialect::Cosys,
        other => bail!("--dialect {other:?}: use airsim or cosys"),
    };
    let site = crate::simulate::site_for_sim(a.site.as_ref())?;
    let images: Option<Arc<dyn airsim::images::ImageSource>> = if a.no_images {
        None
    } else {
        let splats = match &a.site {
            Some(dir) => {
                let p = site::splats_file(dir).unwrap_or_else(|| dir.join("splats.ply"));
                Some(gaussians::read_ply(&p).with_context(|| format!("reading {}", p.display()))?)
            }
            None => None,
        };
        let ground = site.obstacles.ground_z(0.0, 0.0);
        let src = airsim::render::SplatImages::new(splats.as_ref(), ground, a.renderer)
            .map_err(anyhow::Error::msg)?;
        eprintln!("serve: images on {}", src.adapter());
        Some(Arc::new(src))
    };
    let mut cfg = airsim::WorldConfig::default();
    cfg.vehicle.model = match a.vehicle {
        VehicleArg::Autopilot => swarm::vehicle::VehicleModel::Autopilot,
        VehicleArg::Quadrotor => swarm::vehicle::VehicleModel::Quadrotor,
    };
    cfg.vehicle.preset = match a.vehicle_preset {
        PresetArg::AirsimGeneric => quadrotor::Preset::AirsimGeneric,
        PresetArg::Crazyflie => quadrotor::Preset::Crazyflie,
    };
    cfg.validate().map_err(anyhow::Error::msg)?;
    let world = airsim::World::new(&settings, cfg, site.obstacles.clone());
    let port = a.port.or(settings.port).unwrap_or(41451);
    let addr: SocketAddr = format!("{}:{port}", a.bind)
        .parse()
        .with_context(|| format!("--bind {:?} is not an IP address", a.bind))?;
    let shared = airsim::Shared::new(
        world,
        serde_json::to_string(&settings.resolved)?,
        dialect,
        images,
    );
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    rt.block_on(async move {
        let server = airsim::Server::bind(addr, shared.clone())
            .await
            .with_context(|| format!("cannot listen on {addr}"))?;
        let names: Vec<String> = shared
            .world()
            .vehicles
            .iter()
            .map(|v| v.name.clone())
            .collect();
        println!(
            "listening on {} ({} vehicles: {}; {} model); AirSim clients can connect",
            server.local_addr()?,
            names.len(),
            names.join(", "),
            if a.vehicle == VehicleArg::Quadrotor {
                "quadrotor"
            } else {
                "autopilot"
            }
        );
        use std::io::Write;
        std::io::stdout().flush().ok();
        server.serve().await;
        Ok(())
    })
}
