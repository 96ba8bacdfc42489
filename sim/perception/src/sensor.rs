//! [`CameraSensor`]: the `swarm` sensor that renders every UAV's camera from the site and detects in the frames.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::Vec3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use site::Obstacles;
use splat_render::{Camera, RenderSettings, RendererKind, SceneRenderer};
use swarm::perception::{Detection, PerceptionConfig, Sensor, SensorInput};

use crate::bodies::body_mesh;
use crate::conditions::{fog, ray_distance, sensor};
use crate::detect::{Blob, Sighting, friend_or_foe, mark_masked, sightings};
use crate::detector::{Detector, DetectorError, FrameInput};
use crate::rig::uav_camera;
use crate::score::{Scorer, in_view};

/// The sky behind everything the splats do not cover (an overcast blue-grey).
pub const SKY: Vec3 = Vec3::new(0.62, 0.72, 0.85);

pub struct SensorOptions {
    /// The run's perception config, scaled (`SimConfig::scaled`).
    pub perception: PerceptionConfig,
    pub seed: u64,
    /// The site, for the line-of-sight test when scoring (never for detecting).
    pub obstacles: Arc<dyn Obstacles>,
    /// Write every camera's observed frames (PNG per camera and tick) and a mosaic per tick here.
    pub record: Option<PathBuf>,
    /// Which rasteriser renders the frames (`auto`: the native CPU renderer unless a real GPU is there).
    pub renderer: RendererKind,
    /// The detector; `None`: the one `perception.detection.detector` names ([`crate::detector::build`]).
    pub detector: Option<Box<dyn Detector>>,
}

/// One camera's frame after weather, light and sensor noise, ready for the detector.
struct Sensed {
    rgb: Vec<Vec3>,
    distance: Vec<f32>,
    /// The prior map with the same fog (for detectors that use it), and its distances.
    prior: Option<Vec<Vec3>>,
    prior_distance: Option<Vec<f32>>,
}

/// One camera's result at a tick, kept for mosaics.
struct CameraView {
    rgb: Vec<Vec3>,
    foes: Vec<Sighting>,
    friends: Vec<Sighting>,
    cam: Camera,
}

/// Why a camera sensor could not be built.
#[derive(Debug, thiserror::Error)]
pub enum SensorError {
    #[error(transparent)]
    Render(#[from] splat_render::RenderError),
    #[error(transparent)]
    Detector(#[from] DetectorError),
}

pub struct CameraSensor {
    renderer: SceneRenderer,
    detector: Box<dyn Detector>,
    splats: usize,
    settings: RenderSettings,
    cfg: PerceptionConfig,
    /// Sensor noise on the frames, and the noise of the sightings: a stream each, so the detector's batching
    /// does not reorder the draws.
    rng: ChaCha8Rng,
    sight_rng: ChaCha8Rng,
    /// The negative control's draws (`detection.degrade`), a stream of their own.
    degrade_rng: ChaCha8Rng,
    obstacles: Arc<dyn Obstacles>,
    record: Option<PathBuf>,
    scorer: Scorer,
    ticks: u64,
    /// Wall time spent rendering and detecting (s), and camera frames rendered (each with its prior map).
    pub seconds: f64,
    pub frames: u64,
    /// The mosaic of the tick with the most foe sightings (for the report).
    best: Option<(usize, image::RgbImage)>,
}

impl CameraSensor {
    pub fn new(splats: &gaussians::Gaussians, opts: SensorOptions) -> Result<Self, SensorError> {
        let cam = &opts.perception.camera;
        let detector = match opts.detector {
            Some(d) => d,
            None => crate::detector::build(&opts.perception.detection, (cam.width, cam.height))?,
        };
        let renderer = SceneRenderer::new(opts.renderer, splats, Vec::new())?;
        Ok(Self {
            renderer,
            detector,
            splats: splats.len(),
            settings: RenderSettings {
                background: SKY,
                ..Default::default()
            },
            cfg: opts.perception,
            rng: ChaCha8Rng::seed_from_u64(opts.seed ^ 0x5e75_0a11),
            sight_rng: ChaCha8Rng::seed_from_u64(opts.seed ^ 0x0b5e_77ed),
            degrade_rng: ChaCha8Rng::seed_from_u64(opts.seed ^ 0xde9a_ade0),
            obstacles: opts.obstacles,
            record: opts.record,
            scorer: Scorer::default(),
            ticks: 0,
            seconds: 0.0,
            frames: 0,
            best: None,
        })
    }

    /// The detector's name (`change`, `egomotion`, `onnx:PATH`, `python:NAME`).
    pub fn detector_name(&self) -> String {
        self.detector.name()
    }

    /// Which path renders the frames and why.
    pub fn renderer_description(&self) -> &str {
        self.renderer.description()
    }

    /// The cameras of a tick, in UAV order.
    pub fn cameras(&self, input: &SensorInput) -> Vec<Camera> {
        input
            .uavs
            .iter()
            .map(|b| {
                uav_camera(
                    &self.cfg.camera,
                    b.position,
                    b.heading,
                    self.cfg.bodies.uav_span,
                )
            })
            .collect()
    }

    /// Sense: weather, light and sensor noise on one camera's frame (and the fog on its prior map).
    fn sense(
        &mut self,
        cam: &Camera,
        obs: &splat_render::Frame,
        prior: Option<&splat_render::Frame>,
    ) -> Sensed {
        let c = &self.cfg.conditions;
        let distance = ray_distance(obs, cam);
        let mut rgb = obs.rgb.clone();
        fog(&mut rgb, &distance, c);
        sensor(&mut rgb, cam.width, c, &mut self.rng);
        let (prior, prior_distance) = prior
            .map(|p| {
                let d = ray_distance(p, cam);
                let mut expected = p.rgb.clone();
                fog(&mut expected, &d, c);
                (expected, d)
            })
            .unzip();
        Sensed {
            rgb,
            distance,
            prior,
            prior_distance,
        }
    }

    /// Sightings from one camera's blobs (degraded first when the negative control asks), told friend or foe,
    /// scored against the truth.
    fn view(
        &mut self,
        input: &SensorInput,
        i: usize,
        cam: &Camera,
        sensed: Sensed,
        found: &[Blob],
    ) -> CameraView {
        let det = &self.cfg.detection;
        let found = degrade(
            found,
            &sensed.distance,
            cam,
            &det.degrade,
            &mut self.degrade_rng,
        );
        let mut seen = sightings(&found, cam, det, &mut self.sight_rng);
        if let Some(d) = &sensed.prior_distance {
            mark_masked(&mut seen, d, cam.width as usize);
        }
        let span = self.cfg.bodies.uav_span;
        let (friends_seen, foes): (Vec<Sighting>, Vec<Sighting>) = seen
            .into_iter()
            .partition(|s| friend_or_foe(s, cam, &input.friends[i], det, span));
        self.scorer.friend_rejections += friends_seen.len() as u64;
        let centre = cam.centre();
        let v3 = |p: [f64; 3]| Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32);
        let radius = 0.5 * self.cfg.bodies.disturbance_span as f32;
        let visible: Vec<Vec3> = input
            .disturbances
            .iter()
            .map(|d| v3(d.position))
            .filter(|p| {
                in_view(cam, *p, det.max_range_m, radius)
                    && self.obstacles.line_of_sight(centre, *p)
            })
            .collect();
        let others: Vec<Vec3> = input
            .uavs
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != i)
            .map(|(_, u)| v3(u.position))
            .collect();
        self.scorer.score(cam, &foes, &visible, radius, &others);
        CameraView {
            rgb: sensed.rgb,
            foes,
            friends: friends_seen,
            cam: *cam,
        }
    }

    fn record_tick(&mut self, views: &[CameraView]) -> Result<(), String> {
        let n_foes: usize = views.iter().map(|v| v.foes.len()).sum();
        // Not the first tick: nobody has heard anybody yet, so every friend in view is a foe sighting (none of
        // them reaches the swarm: a UAV without a working link delivers nothing).
        let want_best = self.ticks > 0 && self.best.as_ref().is_none_or(|(n, _)| n_foes > *n);
        if self.record.is_none() && !want_best {
            return Ok(());
        }
        let mosaic = mosaic(views);
        if let Some(dir) = &self.record {
            for (i, v) in views.iter().enumerate() {
                let d = dir.join(format!("uav_{i:02}"));
                std::fs::create_dir_all(&d).map_err(|e| format!("{}: {e}", d.display()))?;
                let img = to_image(&v.rgb, v.cam.width, v.cam.height);
                let p = d.join(format!("{:05}.png", self.ticks));
                img.save(&p).map_err(|e| format!("{}: {e}", p.display()))?;
            }
            let d = dir.join("mosaic");
            std::fs::create_dir_all(&d).map_err(|e| format!("{}: {e}", d.display()))?;
            let p = d.join(format!("{:05}.png", self.ticks));
            mosaic
                .save(&p)
                .map_err(|e| format!("{}: {e}", p.display()))?;
        }
        if want_best {
            self.best = Some((n_foes, mosaic));
        }
        Ok(())
    }
}

fn to_image(rgb: &[Vec3], w: u32, h: u32) -> image::RgbImage {
    let bytes = rgb
        .iter()
        .flat_map(|c| {
            c.to_array()
                .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
        })
        .collect();
    image::RgbImage::from_raw(w, h, bytes).expect("w * h pixels")
}

/// All cameras of a tick side by side (5 per row), foe sightings boxed red, friends green.
fn mosaic(views: &[CameraView]) -> image::RgbImage {
    let (w, h) = views
        .first()
        .map_or((1, 1), |v| (v.cam.width, v.cam.height));
    let cols = views.len().clamp(1, 5) as u32;
    let rows = (views.len() as u32).div_ceil(cols).max(1);
    let mut out = image::RgbImage::new(cols * w, rows * h);
    for (k, v) in views.iter().enumerate() {
        let (ox, oy) = ((k as u32 % cols) * w, (k as u32 / cols) * h);
        let mut img = to_image(&v.rgb, w, h);
        for (list, colour) in [(&v.foes, [230u8, 30, 30]), (&v.friends, [40u8, 200, 60])] {
            for s in list.iter() {
                let q = v.cam.to_camera(s.position);
                if q.z <= 0.0 {
                    continue;
                }
                let (u, vv) = v.cam.project(q);
                let r = ((s.pixels as f32).sqrt() * 0.8 + 3.0) as i64;
                draw_box(&mut img, u as i64, vv as i64, r, colour);
            }
        }
        image::imageops::overlay(&mut out, &img, ox as i64, oy as i64);
    }
    out
}

fn draw_box(img: &mut image::RgbImage, cx: i64, cy: i64, r: i64, c: [u8; 3]) {
    let (w, h) = (img.width() as i64, img.height() as i64);
    for d in -r..=r {
        for (x, y) in [
            (cx + d, cy - r),
            (cx + d, cy + r),
            (cx - r, cy + d),
            (cx + r, cy + d),
        ] {
            if (0..w).contains(&x) && (0..h).contains(&y) {
                img.put_pixel(x as u32, y as u32, image::Rgb(c));
            }
        }
    }
}

/// The numeric keys of camera perception's `detection` summary (`metrics.json` → `detection`), which acceptance
/// checks name as `detection.<key>`.
pub const DETECTION_METRICS: [&str; 8] = [
    "precision",
    "recall",
    "range_error_m",
    "friend_rejections",
    "foe_sightings_of_friends",
    "ticks",
    "frames_rendered",
    "frames_per_second",
];

impl Sensor for CameraSensor {
    fn observe(&mut self, input: &SensorInput) -> Result<Vec<Detection>, String> {
        let t0 = std::time::Instant::now();
        let cams = self.cameras(input);
        let b = &self.cfg.bodies;
        let meshes: Vec<_> = input
            .uavs
            .iter()
            .map(|u| body_mesh(u, b.uav_span, b.colour))
            .chain(
                input
                    .disturbances
                    .iter()
                    .map(|d| body_mesh(d, b.disturbance_span, b.colour)),
            )
            .collect();
        // With a detector that compares against the prior map, the view with the aircraft and the map without
        // them share one projection and sort.
        let frames: Vec<(splat_render::Frame, Option<splat_render::Frame>)> =
            if self.detector.uses_prior() {
                self.renderer
                    .render_with_prior(&cams, &self.settings, &meshes)
                    .map_err(|e| e.to_string())?
                    .into_iter()
                    .map(|(o, p)| (o, Some(p)))
                    .collect()
            } else {
                self.renderer
                    .render(&cams, &self.settings, &meshes)
                    .map_err(|e| e.to_string())?
                    .into_iter()
                    .map(|o| (o, None))
                    .collect()
            };
        self.frames += cams.len() as u64;
        let sensed: Vec<Sensed> = cams
            .iter()
            .zip(&frames)
            .map(|(cam, (o, p))| self.sense(cam, o, p.as_ref()))
            .collect();
        let inputs: Vec<FrameInput<'_>> = cams
            .iter()
            .zip(&sensed)
            .enumerate()
            .map(|(i, (cam, s))| FrameInput {
                uav: i,
                t: input.t,
                camera: cam,
                rgb: &s.rgb,
                distance: &s.distance,
                prior: s.prior.as_deref(),
            })
            .collect();
        let found = self
            .detector
            .detect(&inputs)
            .map_err(|e| format!("at t = {} s (tick {}): {e}", input.t, self.ticks))?;
        if found.len() != cams.len() {
            return Err(format!(
                "the {} detector returned blobs for {} frames, not {} (one list per camera)",
                self.detector.name(),
                found.len(),
                cams.len()
            ));
        }
        drop(inputs);
        let mut views = Vec::with_capacity(cams.len());
        for (i, ((cam, s), f)) in cams.iter().zip(sensed).zip(&found).enumerate() {
            views.push(self.view(input, i, cam, s, f));
        }
        self.record_tick(&views)?;
        self.ticks += 1;
        self.seconds += t0.elapsed().as_secs_f64();
        Ok(views
            .iter()
            .enumerate()
            .flat_map(|(i, v)| {
                let foes = v.foes.iter().map(|s| (s, false));
                let friends = v.friends.iter().map(|s| (s, true));
                foes.chain(friends)
                    .map(move |(s, friend)| s.detection(i, friend))
            })
            .collect())
    }

    fn finish(&mut self, dir: &Path) -> Result<serde_json::Value, String> {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let mut mosaic_file = serde_json::Value::Null;
        if let Some((_, img)) = &self.best {
            let p = dir.join("camera_mosaic.png");
            img.save(&p).map_err(|e| format!("{}: {e}", p.display()))?;
            mosaic_file = "camera_mosaic.png".into();
        }
        let total = self.scorer.total();
        // Keep in step with DETECTION_METRICS.
        Ok(serde_json::json!({
            "conditions": self.cfg.conditions.name,
            "detector": self.detector.name(),
            "splats": self.splats,
            "renderer": self.renderer.path().to_string(),
            "renderer_detail": self.renderer.description(),
            "precision": total.precision,
            "recall": total.recall,
            "range_error_m": total.range_error_m,
            "by_distance": self.scorer.bands(),
            "friend_rejections": self.scorer.friend_rejections,
            "foe_sightings_of_friends": self.scorer.foes_of_friends,
            "ticks": self.ticks,
            "frames_rendered": self.frames,
            "seconds": self.seconds,
            "frames_per_second": if self.seconds > 0.0 { self.frames as f64 / self.seconds } else { 0.0 },
            "mosaic": mosaic_file,
        }))
    }
}

/// The negative control (`detection.degrade`): each blob kept with probability `1 − miss_rate`, and a Poisson
/// number (mean `false_alarms_per_frame`) of false blobs of `false_alarm_pixels` pixels at uniform pixels, at the
/// depth there (the sky's: a uniform range up to `max_range_m`).
pub fn degrade<R: rand::Rng + ?Sized>(
    found: &[Blob],
    distance: &[f32],
    cam: &Camera,
    d: &swarm::perception::Degrade,
    rng: &mut R,
) -> Vec<Blob> {
    if d.miss_rate <= 0.0 && d.false_alarms_per_frame <= 0.0 {
        return found.to_vec();
    }
    let mut out: Vec<Blob> = found
        .iter()
        .filter(|_| rng.random::<f64>() >= d.miss_rate)
        .cloned()
        .collect();
    let n = if d.false_alarms_per_frame > 0.0 {
        rand_distr::Poisson::new(d.false_alarms_per_frame)
            .map(|p| rand_distr::Distribution::<f64>::sample(&p, rng) as usize)
            .unwrap_or(0)
    } else {
        0
    };
    let (w, h) = (cam.width as usize, cam.height as usize);
    for _ in 0..n {
        let (x, y) = (rng.random_range(0..w), rng.random_range(0..h));
        let depth = distance[y * w + x];
        let range = if depth > 0.0 {
            depth
        } else {
            rng.random_range(1.0..d.sky_range_m.max(1.5) as f32)
        };
        let r = 0.5 * (d.false_alarm_pixels as f32).sqrt();
        let (u, v) = (x as f32 + 0.5, y as f32 + 0.5);
        out.push(Blob {
            pixels: d.false_alarm_pixels,
            centroid: (u, v),
            range,
            bbox: [u - r, v - r, u + r, v + r],
        });
    }
    out
}
