//! `swarmtwin mesh SITE_DIR`: stage 4, the site's collision mesh.
//!
//! 1. Render median depth, alpha and colour of the site's splats from the training views and from virtual views
//!    over the site (a nadir grid and a ring of oblique views at the survey's height) into `SITE/mesh/views/`
//!    (`.npy` float32 camera z, 0 = no surface; `.png` colour) with `SITE/mesh/views.json`.
//! 2. Fuse them (`python -m site_mesh build`: open3d TSDF, marching cubes, trimesh clean-up, decimation) into
//!    `SITE/collision.ply` and `SITE/collision.glb`; with `--reference`, score against a reference cloud.
//! 3. Sample the heightfield (`SITE/heightfield.bin`), leave the floaters out of the splats the site renders
//!    (`SITE/splats_clean.ply`), render a top view and an orthophoto (`SITE/mesh/`), and write `SITE/site.toml` and
//!    `SITE/mesh.json` ([`finish`]).
//!
//! Frames: everything is in the site frame (metric ENU for georeferenced sites); cameras are COLMAP
//! camera-from-world with OpenCV axes, pixel centres at i + 0.5.

mod finish;

pub use finish::orthographic_camera;
pub(crate) use finish::{Cull, Origin, finish_site};

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use glam::Vec3;
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::{Value, json};
use splat_render::cameras::{NamedCamera, read_colmap_cameras};
use splat_render::{Camera, Intrinsics, RenderSettings, RendererKind, SceneRenderer};

#[derive(clap::Args, Clone, serde::Serialize)]
pub struct Args {
    /// A reconstructed, trained site (SITE/sparse/0 and SITE/splats.ply).
    pub site: PathBuf,
    /// Reference point cloud (.laz/.las with a CRS, e.g. shared/datasets/brighton_beach/model.laz) to score the
    /// mesh against (accuracy, completeness, chamfer in mesh.json).
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// TSDF voxel edge in site units (metres for ENU sites); 0 = auto (1/400 of the site's extent, at least 1.5
    /// ground pixels of the rendered views).
    #[arg(long, default_value_t = 0.0)]
    pub voxel_m: f64,
    /// Triangle budget of the collision mesh (quadric decimation).
    #[arg(long, default_value_t = 200_000)]
    pub max_triangles: usize,
    /// Longest side of the rendered depth views, pixels.
    #[arg(long, default_value_t = 480)]
    pub view_size: u32,
    /// Extra views over the site: auto (nadir grid + oblique ring when the photos look down, as in a drone survey),
    /// all, nadir, ring or none.
    #[arg(long, default_value = "auto")]
    pub virtual_views: String,
    /// Extract the surface only where at least this many views saw it (floaters seen once go).
    #[arg(long, default_value_t = 1.5)]
    pub min_weight: f64,
    /// Drop connected components with less than this share of the largest one's area.
    #[arg(long, default_value_t = 0.02)]
    pub min_component: f64,
    /// Splats whose centre lies more than this far above the collision mesh's top surface around them are floaters
    /// (blobs in free air that the few survey views left; a UAV at flying height sees them): the site renders
    /// SITE/splats_clean.ply without them. Site units; a negative value keeps every splat.
    #[arg(long, default_value_t = 2.0, allow_negative_numbers = true)]
    pub floater_clearance_m: f64,
    /// Heightfield cell in site units; 0 = 0.5 m on metric sites, 1/300 of the extent otherwise.
    #[arg(long, default_value_t = 0.0)]
    pub cell_m: f64,
    /// Seed of the mesh's random draws (surface samples for the reference comparison).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Which rasteriser renders the depth views: auto (the wgpu passes on a GPU, the native CPU renderer on a CPU
    /// adapter such as lavapipe or without one), gpu, cpu.
    #[arg(long, default_value_t = RendererKind::Auto)]
    pub renderer: RendererKind,
}

impl Args {
    /// The command's defaults for `site` (what `swarmtwin mesh SITE` runs with).
    pub fn defaults(site: PathBuf) -> Self {
        use clap::Parser;
        #[derive(clap::Parser)]
        struct One {
            #[command(flatten)]
            args: Args,
        }
        let mut a = One::parse_from(["mesh", "."]).args;
        a.site = site;
        a
    }
}

/// One rendered view as `views.json` lists it.
struct View {
    name: String,
    kind: &'static str,
    camera: Camera,
}

/// What the survey looks like: ground height, flying height above it, horizontal extent of the site.
struct Survey {
    ground_z: f32,
    altitude: f32,
    lo: glam::Vec2,
    hi: glam::Vec2,
    looks_down: bool,
}

fn percentile(v: &mut [f32], q: f32) -> f32 {
    v.sort_by(f32::total_cmp);
    v[((v.len() - 1) as f32 * q).round() as usize]
}

fn survey(model: &sparse_model::SparseModel, cams: &[NamedCamera]) -> Result<Survey> {
    let (points, _) = model.point_cloud();
    if points.len() < 10 {
        bail!(
            "the site model has only {} 3-D points: too few to place the mesh's views",
            points.len()
        );
    }
    let mut zs: Vec<f32> = points.iter().map(|p| p.z).collect();
    let mut xs: Vec<f32> = points.iter().map(|p| p.x).collect();
    let mut ys: Vec<f32> = points.iter().map(|p| p.y).collect();
    let ground_z = percentile(&mut zs, 0.5);
    let lo = glam::Vec2::new(percentile(&mut xs, 0.02), percentile(&mut ys, 0.02));
    let hi = glam::Vec2::new(percentile(&mut xs, 0.98), percentile(&mut ys, 0.98));
    let mut heights: Vec<f32> = cams
        .iter()
        .map(|c| c.camera.centre().z - ground_z)
        .collect();
    let altitude = percentile(&mut heights, 0.5).max(1e-3);
    let down = cams.iter().map(|c| -c.camera.rot_cw.row(2).z).sum::<f32>() / cams.len() as f32;
    Ok(Survey {
        ground_z,
        altitude,
        lo,
        hi,
        looks_down: down > 0.5,
    })
}

/// The nadir grid (50 % overlap at the survey's height, at most 49 views) and the oblique ring (12 views).
fn virtual_views(s: &Survey, intr: Intrinsics, which: &str) -> Vec<View> {
    let mut out = Vec::new();
    let z = s.ground_z + s.altitude;
    let centre = (s.lo + s.hi) * 0.5;
    if which == "all" || which == "nadir" {
        let foot = glam::Vec2::new(
            intr.width as f32 * s.altitude / intr.fx,
            intr.height as f32 * s.altitude / intr.fy,
        );
        let size = s.hi - s.lo;
        let mut step = foot * 0.5;
        let n = |step: glam::Vec2| {
            (
                (size.x / step.x).ceil().max(1.0) as usize,
                (size.y / step.y).ceil().max(1.0) as usize,
            )
        };
        while n(step).0 * n(step).1 > 49 {
            step *= 1.2;
        }
        let (nx, ny) = n(step);
        for j in 0..ny {
            for i in 0..nx {
                let p = glam::Vec2::new(
                    centre.x + (i as f32 - (nx - 1) as f32 * 0.5) * step.x,
                    centre.y + (j as f32 - (ny - 1) as f32 * 0.5) * step.y,
                );
                if let Some(camera) = Camera::look_at(
                    Vec3::new(p.x, p.y, z),
                    Vec3::new(p.x, p.y, s.ground_z),
                    Vec3::Y,
                    intr,
                ) {
                    out.push(View {
                        name: format!("nadir_{:03}", out.len()),
                        kind: "nadir",
                        camera,
                    });
                }
            }
        }
    }
    if which == "all" || which == "ring" {
        let r = 0.5 * (s.hi - s.lo).max_element() * 0.5;
        for k in 0..12 {
            let a = k as f32 * std::f32::consts::TAU / 12.0;
            let p = centre + r * glam::Vec2::new(a.cos(), a.sin());
            if let Some(camera) = Camera::look_at(
                Vec3::new(p.x, p.y, z),
                Vec3::new(centre.x, centre.y, s.ground_z),
                Vec3::Z,
                intr,
            ) {
                out.push(View {
                    name: format!("ring_{k:02}"),
                    kind: "oblique",
                    camera,
                });
            }
        }
    }
    out
}

/// A float32 2-D array in NumPy's `.npy` format (version 1.0).
fn write_npy_f32(path: &Path, height: u32, width: u32, data: &[f32]) -> std::io::Result<()> {
    let dict =
        format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({height}, {width}), }}");
    let pad = 64 - (10 + dict.len() + 1) % 64;
    let header = format!("{dict}{}\n", " ".repeat(pad % 64));
    let mut out = Vec::with_capacity(10 + header.len() + data.len() * 4);
    out.extend(b"\x93NUMPY\x01\x00");
    out.extend((header.len() as u16).to_le_bytes());
    out.extend(header.as_bytes());
    for v in data {
        out.extend(v.to_le_bytes());
    }
    let tmp = path.with_extension("npy.tmp");
    std::fs::write(&tmp, out)?;
    std::fs::rename(tmp, path)
}

fn mat4_rows(c: &Camera) -> Vec<Vec<f64>> {
    let m = c.view_matrix();
    (0..4)
        .map(|r| (0..4).map(|k| m.row(r)[k] as f64).collect())
        .collect()
}

fn sanitize(name: &str) -> String {
    let stem = Path::new(name)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| name.to_string());
    stem.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

pub fn run(a: Args, verbose: u8) -> Result<Value> {
    let t0 = Instant::now();
    let site = a.site.clone();
    if !matches!(
        a.virtual_views.as_str(),
        "auto" | "all" | "nadir" | "ring" | "none"
    ) {
        bail!(
            "--virtual-views {:?}: use auto, all, nadir, ring or none",
            a.virtual_views
        );
    }
    if a.view_size < 32 {
        bail!("--view-size {} is too small (at least 32 px)", a.view_size);
    }
    if a.voxel_m < 0.0 || a.cell_m < 0.0 || !a.voxel_m.is_finite() || !a.cell_m.is_finite() {
        bail!("--voxel-m and --cell-m take a positive length (or 0 for auto)");
    }
    if !a.floater_clearance_m.is_finite() {
        bail!(
            "--floater-clearance-m {}: give a height in site units (negative: keep every splat)",
            a.floater_clearance_m
        );
    }
    if let Some(r) = &a.reference
        && !r.is_file()
    {
        bail!("reference cloud {} does not exist", r.display());
    }
    let recon = sparse_model::Reconstruction::open(&site)
        .with_context(|| format!("opening the site {}", site.display()))?;
    let splats_path = site.join("splats.ply");
    if !splats_path.is_file() {
        bail!(
            "{} has no trained splats ({} is missing); run `swarmtwin train {}` first",
            site.display(),
            splats_path.display(),
            site.display()
        );
    }
    let splats = gaussians::read_ply(&splats_path)
        .with_context(|| format!("reading {}", splats_path.display()))?;
    let python = crate::python::interpreter()?;
    crate::python::check(&python, "site_mesh, open3d, trimesh")?;

    // 1. Views.
    let sparse = site.join("sparse/0");
    let train = read_colmap_cameras(&sparse, Some(a.view_size))
        .with_context(|| format!("reading the cameras of {}", sparse.display()))?;
    if train.is_empty() {
        bail!(
            "{} has no registered images to render views from",
            sparse.display()
        );
    }
    let s = survey(&recon.model, &train)?;
    let which = match a.virtual_views.as_str() {
        "auto" if s.looks_down => "all",
        "auto" => "none",
        w => w,
    };
    let first = train[0].camera;
    let intr = Intrinsics {
        fx: first.fx,
        fy: first.fy,
        cx: first.cx,
        cy: first.cy,
        width: first.width,
        height: first.height,
    };
    let mut views: Vec<View> = train
        .iter()
        .map(|c| View {
            name: format!("train_{}", sanitize(&c.name)),
            kind: "train",
            camera: c.camera,
        })
        .collect();
    views.extend(virtual_views(&s, intr, which));
    let extent = (s.hi - s.lo).max_element().max(1e-3);
    let gsd = s.altitude / first.fx.max(1e-6);
    let voxel = if a.voxel_m > 0.0 {
        a.voxel_m
    } else {
        (extent as f64 / 400.0).max(1.5 * gsd as f64)
    };
    let depth_trunc = 3.0 * s.altitude.max(extent);
    // The site's box: what lies beyond it (the far shore an oblique view sees, stray splats under the ground) is not
    // part of the collision mesh.
    let margin = 0.25 * extent;
    let box_lo = Vec3::new(
        s.lo.x - margin,
        s.lo.y - margin,
        s.ground_z - 0.5 * s.altitude,
    );
    let box_hi = Vec3::new(
        s.hi.x + margin,
        s.hi.y + margin,
        s.ground_z + 0.9 * s.altitude,
    );

    let mesh_dir = site.join("mesh");
    let views_dir = mesh_dir.join("views");
    std::fs::create_dir_all(&views_dir)
        .with_context(|| format!("creating {}", views_dir.display()))?;
    let mut renderer = SceneRenderer::new(a.renderer, &splats, Vec::new())?;
    eprintln!(
        "mesh: rendering {} views ({} training, {} virtual) of {} splats on {}; voxel {voxel:.3}",
        views.len(),
        train.len(),
        views.len() - train.len(),
        splats.len(),
        renderer.description()
    );
    let settings = RenderSettings::default();
    let bar = ProgressBar::new(views.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("  render [{bar:30}] {pos}/{len} views {elapsed_precise}")
            .expect("template")
            .progress_chars("=> "),
    );
    let t_render = Instant::now();
    let mut entries = Vec::new();
    let mut valid_pixels = 0usize;
    let mut total_pixels = 0usize;
    for group in views.chunks(8) {
        let cams: Vec<Camera> = group.iter().map(|v| v.camera).collect();
        let frames = renderer.render(&cams, &settings, &[])?;
        for (v, f) in group.iter().zip(&frames) {
            let c = &v.camera;
            let (centre, world_from_cam) = (c.centre(), c.rot_cw.transpose());
            let depth: Vec<f32> = f
                .depth_median
                .iter()
                .zip(&f.alpha)
                .enumerate()
                .map(|(k, (&d, &al))| {
                    if !(d > 0.0 && d < depth_trunc && al >= 0.5) {
                        return 0.0;
                    }
                    let (i, j) = ((k as u32 % f.width) as f32, (k as u32 / f.width) as f32);
                    let ray = Vec3::new((i + 0.5 - c.cx) / c.fx, (j + 0.5 - c.cy) / c.fy, 1.0);
                    let p = centre + world_from_cam * (ray * d);
                    if p.cmpge(box_lo).all() && p.cmple(box_hi).all() {
                        d
                    } else {
                        0.0
                    }
                })
                .collect();
            valid_pixels += depth.iter().filter(|d| **d > 0.0).count();
            total_pixels += depth.len();
            let npy = views_dir.join(format!("{}.npy", v.name));
            write_npy_f32(&npy, f.height, f.width, &depth)
                .with_context(|| format!("writing {}", npy.display()))?;
            let png = views_dir.join(format!("{}.png", v.name));
            splat_render::image_io::write_rgb_png(f, &png)
                .with_context(|| format!("writing {}", png.display()))?;
            entries.push(json!({
                "name": v.name, "kind": v.kind, "width": c.width, "height": c.height,
                "fx": c.fx, "fy": c.fy, "cx": c.cx, "cy": c.cy, "cam_from_world": mat4_rows(c),
                "depth": format!("views/{}.npy", v.name), "rgb": format!("views/{}.png", v.name),
            }));
            bar.inc(1);
        }
    }
    bar.finish();
    let seconds_render = t_render.elapsed().as_secs_f64();
    let frame_json = serde_json::to_value(recon.frame)?;
    let views_json = json!({
        "frame": frame_json,
        "units": site::SiteManifest::units_for(&recon.frame),
        "depth_trunc": depth_trunc,
        "bounds": [box_lo.to_array(), box_hi.to_array()],
        "views": entries,
    });
    crate::write_atomic(
        &mesh_dir.join("views.json"),
        serde_json::to_string_pretty(&views_json)?.as_bytes(),
    )?;
    if valid_pixels == 0 {
        bail!(
            "no rendered view has a surface (every median depth is empty): the splats in {} may be untrained or \
             far from the cameras; look at {} and run `swarmtwin train {}`",
            splats_path.display(),
            views_dir.display(),
            site.display()
        );
    }

    // 2. Fusion (Python).
    let mut cmd = Command::new(&python);
    cmd.args(["-m", "site_mesh", "build"])
        .arg(&site)
        .args(["--voxel-m", &format!("{voxel}")])
        .args(["--max-triangles", &a.max_triangles.to_string()])
        .args(["--min-weight", &a.min_weight.to_string()])
        .args(["--min-component", &a.min_component.to_string()])
        .args(["--seed", &a.seed.to_string(), "--progress", "json"]);
    if let Some(r) = &a.reference {
        cmd.arg("--reference").arg(r);
    }
    for _ in 0..verbose {
        cmd.arg("-v");
    }
    crate::python::run_stage(cmd, &mesh_dir.join("mesh.log"), verbose > 1, "mesh")?;
    let fusion_path = mesh_dir.join("fusion.json");
    let fusion = crate::python::read_report(&fusion_path)?;

    // 3. Heightfield, pictures, manifest.
    let cell = if a.cell_m > 0.0 {
        a.cell_m
    } else if recon.frame.is_metric() {
        0.5
    } else {
        extent as f64 / 300.0
    };
    let cull = (a.floater_clearance_m >= 0.0).then_some(Cull {
        splats: &splats,
        clearance: a.floater_clearance_m as f32,
    });
    let done = finish_site(
        &site,
        recon.frame,
        cell,
        s.ground_z,
        (&mut renderer, a.renderer),
        Origin {
            sparse_model: Some("sparse/0".into()),
            source: None,
            cull,
        },
    )?;
    let (hf, top_path, seconds_heightfield) =
        (done.heightfield, done.top_view, done.seconds_heightfield);
    let floaters = done.floaters;
    let (z_min, z_max) = hf.height_range();

    let mut report = fusion.as_object().cloned().unwrap_or_default();
    let mut seconds = report
        .remove("seconds")
        .and_then(|v| v.as_object().cloned())
        .unwrap_or_default();
    seconds.insert("render".into(), json!(seconds_render));
    seconds.insert("heightfield".into(), json!(seconds_heightfield));
    let total = t0.elapsed().as_secs_f64();
    seconds.insert("total".into(), json!(total));
    report.insert("seconds".into(), json!(total));
    report.insert("seconds_by_step".into(), Value::Object(seconds));
    report.insert("voxel_m".into(), json!(voxel));
    report.insert(
        "valid_depth_share_rendered".into(),
        json!(valid_pixels as f64 / total_pixels.max(1) as f64),
    );
    report.insert(
        "heightfield".into(),
        json!({"cell": cell, "nx": hf.nx, "ny": hf.ny, "unknown_cells": hf.unknown_cells(),
               "z_min": z_min, "z_max": z_max}),
    );
    report.insert(
        "survey".into(),
        json!({"ground_z": s.ground_z, "altitude": s.altitude, "extent": extent,
               "looks_down": s.looks_down, "virtual_views": which}),
    );
    report.insert(
        "floaters".into(),
        json!({"clearance_m": a.floater_clearance_m, "removed": floaters, "splats": splats.len(),
               "rendered": done.splats_file}),
    );
    report.insert("adapter".into(), json!(renderer.description()));
    report.insert("options".into(), serde_json::to_value(&a)?);
    let report = Value::Object(report);
    crate::write_atomic(
        &site.join("mesh.json"),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    let g = |k: &str| report.get(k).cloned().unwrap_or(Value::Null);
    print!(
        "mesh: {} triangles, {} vertices from {} views in {:.0} s",
        g("triangles"),
        g("vertices"),
        g("views"),
        total
    );
    if let Some(r) = report.get("reference") {
        let f = |k: &str| r.get(k).and_then(Value::as_f64).unwrap_or(f64::NAN);
        print!(
            "; against the reference: accuracy {:.2} / completeness {:.2} at 0.5 m, {:.2} / {:.2} at 1 m, chamfer {:.2} m (ICP shift {:.2} m)",
            f("accuracy_0_5m"),
            f("completeness_0_5m"),
            f("accuracy_1m"),
            f("completeness_1m"),
            f("chamfer_m"),
            f("icp_translation_m")
        );
    }
    if let Some(n) = floaters {
        print!(
            "; {n} of {} splats were floaters more than {} m above the surface ({} renders without them)",
            splats.len(),
            a.floater_clearance_m,
            done.splats_file
        );
    }
    println!();
    println!(
        "site: {} (collision.ply, collision.glb, heightfield.bin, {}, site.toml, mesh.json; top view {})",
        site.display(),
        done.splats_file,
        top_path.display()
    );
    std::io::stdout().flush().ok();
    Ok(report)
}
