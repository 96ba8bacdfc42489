//! The detector interface: what finds the aircraft in a tick's frames. Three implementations ship, chosen by
//! `perception.detection.detector` (`--detector`): [`change::ChangeDetector`] (differencing against the empty-site
//! render from the same pose: a background the simulator knows exactly and a real UAV never has, so an oracle
//! upper bound), [`egomotion::EgoMotionDetector`] (the UAV's own previous frame warped by its known motion and
//! depth: no prior map) and [`onnx::OnnxDetector`] (a user's YOLO-style model run with tract). The Python package
//! adds any callable. A detector returns [`Blob`]s per frame (pixels, centroid, range); boxes become blobs through
//! [`boxes::blob_of_box`], so every detector's output goes through the same size checks, noise and friend-or-foe.

pub mod boxes;
pub mod change;
pub mod egomotion;
pub mod onnx;
pub mod onnx_model;

use std::path::PathBuf;

use glam::Vec3;
use splat_render::Camera;
use swarm::perception::{DetectionConfig, DetectorSpec};

pub use crate::detect::Blob;
pub use boxes::PixelBox;

/// One camera's frame at a tick, as a detector sees it.
pub struct FrameInput<'a> {
    /// Which UAV carries the camera (detectors with memory keep it per UAV).
    pub uav: usize,
    /// Simulated time of the tick (s).
    pub t: f64,
    pub camera: &'a Camera,
    /// The observed frame after weather, light and sensor noise: linear RGB in 0..1, row-major, pixel centres at
    /// `(i + 0.5, j + 0.5)`.
    pub rgb: &'a [Vec3],
    /// Distance along each pixel's ray to what it sees (metres; 0: nothing, the sky), from the rendered depth.
    pub distance: &'a [f32],
    /// The UAV's prior map (the empty site from the same pose, same fog): given only to detectors whose
    /// [`Detector::uses_prior`] is true.
    pub prior: Option<&'a [Vec3]>,
}

#[derive(Debug, thiserror::Error)]
pub enum DetectorError {
    #[error("ONNX model {path}: {message}")]
    Model { path: PathBuf, message: String },
    #[error("the {detector} detector failed at t = {t} s: {message}")]
    Failed {
        detector: String,
        t: f64,
        message: String,
    },
    #[error("{0}")]
    Config(String),
}

/// What finds aircraft in frames. `detect` gets every camera of one tick (a learned detector runs them as one
/// batch) and returns each frame's blobs, in frame order.
pub trait Detector: Send + Sync {
    /// The name the reports give it (`change`, `egomotion`, `onnx:PATH`, `python:NAME`).
    fn name(&self) -> String;
    /// Whether it needs the prior map (then the renderer draws it beside each frame).
    fn uses_prior(&self) -> bool {
        false
    }
    fn detect(&mut self, frames: &[FrameInput<'_>]) -> Result<Vec<Vec<Blob>>, DetectorError>;
}

/// The detector `cfg.detector` names, for frames of `frame` (width, height) pixels. `python` has no
/// implementation here: the Python package builds its own and hands it to the sensor.
pub fn build(cfg: &DetectionConfig, frame: (u32, u32)) -> Result<Box<dyn Detector>, DetectorError> {
    let spec: DetectorSpec = cfg.detector.parse().map_err(DetectorError::Config)?;
    Ok(match spec {
        DetectorSpec::Change => Box::new(change::ChangeDetector::new(cfg.colour_threshold)),
        DetectorSpec::EgoMotion => Box::new(egomotion::EgoMotionDetector::new(
            cfg.egomotion.clone(),
            cfg.max_fraction,
        )),
        DetectorSpec::Onnx(path) => {
            Box::new(onnx::OnnxDetector::load_for(&path, &cfg.onnx, Some(frame))?)
        }
        DetectorSpec::Python => {
            return Err(DetectorError::Config(
                "detector \"python\" is a callable given to the Python package's simulate(detector=...); \
                 from the CLI use change, egomotion or onnx:PATH"
                    .into(),
            ));
        }
    })
}
