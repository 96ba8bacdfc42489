//! `swarmtwin dataset SITE_DIR -o OUT_DIR --frames N`: labelled frames of a reconstructed site for training a
//! detector (COCO JSON and YOLO labels, RGB and depth PNGs): see [`perception::dataset`]. Writes
//! `OUT_DIR/dataset.json` (the report) and `OUT_DIR/dataset.toml` (the resolved options); a rerun renders only
//! the frames that are missing.

use std::path::PathBuf;

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use perception::dataset::{CLASSES, DatasetOptions};

#[derive(clap::Args, Clone)]
pub struct Args {
    /// A reconstructed site with splats (`swarmtwin train`; its collision mesh from `swarmtwin mesh` gives the
    /// ground and the visibility of the aircraft).
    pub site: PathBuf,
    /// Dataset folder to write.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Frames to write.
    #[arg(long)]
    pub frames: Option<usize>,
    /// Seed of the frames' placements (default: the options' `seed`).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Conditions, frame by frame in turn, comma-separated: clear, fog, dusk.
    #[arg(long, value_delimiter = ',')]
    pub conditions: Option<Vec<String>>,
    /// Frame size WxH (default the UAV camera's, 256x144).
    #[arg(long)]
    pub size: Option<String>,
    /// Options from a TOML file (`perception::dataset::DatasetOptions`' fields: frames, seed, conditions, camera,
    /// bodies, height_m, objects, distance_m, friend_fraction, fixed_wing_fraction, depth_units_m); flags win.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Which rasteriser renders the frames: auto, gpu, cpu.
    #[arg(long, default_value_t = splat_render::RendererKind::Auto)]
    pub renderer: splat_render::RendererKind,
}

/// The options a run resolves to: the file's (or the defaults), then the flags.
pub fn options(a: &Args) -> Result<DatasetOptions> {
    let mut o: DatasetOptions = match &a.config {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("reading the dataset options {}", p.display()))?;
            toml::from_str(&text).with_context(|| format!("dataset options {}", p.display()))?
        }
        None => DatasetOptions::default(),
    };
    if let Some(n) = a.frames {
        o.frames = n;
    }
    if let Some(s) = a.seed {
        o.seed = s;
    }
    if let Some(c) = &a.conditions {
        o.conditions = c.iter().map(|s| s.trim().to_string()).collect();
    }
    if let Some(size) = &a.size {
        let (w, h) = crate::simulate::parse_camera_size(size)
            .map_err(|e| anyhow::anyhow!("{}", e.to_string().replace("--camera-size", "--size")))?;
        o.camera.width = w;
        o.camera.height = h;
    }
    o.check()?;
    Ok(o)
}

pub fn run(a: Args) -> Result<serde_json::Value> {
    let opts = options(&a)?;
    let splats_path = crate::simulate::site_splats(Some(&a.site))?;
    let splats = gaussians::read_ply(&splats_path)
        .with_context(|| format!("reading the site's splats {}", splats_path.display()))?;
    let site = crate::simulate::site_for_sim(Some(&a.site))?;
    std::fs::create_dir_all(&a.output)
        .with_context(|| format!("creating {}", a.output.display()))?;
    crate::write_atomic(
        &a.output.join("dataset.toml"),
        toml::to_string(&opts)?.as_bytes(),
    )?;
    let bar = ProgressBar::new(opts.frames as u64);
    bar.set_style(
        ProgressStyle::with_template("dataset [{bar:30}] {pos}/{len} frames {elapsed_precise}")
            .expect("valid"),
    );
    let t0 = std::time::Instant::now();
    let w = perception::dataset::write(
        &splats,
        site.obstacles.as_ref(),
        &opts,
        a.renderer,
        &a.output,
        |k| bar.set_position(k as u64),
    )?;
    bar.finish();
    let seconds = t0.elapsed().as_secs_f64();
    let report = serde_json::json!({
        "site": a.site,
        "splats": splats_path,
        "obstacles": site.obstacles.describe(),
        "frames": w.frames,
        "rendered": w.rendered,
        "reused": w.reused,
        "labels": w.labels,
        "per_class": CLASSES.iter().zip(w.per_class).map(|(c, n)| (c.to_string(), serde_json::json!(n))).collect::<serde_json::Map<_, _>>(),
        "width": opts.camera.width,
        "height": opts.camera.height,
        "conditions": opts.conditions,
        "seed": opts.seed,
        "seconds": seconds,
        "frames_per_second": if seconds > 0.0 { w.rendered as f64 / seconds } else { 0.0 },
        "files": {"coco": "annotations.json", "yolo": "data.yaml", "images": "images/", "depth": "depth/", "labels": "labels/"},
    });
    crate::write_atomic(
        &a.output.join("dataset.json"),
        format!("{}\n", serde_json::to_string_pretty(&report)?).as_bytes(),
    )?;
    println!(
        "dataset: {} frames ({} rendered, {} reused), {} boxes ({} foe, {} friend) in {:.1} s",
        w.frames, w.rendered, w.reused, w.labels, w.per_class[0], w.per_class[1], seconds
    );
    println!(
        "dataset: {} (annotations.json COCO, data.yaml + labels/ YOLO, images/, depth/ in {} m steps)",
        a.output.display(),
        opts.depth_units_m
    );
    Ok(report)
}
