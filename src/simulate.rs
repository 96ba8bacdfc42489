//! `swarmtwin simulate SCENARIO [--site SITE_DIR] [--seed N] -o RUN_DIR`.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use site::{GroundPlane, Obstacles, Site, SiteMesh};

#[derive(clap::Args, Clone)]
pub struct Args {
    /// A built-in scenario (fission_fusion, sea_reconnaissance) or a .toml scenario file (`base = "..."` + overrides).
    pub scenario: String,
    /// A reconstructed site: its collision mesh and heightfield (`site.toml`, from `swarmtwin mesh`) when present,
    /// else its ground plane (z = 0). The swarm starts `world.altitude` above the site's surface.
    #[arg(long)]
    pub site: Option<PathBuf>,
    #[arg(long)]
    pub seed: Option<u64>,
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

pub fn run(a: Args) -> Result<serde_json::Value> {
    let scenario = swarm::load(&a.scenario, a.seed)?;
    let site = site_for_sim(a.site.as_ref())?;
    let obstacles = site.obstacles.clone();
    let trained = match &a.policy {
        Some(dir) => Some(crate::ppo::load_policy(dir, scenario.name())?),
        None => None,
    };
    let policy = trained.as_ref().map(|p| p as &dyn swarm::ConfrontPolicy);
    let n = (scenario.config().time.duration / scenario.config().time.dt_swarm).round() as u64;
    let bar = ProgressBar::new(n);
    bar.set_style(
        ProgressStyle::with_template(
            "simulate [{bar:30}] {pos}/{len} steps {elapsed_precise} {msg}",
        )
        .expect("valid"),
    );
    bar.set_message(scenario.name().to_string());
    let result = swarm::run_scenario(scenario.as_ref(), obstacles, policy, |_, k, _| {
        bar.set_position(k as u64)
    });
    bar.finish();
    swarm::output::write_run(&a.output, scenario.as_ref(), &result)?;
    let summary = swarm::output::summary_json(scenario.as_ref(), &result);
    if !a.no_plots {
        let plots = swarm::plots::write_plots(&a.output, &result, site.backdrop.as_ref())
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
