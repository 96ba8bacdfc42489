//! The autopilot's limits and constants (swarm-model §2).

use serde::{Deserialize, Serialize};

/// How the four autopilot constants are read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ParamKind {
    /// `(τ_v, τ_ψ, τ_ḣ, τ_h)` time constants.
    TimeConstants,
    /// `(τ_v, τ_ψ, a_ḣ, a_h)`: the altitude pair as gains `ḧ = −a_ḣ ḣ + a_h (h_c − h)`.
    Gains,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct AutopilotConfig {
    /// Min horizontal velocity (0: can hover).
    pub v_min: f64,
    /// Max horizontal velocity (Table 1: 0.86).
    pub v_max: f64,
    /// Max lateral overload (Table 1: 1.72 g).
    pub n_max: f64,
    /// Gravity (m/s²) in the turn-rate limit `|ψ̇| ≤ n_max g / max(v, v_eps)`.
    pub g: f64,
    /// Speed floor in the turn-rate limit.
    pub v_eps: f64,
    /// Max climb rate (Table 1: 0.2).
    pub climb_max: f64,
    /// Max sink rate (Table 1: 1.0).
    pub sink_max: f64,
    /// Table 1 autopilot control parameters, in the order (τ_v, τ_ψ, τ_ḣ, τ_h).
    pub params: [f64; 4],
    /// How `params` are read: `time_constants` (τ_v, τ_ψ, τ_ḣ, τ_h) or `gains` (the altitude pair as gains).
    pub param_kind: ParamKind,
}

impl Default for AutopilotConfig {
    fn default() -> Self {
        Self {
            v_min: 0.0,
            v_max: 0.86,
            n_max: 1.72,
            g: 9.8,
            v_eps: 0.05,
            climb_max: 0.2,
            sink_max: 1.0,
            params: [0.70, 3.32, 0.5, 1.26],
            param_kind: ParamKind::TimeConstants,
        }
    }
}
