//! The threat picture: what the swarm knows of the disturbances. Its entries are the threats that the swarm's
//! confirmed tracks ([`crate::picture`]) stand for, whatever the perception: ground truth is a perfect detector
//! feeding the same tracker as the cameras, so no rule ever reads a disturbance's identity. The fission–fusion
//! logic and the controllers read only this picture; the disturbances' true states act on the world (jamming,
//! homing, hits) and on the metrics.

use serde::{Deserialize, Serialize};

use crate::vec3::V3;

/// Where the threat picture comes from (`perception.mode` in the scenario).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ThreatSource {
    /// A perfect detector: every disturbance's true position, each tick (the paper's assumption), through the
    /// same tracker as the cameras.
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
    /// When its track was lost (it is remembered for re-identification, [`crate::tracking::ReidConfig`]).
    pub lost_at: Option<f64>,
}

impl Threat {
    /// Where the swarm believes it is at `t`: its estimate while tracked; once lost, its last fix carried on by
    /// its last velocity for at most `memory_s` (then `None`: forgotten).
    pub fn estimate(&self, t: f64, memory_s: f64) -> Option<V3> {
        match self.lost_at {
            _ if self.alive => Some(self.position),
            Some(lost) if t - lost <= memory_s => {
                let dt = (t - lost).max(0.0);
                Some(crate::vec3::add(
                    self.position,
                    crate::vec3::scale(self.velocity, dt),
                ))
            }
            _ => None,
        }
    }

    /// A new threat first seen at `position` moving at `velocity` (a new track).
    pub fn seen(position: V3, velocity: V3) -> Self {
        Self {
            position,
            velocity,
            group: None,
            armed: true,
            ever_assigned: false,
            alive: true,
            lost_at: None,
        }
    }
}
