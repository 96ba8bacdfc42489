//! The threat picture: what the swarm knows of the disturbances. Its entries are the threats that the swarm's
//! confirmed tracks ([`crate::picture`]) stand for, whatever the perception: ground truth is a perfect detector
//! feeding the same tracker as the cameras, so no rule ever reads a disturbance's identity. The fission–fusion
//! logic and the controllers read only this picture; the disturbances' true states act on the world (jamming,
//! homing, hits) and on the metrics.

use serde::{Deserialize, Serialize};

use crate::vec3::V3;

/// Where the threat picture comes from (`perception.mode` in the scenario).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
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
    /// Where the swarm believes it is at `t`, given the centroid of the sub-swarm luring it (if one does): its
    /// estimate while tracked; once lost, with its lure (a lured threat homes on the sub-swarm that draws it off;
    /// lost from sight, it is taken to be where its lure is), else at its last fix, for at most `memory_s`; then
    /// `None` (forgotten).
    pub fn estimate(&self, t: f64, memory_s: f64, lure: Option<V3>) -> Option<V3> {
        match self.lost_at {
            _ if self.alive => Some(self.position),
            Some(lost) if t - lost <= memory_s => Some(lure.unwrap_or(self.position)),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lost_threat_is_with_its_lure_or_at_its_last_fix_until_forgotten() {
        let mut t = Threat::seen([1.0, 2.0, 3.0], [1.0, 0.0, 0.0]);
        assert_eq!(
            t.estimate(5.0, 90.0, Some([9.0; 3])),
            Some([1.0, 2.0, 3.0]),
            "tracked"
        );
        t.alive = false;
        t.lost_at = Some(10.0);
        assert_eq!(
            t.estimate(20.0, 90.0, Some([9.0; 3])),
            Some([9.0; 3]),
            "with its lure"
        );
        assert_eq!(
            t.estimate(20.0, 90.0, None),
            Some([1.0, 2.0, 3.0]),
            "at its last fix"
        );
        assert_eq!(t.estimate(101.0, 90.0, None), None, "forgotten");
        t.lost_at = None;
        assert_eq!(t.estimate(11.0, 90.0, None), None, "a friend all along");
    }
}
