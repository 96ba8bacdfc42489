//! The threat picture: what the swarm knows of the disturbances. With ground-truth perception entry `o` is
//! disturbance `o` itself; with camera perception the entries are the tracker's tracks (detections in the UAVs'
//! rendered frames, fused). The fission–fusion logic and the controllers read only this picture; the
//! disturbances' true states act on the world (jamming, homing, hits) and on the metrics.

use serde::{Deserialize, Serialize};

use crate::vec3::V3;

/// Where the threat picture comes from (`perception.mode` in the scenario).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ThreatSource {
    /// The disturbances' true states (the paper's assumption).
    #[default]
    GroundTruth,
    /// Tracks fused from detections in the UAVs' camera frames.
    Camera,
}

/// One threat as the swarm knows it (scene ENU).
#[derive(Debug, Clone, PartialEq)]
pub struct Threat {
    pub position: V3,
    pub velocity: V3,
    /// The sub-swarm confronting it, if any.
    pub group: Option<usize>,
    /// Whether it can trigger a fission: cleared when its group fuses, set again once it is beyond R_c of the parent
    /// (so a threat that trails a fusing sub-swarm does not trigger a new fission at once).
    pub armed: bool,
    /// Whether a sub-swarm was ever assigned to it.
    pub ever_assigned: bool,
    /// False once its track is dropped (the last estimate is kept, and ignored).
    pub alive: bool,
}

impl Threat {
    /// A new threat first seen at `position` moving at `velocity` (a new track).
    pub fn seen(position: V3, velocity: V3) -> Self {
        Self {
            position,
            velocity,
            group: None,
            armed: true,
            ever_assigned: false,
            alive: true,
        }
    }
}
