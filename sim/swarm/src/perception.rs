//! Perception in the loop: where the threat picture comes from. `perception.mode = "ground_truth"` reads the
//! disturbances' true states (the paper's assumption); `"camera"` runs a [`Sensor`] (the `perception` crate renders
//! every UAV's camera from the site and detects in the frames) at `rate_hz` of simulated time, sends each UAV's
//! detections over its working links, and fuses them into tracks ([`crate::tracking`]) that become the threat
//! picture. Between ticks the tracks are predicted.
//!
//! This module holds the configuration (every field a scenario-file value), the sensor interface and the glue into
//! the world; nothing here renders.

use serde::{Deserialize, Serialize};

use crate::threats::{Threat, ThreatSource};
use crate::tracking::{Measurement, Tracker, TrackerConfig};
use crate::vec3::V3;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PerceptionConfig {
    pub mode: ThreatSource,
    /// Perception ticks per second of simulated time; at most one tick happens per swarm step, so the effective rate
    /// is `min(rate_hz, 1 / time.dt_swarm)` (the paper's 1 s step gives 1 Hz).
    pub rate_hz: f64,
    pub camera: CameraMount,
    pub detection: DetectionConfig,
    pub conditions: Conditions,
    pub bodies: Bodies,
    pub tracker: TrackerConfig,
}

impl Default for PerceptionConfig {
    fn default() -> Self {
        Self {
            mode: ThreatSource::GroundTruth,
            rate_hz: 2.0,
            camera: CameraMount::default(),
            detection: DetectionConfig::default(),
            conditions: Conditions::default(),
            bodies: Bodies::default(),
            tracker: TrackerConfig::default(),
        }
    }
}

/// One camera per UAV, fixed to its body: looking along the heading, pitched down (AirSim's default camera is
/// 256 x 144 with a 90° horizontal field of view).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraMount {
    pub width: u32,
    pub height: u32,
    pub hfov_deg: f64,
    /// Pitch below the horizon (degrees).
    pub tilt_down_deg: f64,
    /// Mount offset in the body frame (forward, left, up; metres).
    pub offset: V3,
}

impl Default for CameraMount {
    fn default() -> Self {
        Self {
            width: 256,
            height: 144,
            hfov_deg: 90.0,
            tilt_down_deg: 15.0,
            offset: [0.0; 3],
        }
    }
}

/// Detection in a frame: which detector ([`DetectorSpec`]) and how its boxes or blobs become sightings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DetectionConfig {
    /// A pixel changed when its largest channel difference exceeds this (0..1).
    pub colour_threshold: f32,
    /// Blobs smaller than this many pixels are noise.
    pub min_pixels: usize,
    /// Blobs covering more than this fraction of the frame are not a target (a friend right in front, a glitch).
    pub max_fraction: f32,
    /// Range noise: standard deviation `range_sigma_m + range_sigma_per_m · range` (metres).
    pub range_sigma_m: f64,
    pub range_sigma_per_m: f64,
    /// Bearing noise (degrees, each image axis).
    pub bearing_sigma_deg: f64,
    /// A detection within this distance of a position heard over the links (a friend) is dropped (paper units ×
    /// `units.length_scale`).
    pub friend_gate_m: f64,
    /// Detections farther than this are discarded (metres).
    pub max_range_m: f64,
    /// Which detector finds the aircraft in each frame ([`DetectorSpec`]): `change` (differencing against the
    /// empty-site render: an oracle upper bound), `egomotion` (the UAV's own previous frame warped by its known
    /// motion and depth; no prior map), `onnx:PATH` (a user's model, YOLOv5/v8 outputs), `python` (a callable
    /// given to the Python package's `simulate(detector=...)`).
    pub detector: String,
    /// The `egomotion` detector's settings.
    pub egomotion: EgoMotionConfig,
    /// The `onnx:` detector's settings.
    pub onnx: OnnxConfig,
}

/// The ego-motion baseline: a pixel has changed when it differs from the UAV's previous frame, warped into the
/// current view by the known motion between the two poses and the current depth, by more than `colour_threshold`
/// (largest channel, the best match within one pixel of the warped position, so sub-pixel misregistration is not
/// motion); pixels the previous frame could not see (something nearer was in front by more than
/// `occlusion_tolerance` of the distance) are not compared.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EgoMotionConfig {
    pub colour_threshold: f32,
    /// Relative depth difference beyond which the previous frame saw something else in front (0..1), or saw
    /// through the point to something farther (the point is new: something moved there).
    pub occlusion_tolerance: f32,
    /// What counts as motion: `colour` (the colours disagree), `depth` (the previous frame saw through the point),
    /// `either`, or `both`; judged against every pixel within one pixel of the warped position.
    pub cue: MotionCue,
    /// Changed pixels grow into their neighbours whose distance differs by less than this fraction (one surface:
    /// the rest of a mover whose colour did not change, since only its leading edge covers new background; on
    /// the continuous ground a false change floods into a region too large to be a target and is dropped). 0: no
    /// growing.
    pub grow_tolerance: f32,
    /// A grown region whose changed pixels are fewer than this fraction of it is dropped (a few false changes
    /// spreading over a patch of the scene; a mover's leading edge is a good part of it).
    pub min_seed_fraction: f32,
}

impl Default for EgoMotionConfig {
    fn default() -> Self {
        Self {
            colour_threshold: 0.2,
            occlusion_tolerance: 0.1,
            cue: MotionCue::Colour,
            grow_tolerance: 0.03,
            min_seed_fraction: 0.15,
        }
    }
}

/// A YOLO-style ONNX detector: input `[N, 3, H, W]` (or `[N, H, W, 3]`) float RGB, each value
/// `(pixel · pixel_scale − mean) / std` with pixels in 0..1; the frame letterboxed into `H x W` (grey 114/255
/// borders) when `letterbox`, else stretched. Output `[N, 4 + classes, boxes]` (YOLOv8: centre x, centre y,
/// width, height in input pixels, then class scores) or `[N, boxes, 5 + classes]` (YOLOv5: the same with an
/// objectness score before the classes); `layout = "auto"` tells them apart by which axis is longer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OnnxConfig {
    /// Input `[width, height]` when the model leaves them open (else the model's own; `[0, 0]`: the frame's).
    pub input_size: [u32; 2],
    pub pixel_scale: f32,
    pub mean: [f32; 3],
    pub std: [f32; 3],
    pub letterbox: bool,
    pub layout: OnnxLayout,
    /// Boxes scoring below this are dropped (class score, times objectness for YOLOv5).
    pub confidence: f32,
    /// Non-maximum suppression: a box overlapping a better one by more than this IoU is dropped.
    pub iou: f32,
    /// The class indices that are aircraft (empty: every class).
    pub classes: Vec<usize>,
}

impl Default for OnnxConfig {
    fn default() -> Self {
        Self {
            input_size: [0, 0],
            pixel_scale: 1.0,
            mean: [0.0; 3],
            std: [1.0; 3],
            letterbox: true,
            layout: OnnxLayout::Auto,
            confidence: 0.25,
            iou: 0.45,
            classes: Vec::new(),
        }
    }
}

/// What the `egomotion` detector counts as motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MotionCue {
    /// The colours disagree.
    Colour,
    /// The previous frame saw through the point to something farther.
    Depth,
    Either,
    Both,
}

/// The output layout of an `onnx:` model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OnnxLayout {
    /// YOLOv8 when the box axis is the longer one, else YOLOv5.
    Auto,
    /// `[N, 4 + classes, boxes]`.
    Yolov8,
    /// `[N, boxes, 5 + classes]` (objectness at index 4).
    Yolov5,
}

/// The detector a run uses, parsed from `perception.detection.detector`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DetectorSpec {
    Change,
    EgoMotion,
    Onnx(std::path::PathBuf),
    /// A Python callable (only through the Python package).
    Python,
}

impl DetectorSpec {
    pub const NAMES: &'static str = "change, egomotion, onnx:PATH or python";

    /// A short name for run folders and report columns: `change`, `egomotion`, `onnx_<file stem>`, `python`.
    pub fn short_name(&self) -> String {
        match self {
            Self::Change => "change".into(),
            Self::EgoMotion => "egomotion".into(),
            Self::Onnx(p) => format!(
                "onnx_{}",
                p.file_stem()
                    .map_or("model".into(), |s| s.to_string_lossy())
            ),
            Self::Python => "python".into(),
        }
    }
}

impl std::str::FromStr for DetectorSpec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim() {
            "change" => Ok(Self::Change),
            "egomotion" => Ok(Self::EgoMotion),
            "python" => Ok(Self::Python),
            t => match t.strip_prefix("onnx:") {
                Some(p) if !p.is_empty() => Ok(Self::Onnx(p.into())),
                _ => Err(format!(
                    "unknown detector {t:?}: use {} (e.g. onnx:models/yolo.onnx)",
                    Self::NAMES
                )),
            },
        }
    }
}

impl std::fmt::Display for DetectorSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Change => write!(f, "change"),
            Self::EgoMotion => write!(f, "egomotion"),
            Self::Onnx(p) => write!(f, "onnx:{}", p.display()),
            Self::Python => write!(f, "python"),
        }
    }
}

impl Default for DetectionConfig {
    fn default() -> Self {
        Self {
            colour_threshold: 0.12,
            min_pixels: 2,
            max_fraction: 0.2,
            range_sigma_m: 0.2,
            range_sigma_per_m: 0.02,
            bearing_sigma_deg: 0.3,
            friend_gate_m: 1.0,
            max_range_m: 60.0,
            detector: "change".into(),
            egomotion: EgoMotionConfig::default(),
            onnx: OnnxConfig::default(),
        }
    }
}

/// Weather and light, applied to every rendered frame (the prior map gets the same fog: the UAV knows the
/// visibility it flies in; sensor noise and blur are on the observed frame only).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Conditions {
    /// A name for reports (`clear`, `fog`, `dusk`, or your own).
    pub name: String,
    /// Fog extinction coefficient β (1/m): `c' = c e^{−βd} + fog (1 − e^{−βd})`.
    pub fog_beta: f32,
    pub fog_colour: [f32; 3],
    /// Exposure gain applied to the scene radiance (dusk < 1).
    pub brightness: f32,
    /// Sensor noise: standard deviation of additive Gaussian noise (0..1 units) before the gain is undone.
    pub noise_sigma: f32,
    /// Horizontal motion blur length in pixels (0: off).
    pub motion_blur_px: u32,
}

impl Default for Conditions {
    fn default() -> Self {
        Self::preset("clear").expect("a preset")
    }
}

impl Conditions {
    pub const PRESETS: [&'static str; 3] = ["clear", "fog", "dusk"];

    /// `clear`: as rendered, light sensor noise. `fog`: visibility about 50 m (Koschmieder: 3.9 / β with
    /// β = 0.08 /m), grey-white.
    /// `dusk`: a quarter of the light with the gain raised back (so the noise is four times larger), slight blur.
    pub fn preset(name: &str) -> Option<Self> {
        let clear = Self {
            name: "clear".into(),
            fog_beta: 0.0,
            fog_colour: [0.8, 0.82, 0.85],
            brightness: 1.0,
            noise_sigma: 0.01,
            motion_blur_px: 0,
        };
        match name {
            "clear" => Some(clear),
            "fog" => Some(Self {
                name: "fog".into(),
                fog_beta: 0.08,
                ..clear
            }),
            "dusk" => Some(Self {
                name: "dusk".into(),
                brightness: 0.25,
                noise_sigma: 0.01,
                motion_blur_px: 2,
                ..clear
            }),
            _ => None,
        }
    }
}

/// What the other aircraft look like in the frames: all the same dark grey (friend or foe is not in the colour).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Bodies {
    /// Span of a swarm UAV's quadrotor body (paper units × `units.length_scale`).
    pub uav_span: f64,
    /// Span of a disturbance's body (paper units × `units.length_scale`).
    pub disturbance_span: f64,
    pub colour: [f32; 3],
}

impl Default for Bodies {
    fn default() -> Self {
        Self {
            uav_span: 0.1,
            disturbance_span: 0.8,
            colour: [0.12, 0.12, 0.14],
        }
    }
}

/// One aircraft as a sensor sees the world (true state: the renderer draws the world as it is).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body {
    pub position: V3,
    /// Heading (rad, from +x east counter-clockwise).
    pub heading: f64,
    /// Fixed-wing (else quadrotor).
    pub fixed_wing: bool,
}

/// What a sensor is given at a perception tick.
pub struct SensorInput<'a> {
    pub t: f64,
    /// The swarm's UAVs (camera carriers and friendly bodies), by id.
    pub uavs: &'a [Body],
    pub disturbances: &'a [Body],
    /// Per UAV, the positions of the friends it knows from its links (its connected part of the swarm).
    pub friends: &'a [Vec<V3>],
}

/// One detection by one UAV: the target's estimated position (scene ENU) from bearing and range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    pub observer: usize,
    pub position: V3,
    pub range: f64,
    /// Position standard deviation per axis (metres).
    pub sigma: f64,
}

/// A camera sensor: detections from every UAV's frames at one tick.
pub trait Sensor: Send + Sync {
    fn observe(&mut self, input: &SensorInput) -> Result<Vec<Detection>, String>;
    /// At the end of a run: write the sensor's own outputs (detection statistics, pictures) into `dir` and return
    /// its summary as JSON.
    fn finish(&mut self, _dir: &std::path::Path) -> Result<serde_json::Value, String> {
        Ok(serde_json::Value::Null)
    }
}

/// The running state of camera perception in a world.
pub struct CameraPerception {
    pub sensor: Box<dyn Sensor>,
    pub tracker: Tracker,
    pub next_tick: f64,
    /// Track id -> index in the world's threat picture (once confirmed).
    pub threat_of_track: Vec<Option<usize>>,
    /// Detections made / delivered over working links, over the run.
    pub detections: u64,
    pub delivered: u64,
    /// The first sensor failure (the run stops perceiving; the caller reports it).
    pub error: Option<String>,
}

impl CameraPerception {
    /// `tick_s`: the time between perception ticks (the effective rate's period). A track may coast for at least
    /// 2.5 ticks whatever `tracker.max_coast_s` says, so sparse ticks do not drop every track between them.
    pub fn new(sensor: Box<dyn Sensor>, cfg: &PerceptionConfig, tick_s: f64) -> Self {
        let mut tracker = cfg.tracker.clone();
        tracker.max_coast_s = tracker.max_coast_s.max(2.5 * tick_s);
        Self {
            sensor,
            tracker: Tracker::new(tracker),
            next_tick: 0.0,
            threat_of_track: Vec::new(),
            detections: 0,
            delivered: 0,
            error: None,
        }
    }

    /// Fuse the delivered detections of a tick at `t`, then refresh `threats` from the tracks: a confirmed track
    /// gets (and keeps) one entry; a dropped track's entry is marked dead.
    pub fn fuse(&mut self, t: f64, delivered: &[Detection], threats: &mut Vec<Threat>) {
        let m: Vec<Measurement> = delivered
            .iter()
            .map(|d| Measurement {
                position: d.position,
                sigma: d.sigma,
            })
            .collect();
        self.tracker.update(t, &m);
        self.refresh(threats);
    }

    /// Predict the tracks to `t` (no detections) and refresh `threats`.
    pub fn coast(&mut self, t: f64, threats: &mut Vec<Threat>) {
        self.tracker.predict(t);
        self.refresh(threats);
    }

    fn refresh(&mut self, threats: &mut Vec<Threat>) {
        self.threat_of_track.resize(self.tracker.tracks.len(), None);
        for tr in &self.tracker.tracks {
            match self.threat_of_track[tr.id] {
                Some(o) => {
                    let th = &mut threats[o];
                    th.position = tr.position;
                    th.velocity = tr.velocity;
                    th.alive = tr.alive;
                }
                None if tr.alive && tr.confirmed => {
                    self.threat_of_track[tr.id] = Some(threats.len());
                    threats.push(Threat::seen(tr.position, tr.velocity));
                }
                None => {}
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_exist_and_fog_and_dusk_degrade() {
        for p in Conditions::PRESETS {
            assert_eq!(Conditions::preset(p).expect("preset").name, p);
        }
        assert!(Conditions::preset("rain").is_none());
        let (clear, fog, dusk) = (
            Conditions::preset("clear").expect("clear"),
            Conditions::preset("fog").expect("fog"),
            Conditions::preset("dusk").expect("dusk"),
        );
        assert!(fog.fog_beta > clear.fog_beta);
        assert!(dusk.brightness < clear.brightness);
    }

    struct Fixed(Vec<Detection>);
    impl Sensor for Fixed {
        fn observe(&mut self, _: &SensorInput) -> Result<Vec<Detection>, String> {
            Ok(self.0.clone())
        }
    }

    #[test]
    fn confirmed_tracks_become_threats_and_dropped_ones_die() {
        let cfg = PerceptionConfig::default();
        let d = Detection {
            observer: 0,
            position: [5.0, 0.0, 10.0],
            range: 5.0,
            sigma: 0.3,
        };
        let mut p = CameraPerception::new(Box::new(Fixed(vec![d])), &cfg, 0.5);
        let mut threats = Vec::new();
        p.fuse(0.0, &[d], &mut threats);
        assert!(threats.is_empty(), "one sighting is not a track yet");
        p.fuse(0.5, &[d], &mut threats);
        assert_eq!(threats.len(), 1);
        assert!(threats[0].alive);
        p.coast(0.5 + cfg.tracker.max_coast_s + 0.1, &mut threats);
        assert_eq!(threats.len(), 1);
        assert!(!threats[0].alive);
    }
}
