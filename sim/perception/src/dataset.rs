//! Labelled frames from a site, for training a detector on the place it will fly: cameras at UAV-like poses over
//! the site (the UAV camera mount, heights above the site's ground, any heading), aircraft placed in view (foes:
//! disturbance-sized, quadrotor or fixed-wing; friends: swarm-UAV-sized quadrotors), rendered with the weather of
//! the frame's condition and the sensor's noise, as camera perception renders them. Each frame's boxes are the
//! bodies' meshes projected into the image and clipped to it, with the class, the distance and the visibility
//! (the fraction of the body's vertices with a clear line of sight from the camera through the site). Everything
//! is drawn from one seeded stream per frame, so a frame's pose, bodies and pixels are the same whatever the
//! number of frames asked for, and a rerun renders only the frames that are missing.

use std::path::{Path, PathBuf};

use glam::Vec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use site::Obstacles;
use splat_render::{Camera, Frame, RenderSettings, RendererKind, SceneRenderer};
use swarm::perception::{Bodies, Body, CameraMount, Conditions};

use crate::bodies::body_mesh;
use crate::conditions::{fog, ray_distance, sensor};
use crate::rig::uav_camera;
use crate::sensor::SKY;

/// What to generate (every field has a default; the CLI saves the resolved options beside the dataset).
#[derive(Debug, Clone, Serialize, serde::Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct DatasetOptions {
    /// Number of frames to write.
    pub frames: usize,
    /// Seed of the frames' placements (each frame draws from its own stream).
    pub seed: u64,
    /// Conditions, in turn frame by frame (clear, fog, dusk).
    pub conditions: Vec<String>,
    /// The camera the frames are rendered with.
    pub camera: CameraMount,
    /// How the aircraft look (size, colour).
    pub bodies: Bodies,
    /// Camera height above the site's ground (metres).
    pub height_m: [f64; 2],
    /// Aircraft per frame, and their distance from the camera (metres).
    pub objects: [usize; 2],
    /// Range of the aircraft's distance from the camera (metres, [min, max]).
    pub distance_m: [f64; 2],
    /// Share of the aircraft that are friends (the rest foes).
    pub friend_fraction: f64,
    /// Share of the foes that are fixed-wing.
    pub fixed_wing_fraction: f64,
    /// Depth PNG units (metres per step; 16 bit: 0.01 reaches 655 m).
    pub depth_units_m: f32,
}

impl Default for DatasetOptions {
    fn default() -> Self {
        Self {
            frames: 200,
            seed: 0,
            conditions: vec!["clear".into()],
            camera: CameraMount::default(),
            bodies: Bodies::default(),
            height_m: [8.0, 30.0],
            objects: [1, 4],
            distance_m: [4.0, 50.0],
            friend_fraction: 0.4,
            fixed_wing_fraction: 0.3,
            depth_units_m: 0.01,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// A config field outside its allowed range (the range as the config reference states it).
    #[error(transparent)]
    Range(#[from] ranges::OutOfRange),
    #[error("dataset option {field}: {message}")]
    Option {
        field: &'static str,
        message: String,
    },
    #[error(transparent)]
    Render(#[from] splat_render::RenderError),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

impl DatasetOptions {
    /// Reject impossible options, naming the field and what it allows.
    pub fn check(&self) -> Result<(), DatasetError> {
        self.check_into(&mut ranges::Ranges::default())
    }

    /// What each field [`check`](Self::check) checks allows, as its error states it (checked on the defaults): what
    /// the config reference prints.
    pub fn allowed_ranges() -> Vec<(String, String)> {
        let mut ranges = ranges::Ranges::default();
        DatasetOptions::default()
            .check_into(&mut ranges)
            .expect("the default dataset options are valid");
        ranges.into_vec()
    }

    fn check_into(&self, ck: &mut ranges::Ranges) -> Result<(), DatasetError> {
        ck.check("frames", self.frames.to_string(), self.frames >= 1, ">= 1")?;
        let unknown = self
            .conditions
            .iter()
            .find(|c| Conditions::preset(c).is_none());
        ck.check(
            "conditions",
            format!("{:?}", self.conditions),
            !self.conditions.is_empty() && unknown.is_none(),
            "one or more of clear, fog, dusk",
        )?;
        let range =
            |v: [f64; 2]| v[0].is_finite() && v[1].is_finite() && 0.0 < v[0] && v[0] <= v[1];
        ck.check(
            "height_m",
            format!("{:?}", self.height_m),
            range(self.height_m),
            "[low, high] with 0 < low <= high",
        )?;
        ck.check(
            "distance_m",
            format!("{:?}", self.distance_m),
            range(self.distance_m),
            "[near, far] with 0 < near <= far",
        )?;
        ck.check(
            "objects",
            format!("{:?}", self.objects),
            self.objects[0] <= self.objects[1],
            "[low, high] with low <= high",
        )?;
        for (field, f) in [
            ("friend_fraction", self.friend_fraction),
            ("fixed_wing_fraction", self.fixed_wing_fraction),
        ] {
            ck.check(field, f.to_string(), (0.0..=1.0).contains(&f), "0..=1")?;
        }
        ck.check(
            "depth_units_m",
            self.depth_units_m.to_string(),
            self.depth_units_m > 0.0,
            "> 0",
        )?;
        Ok(())
    }
}

/// COCO categories (ids from 1) and YOLO classes (from 0), in this order.
pub const CLASSES: [&str; 2] = ["foe", "friend"];

/// One aircraft placed in a frame.
#[derive(Debug, Clone)]
pub struct Placed {
    /// Index into [`CLASSES`].
    pub class: usize,
    pub body: Body,
    pub span_m: f64,
}

/// One labelled box.
#[derive(Debug, Clone, Serialize)]
pub struct Label {
    pub class: usize,
    /// `[x, y, width, height]` in pixels (COCO), clipped to the image.
    pub bbox: [f32; 4],
    /// Range of the aircraft's distance from the camera (metres, [min, max]).
    pub distance_m: f32,
    /// Fraction of the body's vertices in line of sight from the camera (through the site).
    pub visibility: f32,
    /// The body's centre (scene ENU).
    pub position: [f64; 3],
}

/// A frame's draw: its camera, condition and aircraft.
pub struct FrameSpec {
    pub index: usize,
    /// The camera the frames are rendered with.
    pub camera: Camera,
    pub condition: String,
    pub placed: Vec<Placed>,
}

/// The extent of the site in x and y: the 5th to 95th percentile of the splats' positions.
pub fn site_extent(splats: &gaussians::Gaussians) -> [f32; 4] {
    let q = |mut v: Vec<f32>| {
        v.sort_by(f32::total_cmp);
        let at = |p: f32| v[((v.len() - 1) as f32 * p) as usize];
        (at(0.05), at(0.95))
    };
    let (x0, x1) = q(splats.means.iter().map(|m| m.x).collect());
    let (y0, y1) = q(splats.means.iter().map(|m| m.y).collect());
    [x0, y0, x1, y1]
}

/// The draw of frame `index`: a pose over `extent` (x0, y0, x1, y1) at a height above the ground, aircraft at
/// random pixels and distances in front of it, above the ground; from its own seeded stream.
pub fn frame_spec(
    index: usize,
    opts: &DatasetOptions,
    extent: [f32; 4],
    obstacles: &dyn Obstacles,
) -> FrameSpec {
    let mut rng =
        ChaCha8Rng::seed_from_u64(opts.seed ^ (index as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
    let x = rng.random_range(extent[0]..=extent[2].max(extent[0]));
    let y = rng.random_range(extent[1]..=extent[3].max(extent[1]));
    let z = obstacles.ground_z(x, y) as f64 + rng.random_range(opts.height_m[0]..=opts.height_m[1]);
    let heading = rng.random_range(0.0..std::f64::consts::TAU);
    let camera = uav_camera(
        &opts.camera,
        [x as f64, y as f64, z],
        heading,
        opts.bodies.uav_span,
    );
    let n = rng.random_range(opts.objects[0]..=opts.objects[1]);
    let mut placed = Vec::new();
    for _ in 0..n {
        // A few tries for a place above the ground.
        for _ in 0..8 {
            let u = rng.random_range(0.05..0.95) * camera.width as f32;
            let v = rng.random_range(0.05..0.95) * camera.height as f32;
            let d = rng.random_range(opts.distance_m[0]..=opts.distance_m[1]) as f32;
            let ray = camera.ray(u, v);
            let p = camera.centre() + ray * d;
            let friend = rng.random_bool(opts.friend_fraction);
            let fixed_wing = !friend && rng.random_bool(opts.fixed_wing_fraction);
            let span = if friend {
                opts.bodies.uav_span
            } else {
                opts.bodies.disturbance_span
            };
            if obstacles.height_above_ground(p) < span as f32 {
                continue;
            }
            placed.push(Placed {
                class: friend as usize,
                body: Body {
                    position: [p.x as f64, p.y as f64, p.z as f64],
                    heading: rng.random_range(0.0..std::f64::consts::TAU),
                    fixed_wing,
                },
                span_m: span,
            });
            break;
        }
    }
    FrameSpec {
        index,
        camera,
        condition: opts.conditions[index % opts.conditions.len()].clone(),
        placed,
    }
}

/// The labels of a frame: each aircraft's mesh vertices projected (those in front of the camera), their box
/// clipped to the image; aircraft wholly outside it or behind the camera have none.
pub fn labels(spec: &FrameSpec, bodies: &Bodies, obstacles: &dyn Obstacles) -> Vec<Label> {
    let cam = &spec.camera;
    let (w, h) = (cam.width as f32, cam.height as f32);
    let centre = cam.centre();
    spec.placed
        .iter()
        .filter_map(|p| {
            let mesh = body_mesh(&p.body, p.span_m, bodies.colour);
            let mut lo = Vec3::splat(f32::INFINITY).truncate();
            let mut hi = Vec3::splat(f32::NEG_INFINITY).truncate();
            for v in &mesh.positions {
                let q = cam.to_camera(*v);
                if q.z <= 0.05 {
                    return None;
                }
                let (u, vv) = cam.project(q);
                lo = lo.min(glam::Vec2::new(u, vv));
                hi = hi.max(glam::Vec2::new(u, vv));
            }
            let (x0, y0) = (lo.x.clamp(0.0, w), lo.y.clamp(0.0, h));
            let (x1, y1) = (hi.x.clamp(0.0, w), hi.y.clamp(0.0, h));
            if x1 <= x0 || y1 <= y0 {
                return None;
            }
            let clear = mesh
                .positions
                .iter()
                .filter(|v| obstacles.line_of_sight(centre, **v))
                .count();
            let c = Vec3::new(
                p.body.position[0] as f32,
                p.body.position[1] as f32,
                p.body.position[2] as f32,
            );
            Some(Label {
                class: p.class,
                bbox: [x0, y0, x1 - x0, y1 - y0],
                distance_m: c.distance(centre),
                visibility: clear as f32 / mesh.positions.len().max(1) as f32,
                position: p.body.position,
            })
        })
        .collect()
}

/// Render frame `spec` as camera perception sees it (weather, light, sensor noise from the frame's own stream):
/// the frame and its ray distances.
pub fn render_frame(
    renderer: &mut SceneRenderer,
    spec: &FrameSpec,
    opts: &DatasetOptions,
) -> Result<(Frame, Vec<f32>), DatasetError> {
    let meshes: Vec<_> = spec
        .placed
        .iter()
        .map(|p| body_mesh(&p.body, p.span_m, opts.bodies.colour))
        .collect();
    let settings = RenderSettings {
        background: SKY,
        ..Default::default()
    };
    let mut frame = renderer
        .render(std::slice::from_ref(&spec.camera), &settings, &meshes)?
        .remove(0);
    let c = Conditions::preset(&spec.condition).expect("checked");
    let dist = ray_distance(&frame, &spec.camera);
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed ^ 0xda7a ^ (spec.index as u64) << 20);
    fog(&mut frame.rgb, &dist, &c);
    sensor(&mut frame.rgb, spec.camera.width, &c, &mut rng);
    Ok((frame, dist))
}

/// What [`write`] produced.
#[derive(Debug, Clone, Serialize)]
pub struct Written {
    /// Number of frames to write.
    pub frames: usize,
    pub rendered: usize,
    pub reused: usize,
    pub labels: usize,
    pub per_class: [usize; 2],
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> DatasetError + '_ {
    move |source| DatasetError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), DatasetError> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).map_err(io(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io(path))
}

/// Write the dataset into `out`: `images/NNNNNN.png` (RGB), `depth/NNNNNN.png` (16-bit ray distance in
/// `depth_units_m`, 0 for the sky), `labels/NNNNNN.txt` (YOLO: `class cx cy w h`, normalised), `annotations.json`
/// (COCO, with each box's distance and visibility and each image's camera and condition) and `data.yaml` (YOLO).
/// Frames whose image and depth already exist are not rendered again (labels and annotations always are).
/// `progress(done)` after each frame.
pub fn write(
    splats: &gaussians::Gaussians,
    obstacles: &dyn Obstacles,
    opts: &DatasetOptions,
    renderer: RendererKind,
    out: &Path,
    mut progress: impl FnMut(usize),
) -> Result<Written, DatasetError> {
    opts.check()?;
    for d in ["images", "depth", "labels"] {
        std::fs::create_dir_all(out.join(d)).map_err(io(&out.join(d)))?;
    }
    let extent = site_extent(splats);
    let mut scene = SceneRenderer::new(renderer, splats, Vec::new())?;
    let (w, h) = (opts.camera.width as f32, opts.camera.height as f32);
    let mut images = Vec::new();
    let mut annotations = Vec::new();
    let (mut rendered, mut reused, mut per_class) = (0, 0, [0usize; 2]);
    for k in 0..opts.frames {
        let spec = frame_spec(k, opts, extent, obstacles);
        let name = format!("{k:06}");
        let img = out.join("images").join(format!("{name}.png"));
        let dep = out.join("depth").join(format!("{name}.png"));
        if img.is_file() && dep.is_file() {
            reused += 1;
        } else {
            let (frame, dist) = render_frame(&mut scene, &spec, opts)?;
            splat_render::image_io::write_depth_png(
                &dist,
                frame.width,
                frame.height,
                opts.depth_units_m,
                &dep,
            )
            .map_err(io(&dep))?;
            splat_render::image_io::write_rgb_png(&frame, &img).map_err(io(&img))?;
            rendered += 1;
        }
        let labels = labels(&spec, &opts.bodies, obstacles);
        let yolo: String = labels
            .iter()
            .map(|l| {
                let [x, y, bw, bh] = l.bbox;
                format!(
                    "{} {:.6} {:.6} {:.6} {:.6}\n",
                    l.class,
                    (x + 0.5 * bw) / w,
                    (y + 0.5 * bh) / h,
                    bw / w,
                    bh / h
                )
            })
            .collect();
        let txt = out.join("labels").join(format!("{name}.txt"));
        write_atomic(&txt, yolo.as_bytes())?;
        let c = &spec.camera;
        images.push(serde_json::json!({
            "id": k + 1,
            "file_name": format!("images/{name}.png"),
            "depth_file": format!("depth/{name}.png"),
            "width": c.width,
            "height": c.height,
            "conditions": spec.condition,
            "camera": {
                "fx": c.fx, "fy": c.fy, "cx": c.cx, "cy": c.cy,
                "rotation": c.rot_cw.transpose().to_cols_array_2d(),
                "translation": c.t_cw.to_array(),
                "centre": c.centre().to_array(),
            },
        }));
        for l in labels {
            per_class[l.class] += 1;
            annotations.push(serde_json::json!({
                "id": annotations.len() + 1,
                "image_id": k + 1,
                "category_id": l.class + 1,
                "bbox": l.bbox,
                "area": l.bbox[2] * l.bbox[3],
                "iscrowd": 0,
                "distance_m": l.distance_m,
                "visibility": l.visibility,
                "position": l.position,
            }));
        }
        progress(k + 1);
    }
    let n_labels = annotations.len();
    let coco = serde_json::json!({
        "info": {
            "description": "swarmtwin dataset: frames of a reconstructed site with aircraft placed in view",
            "seed": opts.seed,
            "depth_units_m": opts.depth_units_m,
            "frame": "scene ENU (metres); cameras camera-from-world, OpenCV axes; pixels with centres at i + 0.5",
        },
        "images": images,
        "annotations": annotations,
        "categories": CLASSES.iter().enumerate().map(|(i, n)| serde_json::json!({"id": i + 1, "name": n})).collect::<Vec<_>>(),
    });
    write_atomic(
        &out.join("annotations.json"),
        serde_json::to_string(&coco).expect("json").as_bytes(),
    )?;
    let yaml = format!(
        "# YOLO dataset written by swarmtwin dataset\npath: {}\ntrain: images\nval: images\nnames:\n  0: foe\n  1: friend\n",
        out.display()
    );
    write_atomic(&out.join("data.yaml"), yaml.as_bytes())?;
    Ok(Written {
        frames: opts.frames,
        rendered,
        reused,
        labels: n_labels,
        per_class,
    })
}
