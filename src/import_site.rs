//! `swarmtwin import-site -o SITE_DIR --pointcloud FILE | --dem FILE [--ortho FILE] | --mesh FILE | --tiles
//! tileset.json`: a site from a survey product the user already has, instead of from photos.
//!
//! 1. `python -m site_mesh import` (laspy, rasterio, pyproj, trimesh): the source through its CRS to WGS84 and on
//!    to a local metric ENU frame about its centre (or `--origin`); the surface samples (SITE/import/samples.ply)
//!    and the collision surface (SITE/import/surface.{ply,glb}: a 2.5-D grid over a cloud's or a DEM's samples, a
//!    mesh or a tileset's meshes themselves); SITE/import/survey.json.
//! 2. Splats from the samples: a point cloud's points become isotropic Gaussians sized by their local spacing (the
//!    3 nearest neighbours, as splat training initialises), a DEM's grid samples and a mesh's surface samples flat
//!    Gaussians along the surface, coloured by the draped orthophoto or the mesh's texture. `swarmtwin train` cannot refine them yet (it needs photos).
//! 3. The collision mesh is the surface; then the heightfield, the orthophoto and top view, and site.toml with the
//!    source and its CRS, as `swarmtwin mesh` writes them ([`crate::mesh::finish_site`]).
//!
//! The result is a site like any other: `render`, `simulate --site`, `validate`, `serve`, `dataset` and the Python
//! `Site` take it unchanged. Frames: ENU metres (x east, y north, z up) about the origin in site.toml.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use glam::Vec3;
use serde_json::{Value, json};
use site::manifest::SiteSource;
use splat_render::{RendererKind, SceneRenderer};

#[derive(clap::Args, Clone, serde::Serialize)]
pub struct Args {
    /// A LAS/LAZ point cloud (LiDAR or photogrammetric) in the CRS its header names (or --crs); its RGB where
    /// present.
    #[arg(long, required_unless_present_any = ["dem", "mesh", "tiles"], conflicts_with_all = ["dem", "mesh", "tiles"])]
    pub pointcloud: Option<PathBuf>,
    /// A GeoTIFF elevation model (DEM or DSM; band 1, nodata masked) in the CRS it names (or --crs).
    #[arg(long, required_unless_present_any = ["pointcloud", "mesh", "tiles"], conflicts_with_all = ["mesh", "tiles"])]
    pub dem: Option<PathBuf>,
    /// A GeoTIFF orthophoto draped on --dem (any CRS: its pixels are looked up through it).
    #[arg(long, requires = "dem")]
    pub ortho: Option<PathBuf>,
    /// A textured or vertex-coloured mesh (OBJ, glTF/GLB, PLY; a photogrammetry export), georeferenced by the
    /// metadata.xml beside it (its SRS and SRSOrigin) or a glTF's CESIUM_RTC centre (ECEF), else by --crs (its
    /// vertices in that CRS) or --origin (local metres east, north and up of it). It is its own collision mesh.
    #[arg(long, required_unless_present_any = ["pointcloud", "dem", "tiles"], conflicts_with = "tiles")]
    pub mesh: Option<PathBuf>,
    /// The mesh's up axis: y or z (default: y for glTF, as its specification has it; z for OBJ and PLY).
    #[arg(long, requires = "mesh", value_parser = ["y", "z"])]
    pub up: Option<String>,
    /// A 3D Tiles tileset.json (1.0 b3dm or 1.1 glb content; each tile's ECEF transform chained down the tree).
    #[arg(long, required_unless_present_any = ["pointcloud", "dem", "mesh"])]
    pub tiles: Option<PathBuf>,
    /// Only the part of --tiles inside WEST,SOUTH,EAST,NORTH (degrees): whole triangles inside it are kept.
    #[arg(long, requires = "tiles")]
    pub region: Option<String>,
    /// Take --tiles down to this geometric error (m) and no finer; default the finest level.
    #[arg(long, requires = "tiles")]
    pub max_error: Option<f64>,
    /// A site to embed in the imported surround (a photo site, or another imported one): the surround is placed in
    /// its ENU frame, shifted onto it by a translation-only ICP where both have surface, and left out inside its
    /// footprint, where the site's own splats and collision mesh are kept.
    #[arg(long, conflicts_with = "origin")]
    pub around: Option<PathBuf>,
    /// With --around: the surround's splats fade in over this width outside the site's footprint (m).
    #[arg(long, default_value_t = 3.0, requires = "around")]
    pub blend_m: f64,
    /// The source's CRS when the file names none (e.g. EPSG:32615); it overrides the file's own.
    #[arg(long)]
    pub crs: Option<String>,
    /// The ENU origin as LAT,LON,ALT (degrees, degrees, metres); default the source's centre at its median height.
    #[arg(long)]
    pub origin: Option<String>,
    /// Grid cell of the collision surface of a cloud or a DEM, metres; the heightfield is sampled at half of it.
    #[arg(long, default_value_t = 0.5)]
    pub cell_m: f64,
    /// Holes in the surface up to this far from a sample are filled from the nearest one, metres; beyond, the
    /// surface stops (the source did not cover it).
    #[arg(long, default_value_t = 2.0)]
    pub fill_m: f64,
    /// At most about this many samples become splats: a cloud is thinned to one point per cell of a voxel grid
    /// sized to it (its collision surface still comes from every point), a DEM is strided, a mesh sampled. The CPU
    /// renderer's frame rate falls with the splats: 50,000 keeps 20 cameras at 256x144 near 60 frames/s on 2 cores.
    #[arg(long, default_value_t = 50_000)]
    pub max_points: usize,
    /// Triangle budget of the collision mesh (quadric decimation).
    #[arg(long, default_value_t = 200_000)]
    pub max_triangles: usize,
    /// Seed of the subsample.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Site folder to write: site.toml, splats.ply, collision.{ply,glb}, heightfield.bin, import.json.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Which rasteriser renders the orthophoto: auto, gpu, cpu.
    #[arg(long, default_value_t = RendererKind::Auto)]
    pub renderer: RendererKind,
}

/// The sample properties `python -m site_mesh import` writes beside x, y, z.
const SAMPLE_PROPERTIES: [&str; 8] = [
    "red", "green", "blue", "nx", "ny", "nz", "spacing", "opacity",
];

pub fn run(a: Args, verbose: u8) -> Result<Value> {
    let t0 = Instant::now();
    let site = a.output.clone();
    for (flag, v) in [("--cell-m", a.cell_m), ("--fill-m", a.fill_m)] {
        if !(v.is_finite() && v > 0.0) {
            bail!("{flag} {v}: give a positive length in metres, e.g. 0.5");
        }
    }
    let source_path = [&a.pointcloud, &a.dem, &a.mesh, &a.tiles]
        .into_iter()
        .find_map(|p| p.clone())
        .expect("clap requires one source");
    for p in [Some(&source_path), a.ortho.as_ref()].into_iter().flatten() {
        if !p.is_file() {
            bail!(
                "{} does not exist: give the survey product's path",
                p.display()
            );
        }
    }
    if a.around.as_deref() == Some(site.as_path()) {
        bail!(
            "--around {0} and -o {0}: write the composite into a new folder",
            site.display()
        );
    }
    if site::Site::exists(&site) && !imported(&site) {
        bail!(
            "{} is a site built from photos: import into a new folder (to embed it in the surround, give \
             `--around {}`)",
            site.display(),
            site.display()
        );
    }
    let import_dir = site.join("import");
    std::fs::create_dir_all(&import_dir)
        .with_context(|| format!("creating {}", import_dir.display()))?;
    let python = crate::python::interpreter()?;
    crate::python::check(
        &python,
        if a.dem.is_some() {
            "site_mesh, trimesh, pyproj, rasterio"
        } else {
            "site_mesh, trimesh, pyproj, laspy, PIL"
        },
    )?;

    // 1. The source in ENU, its samples and surface (Python).
    let t_py = Instant::now();
    let mut cmd = Command::new(&python);
    cmd.args(["-m", "site_mesh", "import"]).arg(&site);
    if let Some(p) = &a.pointcloud {
        cmd.arg("--pointcloud").arg(p);
    }
    if let Some(p) = &a.dem {
        cmd.arg("--dem").arg(p);
    }
    if let Some(p) = &a.ortho {
        cmd.arg("--ortho").arg(p);
    }
    if let Some(p) = &a.mesh {
        cmd.arg("--mesh").arg(p);
    }
    if let Some(u) = &a.up {
        cmd.args(["--up", u]);
    }
    if let Some(p) = &a.tiles {
        cmd.arg("--tiles").arg(p);
    }
    if let Some(r) = &a.region {
        cmd.args(["--region", r]);
    }
    if let Some(e) = a.max_error {
        cmd.args(["--max-error", &e.to_string()]);
    }
    if let Some(inner) = &a.around {
        cmd.arg("--around")
            .arg(inner)
            .args(["--blend-m", &a.blend_m.to_string()]);
    }
    if let Some(c) = &a.crs {
        cmd.args(["--crs", c]);
    }
    if let Some(o) = &a.origin {
        cmd.args(["--origin", o]);
    }
    cmd.args(["--cell-m", &a.cell_m.to_string()])
        .args(["--fill-m", &a.fill_m.to_string()])
        .args(["--max-points", &a.max_points.to_string()])
        .args(["--max-triangles", &a.max_triangles.to_string()])
        .args(["--seed", &a.seed.to_string(), "--progress", "json"]);
    for _ in 0..verbose {
        cmd.arg("-v");
    }
    crate::python::run_stage(cmd, &import_dir.join("import.log"), verbose > 1, "import")?;
    let survey_path = import_dir.join("survey.json");
    let survey = crate::python::read_report(&survey_path)?;
    let frame: sparse_model::SiteFrame = serde_json::from_value(survey["frame"].clone())
        .with_context(|| format!("{}: its `frame`", survey_path.display()))?;
    let seconds_python = t_py.elapsed().as_secs_f64();

    // 2. Splats from the samples.
    let t_splats = Instant::now();
    let samples_path = import_dir.join("samples.ply");
    let samples = site::ply::read_ply_vertices(&samples_path, &SAMPLE_PROPERTIES)?;
    let kind = survey["source"]["kind"].as_str().unwrap_or("").to_string();
    let mut splats = splats_from_samples(&kind, &samples);
    let mut sparse_model = None;
    if let Some(inner_dir) = &a.around {
        // The inner site's own splats win inside its footprint; its cameras come along.
        let inner = site::Site::open(inner_dir)
            .with_context(|| format!("opening --around {}", inner_dir.display()))?;
        let mut joined = gaussians::read_ply(&inner.splats_path())
            .with_context(|| format!("reading {}", inner.splats_path().display()))?;
        joined.extend_from(&splats);
        splats = joined;
        if let Some(model) = inner.sparse_model_path() {
            copy_dir(&model, &site.join("sparse/0"))?;
            sparse_model = Some(PathBuf::from("sparse/0"));
        }
    }
    let splats_path = site.join("splats.ply");
    let tmp = site.join("splats.tmp.ply");
    let comment = format!("swarmtwin import-site from {}", source_path.display());
    gaussians::write_ply(&tmp, &splats, &[&comment])
        .with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, &splats_path)?;
    let seconds_splats = t_splats.elapsed().as_secs_f64();

    // 3. Collision mesh, heightfield, pictures, manifest.
    for (from, to) in [
        ("surface.ply", "collision.ply"),
        ("surface.glb", "collision.glb"),
    ] {
        // Under a temporary name, then renamed: an interrupted import leaves no half-copied mesh.
        let (tmp, dst) = (site.join(format!("{to}.tmp")), site.join(to));
        std::fs::copy(import_dir.join(from), &tmp)
            .and_then(|_| std::fs::rename(&tmp, &dst))
            .with_context(|| format!("copying {from} to {}", dst.display()))?;
    }
    let mut zs: Vec<f32> = samples.vertices.iter().map(|p| p.z).collect();
    zs.sort_by(f32::total_cmp);
    let ground_z = zs[zs.len() / 2];
    let mut renderer = SceneRenderer::new(a.renderer, &splats, Vec::new())?;
    // The heightfield at half the surface's cell, so that it follows the surface's steps (a roof's edge, a tree's)
    // rather than smearing them over a whole cell.
    let hf_cell = a.cell_m / 2.0;
    let source = SiteSource {
        kind: kind.clone(),
        path: source_path.clone(),
        crs: survey["source"]["crs"].as_str().unwrap_or("").to_string(),
        vertical: survey["source"]["vertical"]
            .as_str()
            .unwrap_or("")
            .to_string(),
        around: a.around.clone(),
    };
    let done = crate::mesh::finish_site(
        &site,
        frame,
        hf_cell,
        ground_z,
        (&mut renderer, a.renderer),
        crate::mesh::Origin {
            sparse_model,
            source: Some(source),
            cull: None,
        },
    )?;
    let hf = &done.heightfield;
    let (z_min, z_max) = hf.height_range();
    let total = t0.elapsed().as_secs_f64();
    let report = json!({
        "source": survey["source"],
        "frame": survey["frame"],
        "samples": samples.vertices.len(),
        "splats": splats.len(),
        "splat_kind": if kind == "pointcloud" { "isotropic" } else { "flat" },
        "surface": survey["surface"],
        "enu_bounds": survey["enu_bounds"],
        "composite": survey.get("composite").cloned().unwrap_or(Value::Null),
        "heightfield": {"cell": hf_cell, "nx": hf.nx, "ny": hf.ny, "unknown_cells": hf.unknown_cells(),
                        "z_min": z_min, "z_max": z_max},
        "seconds": {"python": seconds_python, "splats": seconds_splats,
                    "heightfield": done.seconds_heightfield, "total": total},
        "adapter": renderer.description(),
        "options": serde_json::to_value(&a)?,
    });
    crate::write_atomic(
        &site.join("import.json"),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    println!(
        "import-site: {} {} -> {} splats, {} collision triangles, heightfield {} x {} ({:.0} s)",
        kind,
        source_path.display(),
        splats.len(),
        survey["surface"]["triangles"],
        hf.nx,
        hf.ny,
        total
    );
    println!(
        "site: {} (site.toml, splats.ply, collision.ply, heightfield.bin, import.json; orthophoto {}, top view {})",
        site.display(),
        done.orthophoto.display(),
        done.top_view.display()
    );
    std::io::stdout().flush().ok();
    Ok(report)
}

fn copy_dir(from: &Path, to: &Path) -> Result<()> {
    std::fs::create_dir_all(to).with_context(|| format!("creating {}", to.display()))?;
    for e in std::fs::read_dir(from).with_context(|| format!("reading {}", from.display()))? {
        let e = e?;
        if e.file_type()?.is_file() {
            std::fs::copy(e.path(), to.join(e.file_name()))
                .with_context(|| format!("copying {}", e.path().display()))?;
        }
    }
    Ok(())
}

/// Whether the site in `dir` was imported (its site.toml names a source).
pub fn imported(dir: &Path) -> bool {
    std::fs::read_to_string(site::SiteManifest::path(dir))
        .ok()
        .and_then(|t| toml::from_str::<site::SiteManifest>(&t).ok())
        .is_some_and(|m| m.source.is_some())
}

/// A point cloud's samples as isotropic splats sized by their local spacing; a DEM's or a mesh's as flat splats
/// along the surface. Opacity 0.9: they are the site's final appearance, not a training start.
pub fn splats_from_samples(kind: &str, s: &site::ply::PlyVertices) -> gaussians::Gaussians {
    let mut g = splats_of(kind, s);
    // A composite's seam: the sample's opacity multiplier (1 elsewhere) on the splat's own opacity.
    for (i, row) in s.extra.iter().enumerate() {
        let fade = row[7].clamp(0.0, 1.0);
        if fade < 1.0 {
            let o = (g.opacity(i) * fade).clamp(1e-4, 1.0 - 1e-4);
            g.opacity_logits[i] = (o / (1.0 - o)).ln();
        }
    }
    g
}

/// The imported splats' activated opacity.
const OPACITY: f32 = 0.9;

fn splats_of(kind: &str, s: &site::ply::PlyVertices) -> gaussians::Gaussians {
    let colour = |r: &Vec<f32>| Vec3::new(r[0], r[1], r[2]) / 255.0;
    let colours: Vec<Vec3> = s.extra.iter().map(colour).collect();
    if kind != "pointcloud" {
        let normals: Vec<Vec3> = s
            .extra
            .iter()
            .map(|r| Vec3::new(r[3], r[4], r[5]))
            .collect();
        let spacing: Vec<f32> = s.extra.iter().map(|r| r[6]).collect();
        gaussians::init::flat_from_samples(
            &s.vertices,
            &normals,
            &colours,
            &spacing,
            &gaussians::init::FlatSettings {
                opacity: OPACITY,
                ..Default::default()
            },
        )
    } else {
        let settings = gaussians::init::InitSettings {
            init_scale: 0.7,
            init_opacity: OPACITY,
            sh_degree: 0,
        };
        let mut g = gaussians::init::from_points(&s.vertices, &colours, &settings);
        // An isolated point's neighbours are far: cap its splat at 3 times the median size, so strays do not
        // become haze over the site.
        let mut sizes: Vec<f32> = g.log_scales.iter().map(|l| l.x).collect();
        sizes.sort_by(f32::total_cmp);
        if let Some(&median) = sizes.get(sizes.len() / 2) {
            let cap = median + 3f32.ln();
            for l in &mut g.log_scales {
                *l = l.min(glam::Vec3::splat(cap));
            }
        }
        g
    }
}
