//! The swarm controller: neighbourhoods, synergy, separation, navigation, noise (swarm-model §3).

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Decay {
    Distance,
    Time,
    Gaussian,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ControlRatio {
    PerAxis,
    PerBehaviour,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum NoiseKind {
    Uniform,
    Gaussian,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum NavKind {
    Constant,
    Normalised,
    Goal,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Neighbourhood {
    Topological,
    Metric,
}

/// Direction of the invader-elasticity push.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Elasticity {
    /// Away from the invader as seen from each UAV (the design note's `(p_i − p_o)/r`).
    Individual,
    /// Away from the invader as seen from the group centroid: the group evades as one body.
    Group,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Potential {
    Synergy,
    OlfatiSaber,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct SwarmConfig {
    /// Topological neighbours per UAV.
    pub k: usize,
    /// With the channel in the loop, a neighbour whose link fails is kept in the UAV's neighbourhood from its last
    /// news for this long (s; 0: forgotten at once), at the position its news predicts, brought nearer by twice
    /// its uncertainty `neighbour_sigma_per_s · age` (paper units × `units.length_scale` per second).
    pub neighbour_memory_s: f64,
    /// Growth of a remembered neighbour's position uncertainty with the age of its news (paper units × `units.length_scale` per second).
    pub neighbour_sigma_per_s: f64,
    /// Probability of keeping each of the k neighbours (probabilistic topological interaction).
    pub p_keep: f64,
    /// `topological` (the k nearest, kept with probability `p_keep`) or `metric` (all within `r_neighbour`).
    pub neighbourhood: Neighbourhood,
    /// Radius of the metric neighbourhood.
    pub r_neighbour: f64,
    /// Velocity-synergy weight c_v.
    pub c_v: f64,
    /// Position-synergy weight c_p.
    pub c_p: f64,
    /// Expected distance d0.
    pub d0: f64,
    /// Decay λ of the position synergy.
    pub lambda: f64,
    /// Decay of the position synergy: `distance` (e^{−λr}), `time` (c_p e^{−λt}) or `gaussian` (e^{−λr²}).
    pub decay: Decay,
    /// The cohesion/separation term: `synergy` (the paper's) or `olfati_saber`.
    pub potential: Potential,
    /// Invader elasticity k_e and its range R_c (also the perception/confrontation range).
    pub k_e: f64,
    /// Range R_c of the invader elasticity: a disturbance inside it is confronted.
    pub r_c: f64,
    /// Direction of the invader-elasticity push: `individual` (away from the invader per UAV) or `group` (as one body).
    pub elasticity: Elasticity,
    /// Navigation force f_nav.
    pub f_nav: [f64; 3],
    /// `constant` (f_nav), `normalised` (f_nav / ‖f_nav‖) or `goal` (‖f_nav‖ toward `goal`).
    pub nav: NavKind,
    /// Goal point for `nav = "goal"` (paper units, relative to the initial centroid).
    pub goal: [f64; 3],
    /// Random disturbance amplitude a.
    pub noise: f64,
    /// Distribution of the random disturbance: `uniform` in [−a, a] or `gaussian` with std a.
    pub noise_kind: NoiseKind,
    /// Inertia w.
    pub inertia: f64,
    /// Input control ratio K.
    pub control_ratio: [f64; 3],
    /// How `control_ratio` applies: `per_axis` (K = diag) or `per_behaviour` (position, velocity, navigation).
    pub control_ratio_kind: ControlRatio,
    /// Short-range separation (model choice): `u_s = k_s Σ_{r < r_s} (r_s − r)/r · (p_i − p_j)` over the heard
    /// neighbours, a sum so a single close neighbour is not averaged away, added to the desired velocity after
    /// the speed clip (cruise at v_max would otherwise mask it). 0 disables it.
    pub separation_gain: f64,
    /// Radius r_s of the short-range separation.
    pub separation_radius: f64,
    /// Also separate on the offset predicted this far ahead (s) from the current velocities (0: off).
    pub separation_lookahead: f64,
    /// Olfati-Saber potential parameters (when `potential = "olfati_saber"`).
    pub os_a: f64,
    /// Olfati-Saber potential parameter b.
    pub os_b: f64,
    /// Olfati-Saber σ-norm parameter ε.
    pub os_eps: f64,
    /// Olfati-Saber bump-function parameter h.
    pub os_h: f64,
}

impl Default for SwarmConfig {
    fn default() -> Self {
        Self {
            k: 7,
            neighbour_memory_s: 3.0,
            neighbour_sigma_per_s: 0.1,
            p_keep: 1.0,
            neighbourhood: Neighbourhood::Topological,
            r_neighbour: 2.0,
            c_v: 0.97,
            c_p: 0.97,
            d0: 0.3,
            lambda: 0.03,
            decay: Decay::Distance,
            potential: Potential::Synergy,
            k_e: 0.2,
            r_c: 10.0,
            elasticity: Elasticity::Individual,
            f_nav: [1.0, 1.0, 0.0],
            nav: NavKind::Constant,
            goal: [100.0, 100.0, 0.0],
            noise: 0.03,
            noise_kind: NoiseKind::Uniform,
            inertia: 0.8,
            control_ratio: [0.2, 0.2, 0.15],
            control_ratio_kind: ControlRatio::PerAxis,
            separation_gain: 2.0,
            separation_radius: 0.6,
            separation_lookahead: 1.0,
            os_a: 5.0,
            os_b: 5.0,
            os_eps: 0.1,
            os_h: 0.2,
        }
    }
}
