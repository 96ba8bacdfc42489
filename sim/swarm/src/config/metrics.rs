//! Metrics and their thresholds (swarm-model §10).

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Differentiation {
    Distance,
    Fraction,
    Components,
    Depolarization,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum CounterpointKind {
    Safe,
    SizeMatch,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct MetricsConfig {
    /// The differentiation index: `distance` (default, D = Σ_g N_g ‖c_g − c‖ / (N R_c)), `fraction` (N_sub / N), `components` (connected components of the interaction graph) or `depolarization` (1 − polarization).
    pub differentiation: Differentiation,
    /// Counterpoint accuracy: `safe` (default: disturbances assigned a sub-swarm and kept beyond r_safe) or `size_match`.
    pub counterpoint: CounterpointKind,
    /// Protected radius around the parent centroid.
    pub r_safe: f64,
    /// Cluster edge length.
    pub r_cluster: f64,
    /// UAV–UAV collision distance.
    pub r_coll: f64,
    /// Trajectory rows are written every this many swarm steps.
    pub trajectory_every: usize,
    /// A disturbance inside R_c of the parent that no confirmed track stood for within this long is a missed
    /// (or late) detection (s).
    pub late_detection_s: f64,
    /// The tracking metrics' `d_max`: a true position and an estimate this far apart have similarity 0, half
    /// as far 0.5, the CLEAR and IDF1 match threshold (paper units × `units.length_scale`).
    pub track_match_m: f64,
}

impl Default for MetricsConfig {
    fn default() -> Self {
        Self {
            differentiation: Differentiation::Distance,
            counterpoint: CounterpointKind::Safe,
            r_safe: 3.0,
            r_cluster: 5.0,
            r_coll: 0.15,
            trajectory_every: 1,
            late_detection_s: 5.0,
            track_match_m: 2.0,
        }
    }
}
