//! `swarmtwin run IMAGES_DIR -o OUT`: the whole job. Reconstruct the site, then validate the default swarm
//! scenario in it. Later stages (train, render, collision mesh) join here as they land.

use std::path::PathBuf;

use anyhow::Result;

#[derive(clap::Args, Clone)]
pub struct Args {
    /// Folder of photos.
    pub images: PathBuf,
    /// Output folder: the site goes to OUT/site, the simulation to OUT/site/runs/<scenario>.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Scenario to simulate in the site.
    #[arg(long, default_value = "fission_fusion")]
    pub scenario: String,
    #[arg(long, default_value_t = 1600)]
    pub max_image_size: u32,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

pub fn run(a: Args, verbose: u8) -> Result<()> {
    let site = a.output.join("site");
    let t = std::time::Instant::now();
    crate::reconstruct::run(
        crate::reconstruct::Args {
            images: a.images.clone(),
            output: site.clone(),
            max_image_size: a.max_image_size,
            matcher: "auto".into(),
            mapper: "auto".into(),
            camera_model: "SIMPLE_RADIAL".into(),
            no_gps: false,
            seed: a.seed,
        },
        verbose,
    )?;
    let run_dir = site.join("runs").join(&a.scenario);
    crate::simulate::run(crate::simulate::Args {
        scenario: a.scenario.clone(),
        site: Some(site.clone()),
        seed: Some(a.seed),
        output: run_dir.clone(),
        no_plots: false,
    })?;
    println!("\ndone in {:.0} s. Outputs:", t.elapsed().as_secs_f64());
    println!("  site model      {}", site.join("sparse/0").display());
    println!(
        "  site report     {}",
        site.join("reconstruct.json").display()
    );
    println!("  sparse points   {}", site.join("points.ply").display());
    println!(
        "  swarm metrics   {}",
        run_dir.join("metrics.json").display()
    );
    println!(
        "  swarm plots     {}",
        run_dir.join("trajectories_top.png").display()
    );
    Ok(())
}
