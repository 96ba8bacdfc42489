//! Time steps and the length scale (swarm-model §1).

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct TimeConfig {
    /// Swarm-controller step (s); the paper's figures use 1 s.
    pub dt_swarm: f64,
    /// Autopilot (physics) step (s); must divide `dt_swarm`.
    pub dt_autopilot: f64,
    /// Simulated duration (s).
    pub duration: f64,
}

impl Default for TimeConfig {
    fn default() -> Self {
        Self {
            dt_swarm: 1.0,
            dt_autopilot: 0.01,
            duration: 120.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct UnitsConfig {
    /// Multiplies every length and speed of Table 1 (maps the dimensionless setting onto a metric site).
    pub length_scale: f64,
}

impl Default for UnitsConfig {
    fn default() -> Self {
        Self { length_scale: 1.0 }
    }
}
