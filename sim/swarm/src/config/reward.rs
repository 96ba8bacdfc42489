//! The confrontation reward's weights and shapes (swarm-model §7).

use serde::{Deserialize, Serialize};

/// The confrontation reward (§7): the paper's terms, unit weights by default (model choice, configurable).
/// Per step: `w_sinr·S̄_parent − w_energy·Σ_sub ‖u‖²Δt − w_comm·n_sub/N − w_risk·Σ_o Risk(y_o) − w_cost·Cost(x)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct RewardConfig {
    /// Weight of the parent swarm's mean linear SINR.
    pub w_sinr: f64,
    /// Weight of the sub-swarm's control energy this step.
    pub w_energy: f64,
    /// Weight of the communication cost `n_sub / N`.
    pub w_comm: f64,
    /// Weight of the risk `Σ_o max(0, 1 − ‖p_o − c_parent‖ / y_max)` over the sub-swarm's disturbances.
    pub w_risk: f64,
    /// Weight of the path cost `min(x, x_max) / x_max`, `x` the sub-swarm centroid's path since fission.
    pub w_cost: f64,
    /// Risk range `y_max` (paper units; scaled by `units.length_scale`).
    pub y_max: f64,
    /// Path-cost range `x_max` (paper units; scaled by `units.length_scale`).
    pub x_max: f64,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            w_sinr: 1.0,
            w_energy: 1.0,
            w_comm: 1.0,
            w_risk: 1.0,
            w_cost: 1.0,
            y_max: 10.0,
            x_max: 10.0,
        }
    }
}
