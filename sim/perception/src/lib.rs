//! Camera perception for the swarm (`swarm::perception::Sensor`): every UAV carries a camera; at each perception tick
//! all cameras of the swarm are rendered in one batch from the site's splats plus meshes for the other aircraft,
//! and the UAV's prior map (the static site alone, from the same pose) is rendered beside it. Detection works on
//! the pixels only: difference against the prior, threshold, connected components, size checks; each blob becomes a
//! bearing (its centroid's ray) and a range (the depth buffer) with noise; blobs near a friend the UAV knows over its
//! links are dropped (friend-or-foe). Weather and light ([`swarm::perception::Conditions`]) are applied to the frames
//! first. The true positions are used for drawing the world and for scoring detections, never for detecting.
//!
//! Frames: scene ENU in, COLMAP camera-from-world cameras (OpenCV axes) for the renderer, pixels with centres at
//! `(i + 0.5, j + 0.5)`.

pub mod bodies;
pub mod conditions;
pub mod dataset;
pub mod detect;
pub mod detector;
pub mod rig;
pub mod score;
pub mod sensor;
pub mod synthetic;

pub use detector::{Detector, DetectorError, FrameInput};
pub use sensor::{CameraSensor, DETECTION_METRICS, SensorError, SensorOptions};
