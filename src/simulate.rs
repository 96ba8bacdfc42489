//! `swarmtwin simulate SCENARIO [--site SITE_DIR] [--seed N] -o RUN_DIR`.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use site::{GroundPlane, Obstacles, SiteMesh};

#[derive(clap::Args, Clone)]
pub struct Args {
    /// A built-in scenario (fission_fusion, sea_reconnaissance) or a .toml scenario file (`base = "..."` + overrides).
    pub scenario: String,
    /// A reconstructed site: its collision mesh (`collision.obj`) when present, else its ground plane (z = 0).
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
}

/// The obstacles of a site folder (the collision mesh later stages write, else the ground plane).
pub fn site_obstacles(site: Option<&PathBuf>) -> Result<Arc<dyn Obstacles>> {
    let Some(dir) = site else {
        return Ok(Arc::new(GroundPlane::default()));
    };
    if !dir.is_dir() {
        anyhow::bail!(
            "site folder {} does not exist; run `swarmtwin reconstruct IMAGES -o {}` first",
            dir.display(),
            dir.display()
        );
    }
    let mesh = dir.join("collision.obj");
    if mesh.is_file() {
        return Ok(Arc::new(SiteMesh::load_obj(&mesh)?));
    }
    let site =
        sparse_model::Site::open(dir).with_context(|| format!("opening site {}", dir.display()))?;
    if !site.frame.is_metric() {
        tracing::warn!(
            "site {} has an arbitrary scale (no GPS); the ground plane z = 0 is only approximate",
            dir.display()
        );
    }
    Ok(Arc::new(GroundPlane::default()))
}

pub fn run(a: Args) -> Result<serde_json::Value> {
    let scenario = swarm::load(&a.scenario, a.seed)?;
    let obstacles = site_obstacles(a.site.as_ref())?;
    let n = (scenario.config().time.duration / scenario.config().time.dt_swarm).round() as u64;
    let bar = ProgressBar::new(n);
    bar.set_style(
        ProgressStyle::with_template(
            "simulate [{bar:30}] {pos}/{len} steps {elapsed_precise} {msg}",
        )
        .expect("valid"),
    );
    bar.set_message(scenario.name().to_string());
    let result = swarm::run_scenario(scenario.as_ref(), obstacles, |k, _| {
        bar.set_position(k as u64)
    });
    bar.finish();
    swarm::output::write_run(&a.output, scenario.as_ref(), &result)?;
    let summary = swarm::output::summary_json(scenario.as_ref(), &result);
    if !a.no_plots {
        let plots = swarm::plots::write_plots(&a.output, &result).with_context(|| {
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
        "{}: fission at {} s, fusion at {} s, sizes {} + {}, min parent distance {:.2}, collisions {}, final polarization {:.3}",
        scenario.name(),
        g("fission_time_s"),
        g("fusion_time_s"),
        g("parent_size"),
        g("subswarm_sizes"),
        g("min_parent_distance_m").as_f64().unwrap_or(f64::NAN),
        g("collisions"),
        g("final_polarization").as_f64().unwrap_or(f64::NAN)
    );
    println!(
        "run: {} (metrics.json, timeline.csv, trajectories.csv, plots)",
        a.output.display()
    );
    Ok(summary)
}
