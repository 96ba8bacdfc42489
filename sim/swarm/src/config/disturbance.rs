//! The disturbances' homing model (swarm-model §5).

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum DisturbanceKinematics {
    Holonomic,
    FixedWing,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Fallback {
    ParentCentroid,
    LastHeading,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct DisturbanceConfig {
    /// Number of disturbances.
    pub count: usize,
    /// Perception radius R_p: homes on the nearest UAV inside it.
    pub r_p: f64,
    /// What a disturbance homes on when no UAV is within R_p: `parent_centroid` (the swarm) or `last_heading`.
    pub fallback: Fallback,
    /// `holonomic` (moves toward its target at `speed`) or `fixed_wing` (the autopilot with the `fw_*` limits; cannot hover).
    pub kinematics: DisturbanceKinematics,
    /// Speed of holonomic disturbances (below v_max so a luring sub-swarm can disengage).
    pub speed: f64,
    /// Noise amplitude of holonomic disturbances.
    pub noise: f64,
    /// Fixed-wing limits.
    pub fw_v_min: f64,
    /// Fixed-wing maximum speed.
    pub fw_v_max: f64,
    /// Fixed-wing maximum lateral overload (g).
    pub fw_n_max: f64,
    /// A UAV closer than this counts as hit (default d0).
    pub r_hit: f64,
    /// A disturbance held within R_c of a sub-swarm's centroid for this long in a row (s) is neutralised: it is out
    /// of the fight (it no longer flies, jams, is seen or sensed). None: never, so a lured threat can follow its
    /// sub-swarm home (§5 as written).
    pub neutralise_after_s: Option<f64>,
}

impl Default for DisturbanceConfig {
    fn default() -> Self {
        Self {
            count: 3,
            r_p: 10.0,
            fallback: Fallback::ParentCentroid,
            kinematics: DisturbanceKinematics::Holonomic,
            speed: 0.7,
            noise: 0.03,
            fw_v_min: 0.6,
            fw_v_max: 0.8,
            fw_n_max: 1.0,
            r_hit: 0.3,
            neutralise_after_s: None,
        }
    }
}
