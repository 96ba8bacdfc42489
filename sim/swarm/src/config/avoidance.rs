//! Collision avoidance at the autopilot's rate (a model choice: the swarm model has none; see
//! `crate::avoidance`).

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct AvoidanceConfig {
    /// Re-check the held command between swarm steps against the neighbours each UAV knows (false: the model as
    /// written, where only the swarm controller's separation keeps UAVs apart, once per `dt_swarm`). It acts on
    /// the paper's autopilot and on a quadrotor that tracks the autopilot's reference (`vehicle.guidance =
    /// "autopilot"`); a quadrotor under velocity guidance holds its setpoint for the whole step.
    pub enabled: bool,
    /// Predicted separation to keep from every known neighbour (paper units × `units.length_scale`): between the
    /// collision metric's `metrics.r_coll` (0.15) and the formation's spacing `swarm.d0` (0.3), at which it would
    /// act all the time.
    pub r_safe: f64,
    /// How far ahead each candidate command is flown by the UAV's own autopilot model (s).
    pub horizon_s: f64,
    /// How often the command is re-checked (s): a multiple of `time.dt_autopilot`, at most `time.dt_swarm`.
    pub every_s: f64,
    /// Whether, within a step, a UAV re-hears the neighbours it heard at the step's start at every check (their
    /// position beacons over the links the channel found for the step); false: it flies them on at their heard
    /// velocity from where they were.
    pub beacons: bool,
    /// The altitude offset of the climbing and sinking candidates (paper units × `units.length_scale`).
    pub dz: f64,
    /// What one unit of deviation from the swarm controller's command costs, in intrusion into `r_safe` (paper
    /// units × `units.length_scale`): a candidate replaces the command only when it intrudes this much less per
    /// unit of deviation (speed / v_max + heading / π + altitude / dz).
    pub deviation_cost: f64,
}

impl Default for AvoidanceConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            r_safe: 0.25,
            horizon_s: 1.5,
            every_s: 0.1,
            beacons: true,
            dz: 0.3,
            deviation_cost: 0.02,
        }
    }
}
