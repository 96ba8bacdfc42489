//! The world: how many UAVs, where they start, where they fly (swarm-model §1, §3).

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct WorldConfig {
    /// Number of UAVs in the swarm (Table 1: 20).
    pub n_uavs: usize,
    /// Initial formation: `grid` (rows x cols at spacing d0) or `random` (uniform in a square of side `spread`).
    pub formation: Formation,
    /// Columns of the initial `grid` formation.
    pub grid_cols: usize,
    /// Side of the random initial square (paper units).
    pub spread: f64,
    /// Initial altitude above the ground (paper units).
    pub altitude: f64,
    /// Random initial altitude offsets, uniform in ±this (paper units): a 3-D start lets separation use the fast
    /// altitude loop as well as the slow heading loop.
    pub altitude_jitter: f64,
    /// UAV radius for collisions with the site (paper units).
    pub uav_radius: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Formation {
    Grid,
    Random,
}

impl Default for WorldConfig {
    fn default() -> Self {
        Self {
            n_uavs: 20,
            formation: Formation::Grid,
            grid_cols: 5,
            spread: 3.0,
            altitude: 10.0,
            altitude_jitter: 0.0,
            uav_radius: 0.05,
        }
    }
}
