//! `swarmtwin run IMAGES_DIR -o OUT`: the whole job. Reconstruct the site, train its splats (a short run by
//! default), build its collision mesh, render a fly-through of the splats, then validate the default swarm
//! scenario in the site (collisions, ground height and line of sight against the mesh). With `--train-steps 0` the
//! fly-through shows the trainer's initialisation from the sparse points (`SITE/splats_init.ply`) and no mesh is
//! built. Finished stages are kept: a rerun resumes.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use glam::Vec3;

/// How `run` and `validate` build a site from photos (the flags both commands share).
#[derive(clap::Args, Clone)]
pub struct SiteOptions {
    /// Folder of photos. Not needed when the site folder already holds an imported site (`swarmtwin import-site -o
    /// OUT/site`): it is flown as it is.
    pub images: Option<PathBuf>,
    /// Longest image side in pixels the photos are downscaled to before reconstruction (0 = full size).
    #[arg(long, default_value_t = 1600)]
    pub max_image_size: u32,
    /// Seed of every stage (reconstruction, training, simulation).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Training budget for the site's splats (see `swarmtwin train --preset`). An existing SITE/splats.ply is kept.
    #[arg(long, default_value = "demo")]
    pub train_preset: splat_train::Preset,
    /// Training steps instead of the preset's (0: skip training and use the splats initialised from the sparse
    /// points).
    #[arg(long)]
    pub train_steps: Option<u32>,
    /// Longest image side for training instead of the preset's.
    #[arg(long)]
    pub train_resolution: Option<u32>,
    /// Score the site's collision mesh against this reference cloud (.laz/.las with a CRS).
    #[arg(long)]
    pub mesh_reference: Option<PathBuf>,
}

#[derive(clap::Args, Clone)]
pub struct Args {
    #[command(flatten)]
    pub site: SiteOptions,
    /// Output folder: the site goes to OUT/site, the simulation to OUT/site/runs/<scenario>.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Scenario to simulate in the site.
    #[arg(long, default_value = "fission_fusion")]
    pub scenario: String,
    /// Frames of the rendered fly-through along the registered photos.
    #[arg(long, default_value_t = 48)]
    pub fly_through_frames: usize,
    /// Width of the fly-through frames in pixels.
    #[arg(long, default_value_t = 480)]
    pub render_width: u32,
}

/// The site's splats ([`site::splats_file`]), else splats initialised from its sparse points (written once,
/// atomically).
fn site_splats(site: &Path) -> Result<PathBuf> {
    if let Some(p) = site::splats_file(site) {
        return Ok(p);
    }
    let init = site.join("splats_init.ply");
    let model_dir = site.join("sparse/0");
    let model = sparse_model::SparseModel::read(&model_dir)
        .with_context(|| format!("reading the site model {}", model_dir.display()))?;
    if model.points3d.is_empty() {
        bail!(
            "the site model {} has no 3-D points to initialise splats from",
            model_dir.display()
        );
    }
    let (points, colours) = model.point_cloud();
    // Opaque enough to read as a surface in the fly-through (the trainer starts from 0.1 and learns it).
    let settings = gaussians::init::InitSettings {
        init_opacity: 0.7,
        sh_degree: 0,
        ..Default::default()
    };
    let mut g = gaussians::init::from_points(&points, &colours, &settings);
    // Isolated points (sky, far outliers) get huge neighbour scales that would blur the preview: cap at the 90th
    // percentile.
    let mut sizes: Vec<f32> = g.log_scales.iter().map(|s| s.x).collect();
    sizes.sort_by(f32::total_cmp);
    let cap = sizes[(sizes.len() * 9 / 10).min(sizes.len() - 1)];
    for s in &mut g.log_scales {
        *s = s.min(Vec3::splat(cap));
    }
    gaussians::write_ply(
        &init,
        &g,
        &[
            "frame: the site frame of sparse/0",
            "splats initialised from the sparse points by swarmtwin run",
        ],
    )?;
    Ok(init)
}

/// Reconstruct, train (unless `train_steps` is 0) and mesh a site; each stage resumes or is skipped when its
/// outputs exist. Returns the wall seconds per stage run.
pub fn build_site(site: &Path, j: &SiteOptions, verbose: u8) -> Result<Vec<(&'static str, f64)>> {
    let site = site.to_path_buf();
    let mut seconds = Vec::new();
    if crate::import_site::imported(&site) {
        eprintln!(
            "site {}: imported from a survey product (import-site); flown as it is",
            site.display()
        );
        return Ok(seconds);
    }
    let Some(images) = &j.images else {
        bail!(
            "give the folder of photos to build {} from (or import a site into it first: `swarmtwin import-site \
             -o {} --pointcloud FILE`)",
            site.display(),
            site.display()
        );
    };
    let t = std::time::Instant::now();
    crate::reconstruct::run(
        crate::reconstruct::Args {
            max_image_size: j.max_image_size,
            seed: j.seed,
            ..crate::reconstruct::Args::defaults(images, &site)
        },
        verbose,
    )?;
    seconds.push(("reconstruct", t.elapsed().as_secs_f64()));
    if j.train_steps != Some(0) && !site.join("splats.ply").is_file() {
        let t = std::time::Instant::now();
        crate::train::run(crate::train::Args {
            site: site.clone(),
            preset: Some(j.train_preset),
            steps: j.train_steps,
            max_resolution: j.train_resolution,
            seed: Some(j.seed),
            checkpoint_every: Some(200),
            resume: true,
            save_eval_renders: true,
            ..Default::default()
        })?;
        seconds.push(("train", t.elapsed().as_secs_f64()));
    }
    if site.join("splats.ply").is_file() && !site::Site::exists(&site) {
        let t = std::time::Instant::now();
        crate::mesh::run(
            crate::mesh::Args {
                site: site.clone(),
                reference: j.mesh_reference.clone(),
                ..crate::mesh::Args::defaults(site.clone())
            },
            verbose,
        )?;
        seconds.push(("mesh", t.elapsed().as_secs_f64()));
    }
    Ok(seconds)
}

pub fn run(a: Args, verbose: u8) -> Result<()> {
    let site = a.output.join("site");
    let t = std::time::Instant::now();
    build_site(&site, &a.site, verbose)?;
    let splats = site_splats(&site)?;
    let flythrough = site.join("render/flythrough");
    crate::render::run(crate::render::Args::fly_through(
        splats.clone(),
        site.join("sparse/0"),
        flythrough.clone(),
        a.fly_through_frames,
        a.render_width,
    ))?;
    let run_dir = site.join("runs").join(&a.scenario);
    crate::simulate::run(crate::simulate::Args {
        seed: Some(a.site.seed),
        ..crate::simulate::Args::defaults(&a.scenario, Some(site.clone()), run_dir.clone())
    })?;
    println!("\ndone in {:.0} s. Outputs:", t.elapsed().as_secs_f64());
    println!("  site model      {}", site.join("sparse/0").display());
    println!(
        "  site report     {}",
        site.join("reconstruct.json").display()
    );
    println!("  sparse points   {}", site.join("points.ply").display());
    println!("  splats          {}", splats.display());
    if site.join("train.json").is_file() {
        println!("  training report {}", site.join("train.json").display());
        println!("  held-out views  {}", site.join("train/eval").display());
    }
    if site::Site::exists(&site) {
        println!("  collision mesh  {}", site.join("collision.ply").display());
        println!("  mesh report     {}", site.join("mesh.json").display());
        println!(
            "  mesh top view   {}",
            site.join("mesh/top_view.png").display()
        );
    }
    println!("  fly-through     {}", flythrough.join("rgb").display());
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
