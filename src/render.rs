//! `swarmtwin render SPLATS.ply --cameras CAMERAS -o DIR`: offscreen RGB + depth for a set of cameras.
//!
//! Writes `DIR/rgb/<name>.png`, `DIR/depth/<name>.png` (16-bit, `--depth-units-m` metres per step, 0 = no hit;
//! expected camera-z depth, AirSim's `DepthPlanar`), `DIR/render.json` and the resolved `DIR/render.toml`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use glam::Vec3;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use splat_render::cameras::{self, CameraSource, NamedCamera, TrajectoryCameras};
use splat_render::{
    Intrinsics, RenderSettings, RendererKind, SceneRenderer, TriangleMesh, image_io,
};

#[derive(clap::Args, Clone, Serialize)]
pub struct Args {
    /// Gaussian splats: a standard 3DGS PLY (INRIA, Brush, SuperSplat-style files all load). Optional with --site.
    pub splats: Option<PathBuf>,
    /// A site folder: its splats (and, without --cameras, its registered photos as cameras); validated through
    /// its `site.toml` when `swarmtwin mesh` has run.
    #[arg(long)]
    pub site: Option<PathBuf>,
    /// With --site: draw the site's collision mesh too.
    #[arg(long)]
    pub show_collision_mesh: bool,
    /// Cameras: a CAMERAS.json file, a COLMAP model folder (e.g. SITE/sparse/0), or a trajectory .csv (the
    /// simulator's trajectories.csv or any table with t,x,y,z columns).
    ///
    /// CAMERAS.json: {"cameras": [{"name", "width", "height", intrinsics "fx","fy","cx","cy" or "fov_deg",
    /// pose "cam_from_world": {"rotation_wxyz", "translation"} (COLMAP camera-from-world) or "position" +
    /// "look_at" (+ "up", default [0,0,1])}]}, scene frame (ENU metres for georeferenced sites).
    #[arg(long, required_unless_present = "site")]
    pub cameras: Option<PathBuf>,
    /// Output folder.
    #[arg(short, long)]
    pub output: PathBuf,
    /// COLMAP models: scale the cameras down to at most this width. Trajectories: the image width.
    #[arg(long)]
    pub width: Option<u32>,
    /// Trajectories: the image height.
    #[arg(long, default_value_t = 144)]
    pub height: u32,
    /// Trajectories: horizontal field of view in degrees (AirSim's default camera: 90).
    #[arg(long, default_value_t = 90.0)]
    pub fov_deg: f32,
    /// Trajectories: camera tilt below the heading, degrees.
    #[arg(long, default_value_t = 20.0)]
    pub pitch_deg: f32,
    /// Trajectories from the simulator: the UAV to ride along with (default: the first).
    #[arg(long)]
    pub uav: Option<u32>,
    /// Trajectories: keep every N-th point.
    #[arg(long, default_value_t = 1)]
    pub stride: usize,
    /// COLMAP models: render N frames of a smooth fly-through along the registered images instead of the images.
    #[arg(long)]
    pub fly_through: Option<usize>,
    /// Background colour r,g,b in 0..1.
    #[arg(long, value_delimiter = ',', default_values_t = [0.0f32, 0.0, 0.0])]
    pub background: Vec<f32>,
    /// Cameras rendered per batch (one GPU submission on the GPU path).
    #[arg(long, default_value_t = 20)]
    pub batch: usize,
    /// Depth PNG units: metres per 16-bit step (0.01: centimetres, up to 655 m).
    #[arg(long, default_value_t = 0.01)]
    pub depth_units_m: f32,
    /// Skip the depth PNGs.
    #[arg(long)]
    pub no_depth: bool,
    /// Draw this mesh (.ply or .obj, e.g. a site's collision.ply) depth-tested against the splats.
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    /// Near clipping distance in metres.
    #[arg(long, default_value_t = 0.01)]
    pub near: f32,
    /// Which rasteriser: auto (the wgpu passes on a GPU, the native CPU renderer on a CPU adapter such as
    /// lavapipe or without one), gpu, cpu.
    #[arg(long, default_value_t = RendererKind::Auto)]
    pub renderer: RendererKind,
}

impl Args {
    /// A fly-through of `frames` frames along a COLMAP model's images, `width` pixels wide, with default settings.
    pub fn fly_through(
        splats: PathBuf,
        model: PathBuf,
        output: PathBuf,
        frames: usize,
        width: u32,
    ) -> Self {
        Self {
            splats: Some(splats),
            site: None,
            show_collision_mesh: false,
            cameras: Some(model),
            output,
            width: Some(width),
            height: 144,
            fov_deg: 90.0,
            pitch_deg: 20.0,
            uav: None,
            stride: 1,
            fly_through: Some(frames),
            background: vec![0.0; 3],
            batch: 20,
            depth_units_m: 0.01,
            no_depth: false,
            mesh: None,
            near: 0.01,
            renderer: RendererKind::Auto,
        }
    }
}

#[derive(Serialize)]
struct Report {
    frames: usize,
    width: u32,
    height: u32,
    /// Frames per second of rendering (and, on the GPU path, read-back; PNG writing excluded).
    frames_per_second: f64,
    /// The path that rendered (`gpu` or `cpu`).
    renderer: String,
    /// Which path rendered and why (the adapter on the GPU path).
    adapter: String,
    splats: usize,
    sh_degree: u32,
    cameras: String,
    /// Every distinct frame size when the cameras differ.
    sizes: Vec<[u32; 2]>,
    rgb_dir: String,
    depth_dir: Option<String>,
    depth: &'static str,
    depth_png_units_m: f32,
    background: [f32; 3],
    seconds_render: f64,
    seconds_total: f64,
    names: Vec<String>,
}

/// What to render: the splats file, the cameras' source and the mesh, from the flags and the site.
struct Inputs {
    splats: PathBuf,
    cameras: PathBuf,
    mesh: Option<PathBuf>,
}

fn inputs(a: &Args) -> Result<Inputs> {
    let Some(dir) = &a.site else {
        if a.show_collision_mesh {
            bail!("--show-collision-mesh needs --site");
        }
        return Ok(Inputs {
            splats: a
                .splats
                .clone()
                .context("give a splats .ply file, or --site SITE_DIR")?,
            cameras: a.cameras.clone().context("give --cameras")?,
            mesh: a.mesh.clone(),
        });
    };
    let f = site_files(dir, a.show_collision_mesh)?;
    Ok(Inputs {
        splats: a.splats.clone().unwrap_or(f.splats),
        cameras: match (a.cameras.clone(), f.model) {
            (Some(c), _) => c,
            (None, Some(m)) => m,
            (None, None) => bail!(
                "site {} was imported from a survey product and has no photos, so no default cameras: give \
                 --cameras (a CAMERAS.json, a COLMAP model or a trajectory .csv)",
                dir.display()
            ),
        },
        mesh: f.collision.or_else(|| a.mesh.clone()),
    })
}

/// What a site folder renders: its splats, its sparse model (the default cameras) and, when asked for, its
/// collision mesh (validated through `site.toml` when `swarmtwin mesh` has run).
struct SiteFiles {
    splats: PathBuf,
    /// None for an imported site (no photos).
    model: Option<PathBuf>,
    collision: Option<PathBuf>,
}

fn site_files(dir: &Path, show_collision_mesh: bool) -> Result<SiteFiles> {
    let (splats, model, collision) = if site::Site::exists(dir) {
        let s = site::Site::open(dir)?;
        (
            s.splats_path(),
            s.sparse_model_path(),
            Some(s.collision_mesh_path()),
        )
    } else {
        let splats = dir.join("splats.ply");
        if !splats.is_file() {
            bail!(
                "site {} has no splats ({} is missing): run `swarmtwin train {}`",
                dir.display(),
                splats.display(),
                dir.display()
            );
        }
        (splats, Some(dir.join("sparse/0")), None)
    };
    let collision = match (show_collision_mesh, collision) {
        (true, Some(c)) => Some(c),
        (true, None) => bail!(
            "site {} has no collision mesh yet: run `swarmtwin mesh {}`",
            dir.display(),
            dir.display()
        ),
        (false, _) => None,
    };
    Ok(SiteFiles {
        splats,
        model,
        collision,
    })
}

fn load_cameras(a: &Args, source_path: &Path) -> Result<Vec<NamedCamera>> {
    let source = CameraSource::detect(source_path)?;
    let cams = match &source {
        CameraSource::Json(p) => cameras::read_cameras_json(p)?,
        CameraSource::Colmap(p) => {
            let cams = cameras::read_colmap_cameras(p, a.width)?;
            match a.fly_through {
                Some(n) if n >= 1 => cameras::fly_through(&cams, n),
                Some(_) => bail!("--fly-through needs at least 1 frame"),
                None => cams,
            }
        }
        CameraSource::Trajectory(p) => {
            let width = a.width.unwrap_or(256);
            if !(a.fov_deg > 0.0 && a.fov_deg < 180.0) {
                bail!("--fov-deg {} must be between 0 and 180", a.fov_deg);
            }
            cameras::read_trajectory(
                p,
                &TrajectoryCameras {
                    intrinsics: Intrinsics::from_fov(width, a.height, a.fov_deg),
                    pitch_deg: a.pitch_deg,
                    uav: a.uav,
                    stride: a.stride,
                },
            )?
        }
    };
    if a.fly_through.is_some() && !matches!(source, CameraSource::Colmap(_)) {
        bail!("--fly-through needs a COLMAP model folder as --cameras");
    }
    Ok(cams)
}

/// Splats (and a mesh, if any) loaded once on the path `renderer` resolves to, rendering camera batches: what
/// `swarmtwin render` and the Python package's `Site.render` draw with.
pub struct Scene {
    renderer: SceneRenderer,
    pub splats: usize,
    pub sh_degree: u32,
}

impl Scene {
    /// Read `splats` (a 3DGS PLY) and `mesh` (.ply / .obj) and load them for `renderer`.
    pub fn open(splats: &Path, mesh: Option<&Path>, renderer: RendererKind) -> Result<Self> {
        let g = gaussians::read_ply(splats)
            .with_context(|| format!("reading splats {}", splats.display()))?;
        let meshes = match mesh {
            Some(p) => vec![load_mesh(p)?],
            None => Vec::new(),
        };
        Ok(Self {
            renderer: SceneRenderer::new(renderer, &g, meshes)?,
            splats: g.len(),
            sh_degree: g.sh_degree,
        })
    }

    /// The scene of a site folder: its splats (validated through `site.toml` when `swarmtwin mesh` has run),
    /// with its collision mesh drawn when `show_collision_mesh`.
    pub fn of_site(dir: &Path, show_collision_mesh: bool, renderer: RendererKind) -> Result<Self> {
        let f = site_files(dir, show_collision_mesh)?;
        Self::open(&f.splats, f.collision.as_deref(), renderer)
    }

    /// Which path renders and why.
    pub fn adapter_description(&self) -> String {
        self.renderer.description().to_string()
    }

    /// `gpu` or `cpu`.
    pub fn path(&self) -> splat_render::RenderPath {
        self.renderer.path()
    }

    /// Render `cameras` in batches of `batch`; frames in camera order.
    pub fn render(
        &mut self,
        cameras: &[splat_render::Camera],
        settings: &RenderSettings,
        batch: usize,
    ) -> Result<Vec<splat_render::Frame>> {
        let mut out = Vec::with_capacity(cameras.len());
        for group in cameras.chunks(batch.max(1)) {
            out.extend(self.renderer.render(group, settings, &[])?);
        }
        Ok(out)
    }
}

fn load_mesh(path: &Path) -> Result<TriangleMesh> {
    let mesh = site::SiteMesh::load(path)?;
    let (positions, triangles) = mesh.triangles();
    Ok(TriangleMesh {
        positions,
        triangles,
        colour: Vec3::new(0.75, 0.75, 0.8),
    })
}

/// The render settings of `a`'s flags (near plane, background).
pub fn settings(a: &Args) -> RenderSettings {
    RenderSettings {
        near: a.near,
        background: Vec3::new(a.background[0], a.background[1], a.background[2]),
        ..Default::default()
    }
}

pub fn run(a: Args) -> Result<serde_json::Value> {
    let t0 = Instant::now();
    if a.background.len() != 3 || a.background.iter().any(|v| !(0.0..=1.0).contains(v)) {
        bail!("--background takes three values in 0..1, e.g. 0,0,0");
    }
    if !(a.depth_units_m > 0.0 && a.depth_units_m.is_finite()) {
        bail!("--depth-units-m must be a positive number of metres");
    }
    if a.batch == 0 {
        bail!("--batch must be at least 1");
    }
    let inp = inputs(&a)?;
    let cams = load_cameras(&a, &inp.cameras)?;
    let mut scene = Scene::open(&inp.splats, inp.mesh.as_deref(), a.renderer)?;
    eprintln!(
        "rendering {} cameras of {} splats on {}",
        cams.len(),
        scene.splats,
        scene.adapter_description()
    );
    let settings = settings(&a);
    let rgb_dir = a.output.join("rgb");
    let depth_dir = a.output.join("depth");
    std::fs::create_dir_all(&rgb_dir).with_context(|| format!("creating {}", rgb_dir.display()))?;
    if !a.no_depth {
        std::fs::create_dir_all(&depth_dir)?;
    }
    let bar = ProgressBar::new(cams.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("render {bar:30} {pos}/{len} frames  {per_sec}  eta {eta}")
            .expect("template"),
    );
    let mut render_seconds = 0.0;
    for group in cams.chunks(a.batch) {
        let cameras: Vec<_> = group.iter().map(|c| c.camera).collect();
        let t = Instant::now();
        let frames = scene.render(&cameras, &settings, a.batch)?;
        render_seconds += t.elapsed().as_secs_f64();
        for (nc, f) in group.iter().zip(&frames) {
            let png = rgb_dir.join(format!("{}.png", nc.name));
            image_io::write_rgb_png(f, &png)
                .with_context(|| format!("writing {}", png.display()))?;
            if !a.no_depth {
                let d = depth_dir.join(format!("{}.png", nc.name));
                image_io::write_depth_png(&f.depth, f.width, f.height, a.depth_units_m, &d)
                    .with_context(|| format!("writing {}", d.display()))?;
            }
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    let mut sizes: Vec<[u32; 2]> = cams
        .iter()
        .map(|c| [c.camera.width, c.camera.height])
        .collect();
    sizes.sort();
    sizes.dedup();
    let report = Report {
        frames: cams.len(),
        width: cams[0].camera.width,
        height: cams[0].camera.height,
        frames_per_second: cams.len() as f64 / render_seconds.max(1e-9),
        renderer: scene.path().to_string(),
        adapter: scene.adapter_description(),
        splats: scene.splats,
        sh_degree: scene.sh_degree,
        cameras: inp.cameras.display().to_string(),
        sizes,
        rgb_dir: rgb_dir.display().to_string(),
        depth_dir: (!a.no_depth).then(|| depth_dir.display().to_string()),
        depth: "expected camera-space z (AirSim DepthPlanar), 16-bit PNG, 0 = no hit",
        depth_png_units_m: a.depth_units_m,
        background: [a.background[0], a.background[1], a.background[2]],
        seconds_render: render_seconds,
        seconds_total: t0.elapsed().as_secs_f64(),
        names: cams.iter().map(|c| c.name.clone()).collect(),
    };
    let json = serde_json::to_value(&report)?;
    crate::write_atomic(
        &a.output.join("render.toml"),
        toml::to_string(&a)?.as_bytes(),
    )?;
    crate::write_atomic(
        &a.output.join("render.json"),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    eprintln!(
        "{} frames at {:.1} frames/s -> {}",
        report.frames,
        report.frames_per_second,
        a.output.join("render.json").display()
    );
    Ok(json)
}
