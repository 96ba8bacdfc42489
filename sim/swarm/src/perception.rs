//! Perception in the loop: where the threat picture comes from. `perception.mode = "ground_truth"` reads the
//! disturbances' true states (the paper's assumption); `"camera"` runs a [`Sensor`] (the `perception` crate renders
//! every UAV's camera from the site and detects in the frames) at `rate_hz` of simulated time, sends each UAV's
//! detections over its working links, and fuses them into tracks ([`crate::tracking`]) that become the threat
//! picture. Between ticks the tracks are predicted.
//!
//! This module holds the configuration (every field a scenario-file value), the sensor interface and the glue into
//! the world; nothing here renders.

use serde::{Deserialize, Serialize};

use crate::threats::ThreatSource;
use crate::tracking::{Measurement, TrackerConfig};
use crate::vec3::V3;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct PerceptionConfig {
    /// Where the threat picture comes from: `ground_truth` (a perfect detector, the paper's assumption) or `camera` (detections in every UAV's rendered frames).
    pub mode: ThreatSource,
    /// Perception ticks per second of simulated time; at most one tick happens per swarm step, so the effective rate
    /// is `min(rate_hz, 1 / time.dt_swarm)` (the paper's 1 s step gives 1 Hz).
    pub rate_hz: f64,
    /// Each UAV's camera.
    pub camera: CameraMount,
    /// How frames become sightings: the detector and its settings.
    pub detection: DetectionConfig,
    /// The weather conditions cameras are rendered in (`--conditions` picks among them).
    pub conditions: Conditions,
    /// How the UAVs and disturbances look to the cameras.
    pub bodies: Bodies,
    /// The tracker that fuses sightings into the threat picture.
    pub tracker: TrackerConfig,
    /// Ground truth's perfect detector: the standard deviation of its fixes (0: exact).
    pub ground_truth_sigma: f64,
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
            ground_truth_sigma: 0.0,
        }
    }
}

/// One camera per UAV, fixed to its body: looking along the heading, pitched down (AirSim's default camera is
/// 256 x 144 with a 90° horizontal field of view).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct CameraMount {
    /// Image width (pixels).
    pub width: u32,
    /// Image height (pixels).
    pub height: u32,
    /// Horizontal field of view (degrees).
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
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
    /// Range noise growth with range (metres per metre).
    pub range_sigma_per_m: f64,
    /// Bearing noise (degrees, each image axis).
    pub bearing_sigma_deg: f64,
    /// Friend-or-foe: a sighting is a friend when its squared Mahalanobis distance from a friend the UAV knows,
    /// under both covariances (the sighting's along and across its ray, the friend's from the age of its news),
    /// is within this (χ², 3 degrees of freedom: 11.34 is the 99 % gate), or when the friend projects into its
    /// blob at a depth the blob's range agrees with (merged blobs, friends cut by the frame's edge).
    pub friend_gate_chi2: f64,
    /// The standard deviation of a friend's own broadcast position (its navigation error; paper units ×
    /// `units.length_scale`).
    pub friend_sigma: f64,
    /// How fast a friend's position uncertainty grows with the age of the news (paper units × `units.length_scale`
    /// per second: its speed may have changed by this much since).
    pub friend_sigma_per_s: f64,
    /// A blob that covers a friend this close (metres) may be nearer than the friend: the splats in front of a
    /// friend close by (a tree it flies by) pull the blob's range in.
    pub friend_nearer_within_m: f64,
    /// News of a friend older than this is forgotten (s).
    pub friend_max_age_s: f64,
    /// The negative control: a degraded detector ([`Degrade`]); off by default.
    pub degrade: Degrade,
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

/// A detector made worse on purpose, so that a verdict can be shown to depend on perception (the negative control
/// of `validate`): each blob the detector finds is missed with probability `miss_rate`, and each frame gets a
/// Poisson number of false blobs (mean `false_alarms_per_frame`, `false_alarm_pixels` pixels each, at uniform
/// pixels and the depth there). Zero: the detector as it is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct Degrade {
    /// Probability of dropping each detected blob (0: none). The negative control uses 0.5.
    pub miss_rate: f64,
    /// Mean number of false blobs added per frame (Poisson; 0: none). The negative control uses 2.
    pub false_alarms_per_frame: f64,
    /// Size of each false blob (pixels).
    pub false_alarm_pixels: usize,
    /// A false blob on the sky gets a uniform range up to this (metres).
    pub sky_range_m: f64,
}

impl Default for Degrade {
    fn default() -> Self {
        Self {
            miss_rate: 0.0,
            false_alarms_per_frame: 0.0,
            false_alarm_pixels: 6,
            sky_range_m: 40.0,
        }
    }
}

impl Degrade {
    /// The negative control's stated setting (`validate --negative-control`): half the aircraft missed and two
    /// false alarms per frame.
    pub fn negative_control() -> Self {
        Self {
            miss_rate: 0.5,
            false_alarms_per_frame: 2.0,
            ..Self::default()
        }
    }
}

/// The ego-motion baseline: a pixel has changed when it differs from the UAV's previous frame, warped into the
/// current view by the known motion between the two poses and the current depth, by more than `colour_threshold`
/// (largest channel, the best match within one pixel of the warped position, so sub-pixel misregistration is not
/// motion); pixels the previous frame could not see (something nearer was in front by more than
/// `occlusion_tolerance` of the distance) are not compared.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct EgoMotionConfig {
    /// A pixel moved when no pixel within one pixel of its warped position matches its colour within this (0..1).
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
    /// A region is a target only where it stands in front of what surrounds it: the median distance of the
    /// pixels just outside its box (the sky counts as far) beyond its own range by more than this fraction. A
    /// flying body hides a farther background; a false change on the scene's own surface (a patch of ground or
    /// roof whose splats look different from the new viewpoint) lies at the distance of the surface around it.
    /// Negative: no test.
    pub figure_margin: f32,
}

impl Default for EgoMotionConfig {
    fn default() -> Self {
        Self {
            colour_threshold: 0.2,
            occlusion_tolerance: 0.1,
            cue: MotionCue::Colour,
            grow_tolerance: 0.03,
            min_seed_fraction: 0.15,
            figure_margin: 0.1,
        }
    }
}

/// A YOLO-style ONNX detector: input `[N, 3, H, W]` (or `[N, H, W, 3]`) float RGB, each value
/// `(pixel · pixel_scale − mean) / std` with pixels in 0..1; the frame letterboxed into `H x W` (grey 114/255
/// borders) when `letterbox`, else stretched. Output `[N, 4 + classes, boxes]` (YOLOv8: centre x, centre y,
/// width, height in input pixels, then class scores) or `[N, boxes, 5 + classes]` (YOLOv5: the same with an
/// objectness score before the classes); `layout = "auto"` tells them apart by which axis is longer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct OnnxConfig {
    /// Input `[width, height]` when the model leaves them open (else the model's own; `[0, 0]`: the frame's).
    pub input_size: [u32; 2],
    /// Pixel values the model expects: 1 for 0..1, 255 for 0..255.
    pub pixel_scale: f32,
    /// Per-channel mean subtracted from the scaled pixels (RGB).
    pub mean: [f32; 3],
    /// Per-channel standard deviation the pixels are divided by (RGB).
    pub std: [f32; 3],
    /// Letterbox frames into the model's input (keep the aspect ratio, pad) rather than stretch them.
    pub letterbox: bool,
    /// The model's output layout: `auto` tells YOLOv8 (`[N, 4 + classes, boxes]`) and YOLOv5 (`[N, boxes, 5 + classes]`) apart.
    pub layout: OnnxLayout,
    /// Boxes scoring below this are dropped (class score, times objectness for YOLOv5). Unset: the model's own
    /// operating point where it records one (`swarmtwin.confidence` in its ONNX metadata, as `train-detector`
    /// writes), else 0.25.
    pub confidence: Option<f32>,
    /// Non-maximum suppression: a box overlapping a better one by more than this IoU is dropped.
    pub iou: f32,
    /// The class indices that are aircraft (empty: every class).
    pub classes: Vec<usize>,
}

impl OnnxConfig {
    /// The threshold for a model that records no operating point of its own.
    pub const DEFAULT_CONFIDENCE: f32 = 0.25;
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
            confidence: None,
            iou: 0.45,
            classes: Vec::new(),
        }
    }
}

/// What the `egomotion` detector counts as motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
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
            friend_gate_chi2: 11.34,
            friend_sigma: 0.02,
            friend_sigma_per_s: 0.15,
            friend_max_age_s: 30.0,
            friend_nearer_within_m: 3.0,
            degrade: Degrade::default(),
            max_range_m: 60.0,
            detector: "change".into(),
            egomotion: EgoMotionConfig::default(),
            onnx: OnnxConfig::default(),
        }
    }
}

/// Weather and light, applied to every rendered frame (the prior map gets the same fog: the UAV knows the
/// visibility it flies in; sensor noise and blur are on the observed frame only).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct Conditions {
    /// A name for reports (`clear`, `fog`, `dusk`, or your own).
    pub name: String,
    /// Fog extinction coefficient β (1/m): `c' = c e^{−βd} + fog (1 − e^{−βd})`.
    pub fog_beta: f32,
    /// Colour of the fog (linear RGB, 0..1).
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct Bodies {
    /// Span of a swarm UAV's quadrotor body (paper units × `units.length_scale`).
    pub uav_span: f64,
    /// Span of a disturbance's body (paper units × `units.length_scale`).
    pub disturbance_span: f64,
    /// Body colour of the aircraft as rendered (linear RGB, 0..1).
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
    /// Per UAV, the friends its sightings are told apart from: what the shared picture knows of every other UAV
    /// (its broadcast now where somebody heard it, else the freshest news relayed hop by hop, with its age).
    pub friends: &'a [Vec<Friend>],
}

/// One sighting by one UAV: the aircraft's estimated position (scene ENU) from bearing and range, and whether it
/// matched a friend the UAV knows over its links.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    pub observer: usize,
    pub position: V3,
    pub range: f64,
    /// Position standard deviation per axis (metres): the mean of the covariance below.
    pub sigma: f64,
    /// The unit ray from the camera (scene ENU) and the standard deviations along it (range) and across it
    /// (bearing times range): the position covariance is `σ_r² r̂r̂ᵀ + σ_⊥² (I − r̂r̂ᵀ)`.
    pub ray: V3,
    pub sigma_range: f64,
    pub sigma_across: f64,
    pub friend: bool,
}

impl Detection {
    /// Squared Mahalanobis distance to a friend under both covariances, the friend's `half_span` counted as
    /// uncertainty (a sighting of its edge is up to that far off its centre). With the friend's isotropic
    /// variance `v`, the sum's eigenvalues are `σ_r² + v` along the ray and `σ_⊥² + v` across it, so no matrix
    /// is inverted. The one friend-or-foe distance, for each UAV's sightings and for the shared picture.
    pub fn friend_distance2(&self, f: &Friend, half_span: f64) -> f64 {
        let v = f.sigma * f.sigma + half_span * half_span;
        let d = crate::vec3::sub(self.position, f.position);
        let along = d[0] * self.ray[0] + d[1] * self.ray[1] + d[2] * self.ray[2];
        let all = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        along * along / (self.sigma_range.powi(2) + v).max(1e-18)
            + (all - along * along).max(0.0) / (self.sigma_across.powi(2) + v).max(1e-18)
    }
}

pub use crate::news::Friend;

/// A camera sensor: detections from every UAV's frames at one tick.
pub trait Sensor: Send + Sync {
    fn observe(&mut self, input: &SensorInput) -> Result<Vec<Detection>, String>;
    /// At the end of a run: write the sensor's own outputs (detection statistics, pictures) into `dir` and return
    /// its summary as JSON.
    fn finish(&mut self, _dir: &std::path::Path) -> Result<serde_json::Value, String> {
        Ok(serde_json::Value::Null)
    }
}

/// The running state of camera perception in a world (the tracks are the world's [`crate::picture`], shared
/// with every perception mode).
pub struct CameraPerception {
    pub sensor: Box<dyn Sensor>,
    pub next_tick: f64,
    /// Sightings made / delivered over working links, over the run (friends included), and the delivered ones
    /// told foe.
    pub detections: u64,
    pub delivered: u64,
    pub delivered_foes: u64,
    /// The first sensor failure (the run stops perceiving; the caller reports it).
    pub error: Option<String>,
}

impl CameraPerception {
    pub fn new(sensor: Box<dyn Sensor>) -> Self {
        Self {
            sensor,
            next_tick: 0.0,
            detections: 0,
            delivered: 0,
            delivered_foes: 0,
            error: None,
        }
    }
}

/// The delivered sightings of a tick as the tracker's scans: one per observer, in observer order, each sighting's
/// standard deviation grown by the target's half `extent` (in quadrature).
pub fn scans(delivered: &[Detection], extent: f64) -> Vec<Vec<Measurement>> {
    let mut by: std::collections::BTreeMap<usize, Vec<Measurement>> = Default::default();
    for d in delivered {
        by.entry(d.observer).or_default().push(Measurement {
            position: d.position,
            sigma: (d.sigma * d.sigma + extent * extent).sqrt(),
            friend: d.friend,
        });
    }
    by.into_values().collect()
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

    #[test]
    fn scans_are_per_observer() {
        let d = |observer, x| Detection {
            observer,
            position: [x, 0.0, 10.0],
            range: 5.0,
            sigma: 0.3,
            ray: [1.0, 0.0, 0.0],
            sigma_range: 0.4,
            sigma_across: 0.2,
            friend: false,
        };
        let s = scans(&[d(3, 1.0), d(0, 2.0), d(3, 4.0)], 0.4);
        assert!(
            (s[0][0].sigma - 0.5).abs() < 1e-12,
            "0.3 and 0.4 in quadrature"
        );
        // Along the ray the sighting is less sure than across it.
        let f = |p| Friend {
            position: p,
            sigma: 0.0,
        };
        let x = d(0, 0.0);
        assert!((x.friend_distance2(&f([0.8, 0.0, 10.0]), 0.0) - 4.0).abs() < 1e-12);
        assert!((x.friend_distance2(&f([0.0, 0.8, 10.0]), 0.0) - 16.0).abs() < 1e-12);
        assert_eq!(s.len(), 2);
        assert_eq!(s[0].len(), 1);
        assert_eq!(s[1].len(), 2);
    }
}
