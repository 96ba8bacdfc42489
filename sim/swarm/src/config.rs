//! Every constant of the swarm model (`shared/design/swarm-model.md`), with the paper's Table 1 values as
//! defaults. Serde + TOML; `deny_unknown_fields` so a typo names the field; [`SimConfig::validate`] names the field
//! and the allowed range. Lengths and speeds are in the paper's units times `units.length_scale` (metres when a
//! metric site is loaded).

use serde::{Deserialize, Serialize};

use crate::error::{SimError, check};

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    pub seed: u64,
    pub time: TimeConfig,
    pub units: UnitsConfig,
    pub world: WorldConfig,
    pub autopilot: AutopilotConfig,
    pub swarm: SwarmConfig,
    pub disturbance: DisturbanceConfig,
    pub fission: FissionConfig,
    pub channel: ChannelConfig,
    pub metrics: MetricsConfig,
    pub reward: RewardConfig,
    pub perception: crate::perception::PerceptionConfig,
    /// The model that flies the UAVs: the paper's autopilot (default) or a rigid-body quadrotor.
    pub vehicle: crate::vehicle::VehicleConfig,
}

/// The confrontation reward (§7): the paper's terms, unit weights by default (model choice, configurable).
/// Per step: `w_sinr·S̄_parent − w_energy·Σ_sub ‖u‖²Δt − w_comm·n_sub/N − w_risk·Σ_o Risk(y_o) − w_cost·Cost(x)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WorldConfig {
    pub n_uavs: usize,
    /// Initial formation: `grid` (rows x cols at spacing d0) or `random` (uniform in a square of side `spread`).
    pub formation: Formation,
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

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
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

/// How the four autopilot constants are read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ParamKind {
    /// `(τ_v, τ_ψ, τ_ḣ, τ_h)` time constants.
    TimeConstants,
    /// `(τ_v, τ_ψ, a_ḣ, a_h)`: the altitude pair as gains `ḧ = −a_ḣ ḣ + a_h (h_c − h)`.
    Gains,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AutopilotConfig {
    pub v_min: f64,
    /// Max horizontal velocity (Table 1: 0.86).
    pub v_max: f64,
    /// Max lateral overload (Table 1: 1.72 g).
    pub n_max: f64,
    pub g: f64,
    /// Speed floor in the turn-rate limit.
    pub v_eps: f64,
    /// Max climb rate (Table 1: 0.2).
    pub climb_max: f64,
    /// Max sink rate (Table 1: 1.0).
    pub sink_max: f64,
    /// Table 1 autopilot control parameters, in the order (τ_v, τ_ψ, τ_ḣ, τ_h).
    pub params: [f64; 4],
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

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Decay {
    Distance,
    Time,
    Gaussian,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControlRatio {
    PerAxis,
    PerBehaviour,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NoiseKind {
    Uniform,
    Gaussian,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NavKind {
    Constant,
    Normalised,
    Goal,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Neighbourhood {
    Topological,
    Metric,
}

/// Direction of the invader-elasticity push.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Elasticity {
    /// Away from the invader as seen from each UAV (the design note's `(p_i − p_o)/r`).
    Individual,
    /// Away from the invader as seen from the group centroid: the group evades as one body.
    Group,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Potential {
    Synergy,
    OlfatiSaber,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SwarmConfig {
    /// Topological neighbours per UAV.
    pub k: usize,
    /// With the channel in the loop, a neighbour whose link fails is kept in the UAV's neighbourhood from its last
    /// news for this long (s; 0: forgotten at once), at the position its news predicts, brought nearer by twice
    /// its uncertainty `neighbour_sigma_per_s · age` (paper units × `units.length_scale` per second).
    pub neighbour_memory_s: f64,
    pub neighbour_sigma_per_s: f64,
    /// Probability of keeping each of the k neighbours (probabilistic topological interaction).
    pub p_keep: f64,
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
    pub decay: Decay,
    pub potential: Potential,
    /// Invader elasticity k_e and its range R_c (also the perception/confrontation range).
    pub k_e: f64,
    pub r_c: f64,
    pub elasticity: Elasticity,
    /// Navigation force f_nav.
    pub f_nav: [f64; 3],
    pub nav: NavKind,
    /// Goal point for `nav = "goal"` (paper units, relative to the initial centroid).
    pub goal: [f64; 3],
    /// Random disturbance amplitude a.
    pub noise: f64,
    pub noise_kind: NoiseKind,
    /// Inertia w.
    pub inertia: f64,
    /// Input control ratio K.
    pub control_ratio: [f64; 3],
    pub control_ratio_kind: ControlRatio,
    /// Short-range separation (model choice): `u_s = k_s Σ_{r < r_s} (r_s − r)/r · (p_i − p_j)` over the heard
    /// neighbours, a sum so a single close neighbour is not averaged away, added to the desired velocity after
    /// the speed clip (cruise at v_max would otherwise mask it). 0 disables it.
    pub separation_gain: f64,
    pub separation_radius: f64,
    /// Also separate on the offset predicted this far ahead (s) from the current velocities (0: off).
    pub separation_lookahead: f64,
    /// Olfati-Saber potential parameters (when `potential = "olfati_saber"`).
    pub os_a: f64,
    pub os_b: f64,
    pub os_eps: f64,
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

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DisturbanceKinematics {
    Holonomic,
    FixedWing,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Fallback {
    ParentCentroid,
    LastHeading,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DisturbanceConfig {
    pub count: usize,
    /// Perception radius R_p: homes on the nearest UAV inside it.
    pub r_p: f64,
    pub fallback: Fallback,
    pub kinematics: DisturbanceKinematics,
    /// Speed of holonomic disturbances (below v_max so a luring sub-swarm can disengage).
    pub speed: f64,
    /// Noise amplitude of holonomic disturbances.
    pub noise: f64,
    /// Fixed-wing limits.
    pub fw_v_min: f64,
    pub fw_v_max: f64,
    pub fw_n_max: f64,
    /// A UAV closer than this counts as hit (default d0).
    pub r_hit: f64,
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
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ConfrontMode {
    Lure,
    Trap,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LureDirection {
    /// Straight away from the parent centroid (`p_o + 0.8 R_p unit(p_o − c_parent)`).
    Away,
    /// Away from the parent's path: the component of `p_o − c_parent` across the parent's heading.
    Lateral,
}

/// What the parent does while a sub-swarm returns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ParentFuse {
    /// Keep flying `f_nav` (scaled by `parent_nav_scale_fuse`).
    Continue,
    /// Turn to meet the returning sub-swarm (navigation toward its centroid, scaled by `parent_nav_scale_fuse`).
    Meet,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FissionConfig {
    pub enabled: bool,
    /// Single-linkage radius grouping detected disturbances into threat groups.
    pub group_radius: f64,
    /// Sub-swarm size per threat group.
    pub n_sub: usize,
    /// How many sub-swarms may confront at once. 0 (the paper's rule): one per threat group (single linkage
    /// within `group_radius`). A number k: the detected disturbances are split into at most k groups (closest
    /// centroids merged first, ignoring `group_radius`), each with its own sub-swarm; with k already
    /// confronting, a new detection joins the nearest of them. The sub-swarm-size sweep varies it.
    pub subswarms: usize,
    /// Bounds of the size when a policy chooses it.
    pub n_min: usize,
    pub n_max: usize,
    pub mode: ConfrontMode,
    pub lure_direction: LureDirection,
    /// Lure target distance beyond the disturbance, as a fraction of R_p.
    pub lure_distance: f64,
    /// With `lure_direction = "lateral"`: how far the lure direction tilts back against the parent's heading
    /// (0 = straight across, 1 = 45° back, −1 = 45° forward).
    pub lure_rearward: f64,
    pub r_trap: f64,
    /// A threat is detected (and starts a fission) this far beyond R_c from c_parent: 0 is the paper's rule
    /// (detected inside R_c). More gives a sub-swarm room to lure a threat that tail-chases the parent just
    /// outside R_c until the parent slows down (sea_reconnaissance's enemies do).
    pub detect_margin: f64,
    /// Disengage when every disturbance is this far beyond R_c from c_parent (and no parent UAV within R_p)...
    pub disengage_margin: f64,
    /// A threat disarmed by its group's fusion is armed again once it is `R_c + disengage_margin` from c_parent,
    /// or, when set, this long after the fusion (s) wherever it is: a threat that followed its sub-swarm home
    /// is then detected again and lured off by a new sub-swarm instead of reaching the parent unopposed.
    pub rearm_after_s: Option<f64>,
    /// ...and, when set, no sub-swarm UAV within R_p of them either (the threats lost it, so they do not follow
    /// it home)...
    pub disengage_requires_sub_clear: bool,
    /// ...or after this long (s).
    pub t_confront_max: f64,
    /// Merge when the sub-swarm centroid is this close to the parent's.
    pub d_join: f64,
    /// Scale of the parent's navigation force while a sub-swarm confronts (1 = fly on).
    pub parent_nav_scale_split: f64,
    /// Whether returning members feel u_e from the threats they confronted (the design note: they skip it).
    pub avoid_own_threats_when_fusing: bool,
    /// What the parent does while a sub-swarm returns.
    pub parent_fuse: ParentFuse,
    /// Scale of the parent's navigation force while a sub-swarm returns to fuse (0 = wait for it).
    pub parent_nav_scale_fuse: f64,
    /// Stop waiting (fly on at full navigation) while a returning sub-swarm's threats are within R_c.
    pub parent_flies_on_when_threatened: bool,
}

impl Default for FissionConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            group_radius: 5.0,
            n_sub: 5,
            subswarms: 0,
            n_min: 2,
            n_max: 8,
            mode: ConfrontMode::Lure,
            lure_direction: LureDirection::Away,
            lure_distance: 0.8,
            lure_rearward: 0.5,
            r_trap: 2.0,
            detect_margin: 0.0,
            rearm_after_s: None,
            disengage_margin: 5.0,
            disengage_requires_sub_clear: false,
            t_confront_max: 60.0,
            d_join: 3.0,
            parent_nav_scale_split: 1.0,
            avoid_own_threats_when_fusing: false,
            parent_fuse: ParentFuse::Continue,
            parent_nav_scale_fuse: 1.0,
            parent_flies_on_when_threatened: false,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ChannelMode {
    Paper,
    Realistic,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Receiver {
    ParentCentroid,
    NearestNeighbour,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ChannelConfig {
    pub mode: ChannelMode,
    pub paper: radio::PaperSinr,
    pub realistic: radio::RealisticChannel,
    /// Jammer transmit power of a disturbance in realistic mode (dBm).
    pub jammer_power_dbm: f64,
    pub receiver: Receiver,
    /// Neighbour information (and camera detections) only over working links, as `link` decides from each link's
    /// SINR in the channel `mode`; off: every link works.
    pub in_the_loop: bool,
    pub link_threshold_db: f64,
    /// How a link's SINR decides whether a packet gets through.
    pub link: LinkModel,
    /// Width (dB) of the `logistic` packet-error curve: 10 %–90 % delivery over about 4.4 widths.
    pub link_width_db: f64,
}

/// Packet delivery from a link's SINR.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LinkModel {
    /// Delivered when the SINR is at least `link_threshold_db`.
    Threshold,
    /// Delivered with probability `1 / (1 + exp(−(SINR_dB − link_threshold_db) / link_width_db))` (a packet-error
    /// curve; one draw per link and step from the receiver's stream).
    Logistic,
}

impl Default for ChannelConfig {
    fn default() -> Self {
        Self {
            mode: ChannelMode::Paper,
            paper: radio::PaperSinr::default(),
            realistic: radio::RealisticChannel::default(),
            jammer_power_dbm: 20.0,
            receiver: Receiver::ParentCentroid,
            in_the_loop: true,
            link_threshold_db: -15.0,
            link: LinkModel::Threshold,
            link_width_db: 2.0,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Differentiation {
    Distance,
    Fraction,
    Components,
    Depolarization,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CounterpointKind {
    Safe,
    SizeMatch,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MetricsConfig {
    pub differentiation: Differentiation,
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

impl SimConfig {
    /// Check every field against its allowed range; the error names the field.
    pub fn validate(&self) -> Result<(), SimError> {
        let t = &self.time;
        self.vehicle.validate(t.dt_swarm, t.dt_autopilot)?;
        check(
            "time.dt_swarm",
            t.dt_swarm,
            t.dt_swarm > 0.0 && t.dt_swarm <= 10.0,
            "0 < dt_swarm <= 10 s",
        )?;
        check(
            "time.dt_autopilot",
            t.dt_autopilot,
            t.dt_autopilot > 0.0,
            "> 0 s",
        )?;
        let ratio = t.dt_swarm / t.dt_autopilot;
        check(
            "time.dt_autopilot",
            t.dt_autopilot,
            (ratio - ratio.round()).abs() < 1e-6 && ratio >= 1.0,
            "an integer divisor of time.dt_swarm",
        )?;
        check(
            "time.duration",
            t.duration,
            t.duration > 0.0 && t.duration <= 1e6,
            "0 < duration <= 1e6 s",
        )?;
        check(
            "units.length_scale",
            self.units.length_scale,
            self.units.length_scale > 0.0,
            "> 0",
        )?;
        let w = &self.world;
        check(
            "world.n_uavs",
            w.n_uavs as f64,
            w.n_uavs >= 1 && w.n_uavs <= 10_000_000,
            "1..=10000000",
        )?;
        check(
            "world.grid_cols",
            w.grid_cols as f64,
            w.grid_cols >= 1,
            ">= 1",
        )?;
        check("world.spread", w.spread, w.spread > 0.0, "> 0")?;
        check(
            "world.altitude_jitter",
            w.altitude_jitter,
            w.altitude_jitter >= 0.0 && w.altitude_jitter < w.altitude,
            "0 <= altitude_jitter < altitude",
        )?;
        check(
            "world.uav_radius",
            w.uav_radius,
            w.uav_radius >= 0.0,
            ">= 0",
        )?;
        let a = &self.autopilot;
        check("autopilot.v_max", a.v_max, a.v_max > 0.0, "> 0")?;
        check(
            "autopilot.v_min",
            a.v_min,
            a.v_min >= 0.0 && a.v_min <= a.v_max,
            "0 <= v_min <= v_max",
        )?;
        check("autopilot.n_max", a.n_max, a.n_max > 0.0, "> 0")?;
        check("autopilot.g", a.g, a.g > 0.0, "> 0")?;
        check("autopilot.v_eps", a.v_eps, a.v_eps > 0.0, "> 0")?;
        check("autopilot.climb_max", a.climb_max, a.climb_max > 0.0, "> 0")?;
        check("autopilot.sink_max", a.sink_max, a.sink_max > 0.0, "> 0")?;
        for (i, p) in a.params.iter().enumerate() {
            check(
                &format!("autopilot.params[{i}]"),
                *p,
                *p > 0.0,
                "> 0 (time constants or gains)",
            )?;
        }
        let s = &self.swarm;
        check("swarm.k", s.k as f64, s.k >= 1, ">= 1")?;
        check(
            "swarm.p_keep",
            s.p_keep,
            s.p_keep > 0.0 && s.p_keep <= 1.0,
            "0 < p_keep <= 1",
        )?;
        check(
            "swarm.r_neighbour",
            s.r_neighbour,
            s.r_neighbour > 0.0,
            "> 0",
        )?;
        check("swarm.d0", s.d0, s.d0 > 0.0, "> 0")?;
        check("swarm.lambda", s.lambda, s.lambda >= 0.0, ">= 0")?;
        check("swarm.r_c", s.r_c, s.r_c > 0.0, "> 0")?;
        check("swarm.k_e", s.k_e, s.k_e >= 0.0, ">= 0")?;
        check(
            "swarm.separation_gain",
            s.separation_gain,
            s.separation_gain >= 0.0,
            ">= 0",
        )?;
        check(
            "swarm.separation_radius",
            s.separation_radius,
            s.separation_radius >= 0.0,
            ">= 0",
        )?;
        check("swarm.noise", s.noise, s.noise >= 0.0, ">= 0")?;
        check(
            "swarm.inertia",
            s.inertia,
            (0.0..1.0).contains(&s.inertia),
            "0 <= inertia < 1",
        )?;
        for (i, v) in s.control_ratio.iter().enumerate() {
            check(&format!("swarm.control_ratio[{i}]"), *v, *v >= 0.0, ">= 0")?;
        }
        for (i, v) in s.f_nav.iter().chain(s.goal.iter()).enumerate() {
            check(&format!("swarm.f_nav/goal[{i}]"), *v, true, "finite")?;
        }
        let d = &self.disturbance;
        check("disturbance.r_p", d.r_p, d.r_p > 0.0, "> 0")?;
        check("disturbance.speed", d.speed, d.speed >= 0.0, ">= 0")?;
        check("disturbance.r_hit", d.r_hit, d.r_hit >= 0.0, ">= 0")?;
        check(
            "disturbance.fw_v_min",
            d.fw_v_min,
            d.fw_v_min > 0.0 && d.fw_v_min <= d.fw_v_max,
            "0 < fw_v_min <= fw_v_max",
        )?;
        let f = &self.fission;
        check(
            "fission.n_sub",
            f.n_sub as f64,
            f.n_sub >= 1 && f.n_sub < w.n_uavs.max(2),
            "1 <= n_sub < world.n_uavs",
        )?;
        check(
            "fission.n_min",
            f.n_min as f64,
            f.n_min >= 1 && f.n_min <= f.n_max,
            "1 <= n_min <= n_max",
        )?;
        check(
            "fission.group_radius",
            f.group_radius,
            f.group_radius >= 0.0,
            ">= 0",
        )?;
        check(
            "fission.lure_distance",
            f.lure_distance,
            f.lure_distance >= 0.0,
            ">= 0",
        )?;
        check(
            "fission.lure_rearward",
            f.lure_rearward,
            (-2.0..=2.0).contains(&f.lure_rearward),
            "-2..=2 (negative tilts the lure forward)",
        )?;
        check(
            "fission.t_confront_max",
            f.t_confront_max,
            f.t_confront_max > 0.0,
            "> 0 s",
        )?;
        check("fission.d_join", f.d_join, f.d_join > 0.0, "> 0")?;
        if let Some(t) = f.rearm_after_s {
            check(
                "fission.rearm_after_s",
                t,
                t >= 0.0,
                ">= 0 (or leave it out)",
            )?;
        }
        check(
            "fission.detect_margin",
            f.detect_margin,
            f.detect_margin >= 0.0,
            ">= 0",
        )?;
        check(
            "fission.parent_nav_scale_fuse",
            f.parent_nav_scale_fuse,
            (0.0..=1.0).contains(&f.parent_nav_scale_fuse),
            "0..=1",
        )?;
        check(
            "fission.parent_nav_scale_split",
            f.parent_nav_scale_split,
            (0.0..=1.0).contains(&f.parent_nav_scale_split),
            "0..=1",
        )?;
        let m = &self.metrics;
        check("metrics.r_safe", m.r_safe, m.r_safe >= 0.0, ">= 0")?;
        check("metrics.r_cluster", m.r_cluster, m.r_cluster > 0.0, "> 0")?;
        check("metrics.r_coll", m.r_coll, m.r_coll >= 0.0, ">= 0")?;
        check(
            "metrics.trajectory_every",
            m.trajectory_every as f64,
            m.trajectory_every >= 1,
            ">= 1",
        )?;
        let c = &self.channel;
        check("channel.paper.pn", c.paper.pn, c.paper.pn > 0.0, "> 0")?;
        check(
            "channel.paper.alpha",
            c.paper.alpha,
            c.paper.alpha > 0.0,
            "> 0",
        )?;
        check(
            "channel.link_threshold_db",
            c.link_threshold_db,
            c.link_threshold_db.is_finite(),
            "a finite number of dB",
        )?;
        check(
            "channel.link_width_db",
            c.link_width_db,
            c.link_width_db > 0.0 && c.link_width_db.is_finite(),
            "> 0 dB",
        )?;
        let r = &self.reward;
        for (name, w) in [
            ("reward.w_sinr", r.w_sinr),
            ("reward.w_energy", r.w_energy),
            ("reward.w_comm", r.w_comm),
            ("reward.w_risk", r.w_risk),
            ("reward.w_cost", r.w_cost),
        ] {
            check(name, w, w.is_finite(), "a finite number")?;
        }
        let p = &self.perception;
        check(
            "perception.rate_hz",
            p.rate_hz,
            p.rate_hz > 0.0 && p.rate_hz.is_finite(),
            "> 0 (at most one tick happens per swarm step)",
        )?;
        let cam = &p.camera;
        check(
            "perception.camera.width",
            cam.width as f64,
            (8..=4096).contains(&cam.width),
            "8..=4096 pixels",
        )?;
        check(
            "perception.camera.height",
            cam.height as f64,
            (8..=4096).contains(&cam.height),
            "8..=4096 pixels",
        )?;
        check(
            "perception.camera.hfov_deg",
            cam.hfov_deg,
            cam.hfov_deg > 1.0 && cam.hfov_deg < 170.0,
            "1 < hfov_deg < 170",
        )?;
        check(
            "perception.camera.tilt_down_deg",
            cam.tilt_down_deg,
            (-89.0..=89.0).contains(&cam.tilt_down_deg),
            "-89..=89 degrees",
        )?;
        let d = &p.detection;
        check(
            "perception.detection.colour_threshold",
            d.colour_threshold as f64,
            d.colour_threshold > 0.0 && d.colour_threshold < 1.0,
            "0 < threshold < 1",
        )?;
        check(
            "perception.detection.max_range_m",
            d.max_range_m,
            d.max_range_m > 0.0,
            "> 0",
        )?;
        if let Err(e) = d.detector.parse::<crate::perception::DetectorSpec>() {
            return Err(SimError::OutOfRange {
                field: "perception.detection.detector".into(),
                value: format!("{:?}", d.detector),
                allowed: e,
            });
        }
        let (em, ox) = (&d.egomotion, &d.onnx);
        check(
            "perception.detection.egomotion.colour_threshold",
            em.colour_threshold as f64,
            em.colour_threshold > 0.0 && em.colour_threshold < 1.0,
            "0 < threshold < 1",
        )?;
        check(
            "perception.detection.egomotion.occlusion_tolerance",
            em.occlusion_tolerance as f64,
            em.occlusion_tolerance > 0.0 && em.occlusion_tolerance < 1.0,
            "0 < tolerance < 1",
        )?;
        check(
            "perception.detection.onnx.confidence",
            ox.confidence as f64,
            (0.0..1.0).contains(&ox.confidence),
            "0 <= confidence < 1",
        )?;
        check(
            "perception.detection.onnx.iou",
            ox.iou as f64,
            ox.iou > 0.0 && ox.iou <= 1.0,
            "0 < iou <= 1",
        )?;
        check(
            "perception.detection.onnx.pixel_scale",
            ox.pixel_scale as f64,
            ox.pixel_scale.is_finite() && ox.pixel_scale > 0.0,
            "> 0 (1 for inputs in 0..1, 255 for 0..255)",
        )?;
        for (k, s) in ox.std.iter().enumerate() {
            check(
                &format!("perception.detection.onnx.std[{k}]"),
                *s as f64,
                s.is_finite() && *s > 0.0,
                "> 0",
            )?;
        }
        check(
            "perception.detection.egomotion.grow_tolerance",
            em.grow_tolerance as f64,
            (0.0..1.0).contains(&em.grow_tolerance),
            "0 <= tolerance < 1 (0: no growing)",
        )?;
        check(
            "perception.detection.egomotion.min_seed_fraction",
            em.min_seed_fraction as f64,
            (0.0..=1.0).contains(&em.min_seed_fraction),
            "0..=1",
        )?;
        let c = &p.conditions;
        check(
            "perception.conditions.fog_beta",
            c.fog_beta as f64,
            c.fog_beta >= 0.0 && c.fog_beta.is_finite(),
            ">= 0 per metre",
        )?;
        check(
            "perception.conditions.brightness",
            c.brightness as f64,
            c.brightness > 0.0 && c.brightness <= 4.0,
            "0 < brightness <= 4",
        )?;
        check(
            "perception.conditions.noise_sigma",
            c.noise_sigma as f64,
            (0.0..=0.5).contains(&c.noise_sigma),
            "0..=0.5",
        )?;
        let t = &p.tracker;
        check("perception.tracker.q", t.q, t.q > 0.0, "> 0")?;
        check(
            "perception.tracker.gate_chi2",
            t.gate_chi2,
            t.gate_chi2 > 0.0,
            "> 0",
        )?;
        check(
            "perception.tracker.max_coast_s",
            t.max_coast_s,
            t.max_coast_s > 0.0,
            "> 0",
        )?;
        check(
            "perception.tracker.confirm_n",
            t.confirm_n as f64,
            (1..=32).contains(&t.confirm_n),
            "1..=32 ticks",
        )?;
        check(
            "perception.tracker.confirm_m",
            t.confirm_m as f64,
            t.confirm_m >= 1 && t.confirm_m <= t.confirm_n,
            "1..=confirm_n (M of N)",
        )?;
        check(
            "perception.tracker.friend_fraction",
            t.friend_fraction,
            t.friend_fraction > 0.0 && t.friend_fraction <= 1.0,
            "0 < fraction <= 1",
        )?;
        check(
            "perception.tracker.extent",
            t.extent,
            t.extent >= 0.0,
            ">= 0",
        )?;
        let sw = &self.swarm;
        check(
            "swarm.neighbour_memory_s",
            sw.neighbour_memory_s,
            sw.neighbour_memory_s >= 0.0,
            ">= 0 s",
        )?;
        check(
            "swarm.neighbour_sigma_per_s",
            sw.neighbour_sigma_per_s,
            sw.neighbour_sigma_per_s >= 0.0,
            ">= 0",
        )?;
        let ri = &t.reid;
        check(
            "perception.tracker.reid.memory_s",
            ri.memory_s,
            ri.memory_s >= 0.0,
            ">= 0 s",
        )?;
        check(
            "perception.tracker.reid.max_speed",
            ri.max_speed,
            ri.max_speed >= 0.0,
            ">= 0",
        )?;
        check(
            "perception.tracker.reid.gate",
            ri.gate,
            ri.gate >= 0.0,
            ">= 0",
        )?;
        check(
            "perception.ground_truth_sigma",
            p.ground_truth_sigma,
            p.ground_truth_sigma >= 0.0,
            ">= 0",
        )?;
        let d = &p.detection;
        check(
            "perception.detection.friend_gate_chi2",
            d.friend_gate_chi2,
            d.friend_gate_chi2 > 0.0,
            "> 0",
        )?;
        check(
            "perception.detection.friend_sigma",
            d.friend_sigma,
            d.friend_sigma >= 0.0,
            ">= 0",
        )?;
        check(
            "perception.detection.friend_sigma_per_s",
            d.friend_sigma_per_s,
            d.friend_sigma_per_s >= 0.0,
            ">= 0",
        )?;
        let g = &d.degrade;
        check(
            "perception.detection.degrade.miss_rate",
            g.miss_rate,
            (0.0..=1.0).contains(&g.miss_rate),
            "0..=1",
        )?;
        check(
            "perception.detection.degrade.false_alarms_per_frame",
            g.false_alarms_per_frame,
            g.false_alarms_per_frame >= 0.0 && g.false_alarms_per_frame <= 100.0,
            "0..=100",
        )?;
        check("reward.y_max", r.y_max, r.y_max > 0.0, "> 0")?;
        check("reward.x_max", r.x_max, r.x_max > 0.0, "> 0")?;
        Ok(())
    }

    /// The config with every length and speed multiplied by `units.length_scale` (what the world runs with).
    pub fn scaled(&self) -> SimConfig {
        let s = self.units.length_scale;
        let mut c = self.clone();
        let a = &mut c.autopilot;
        for v in [
            &mut a.v_min,
            &mut a.v_max,
            &mut a.v_eps,
            &mut a.climb_max,
            &mut a.sink_max,
            &mut a.g,
        ] {
            *v *= s;
        }
        let w = &mut c.swarm;
        for v in [
            &mut w.r_neighbour,
            &mut w.d0,
            &mut w.r_c,
            &mut w.noise,
            &mut w.separation_radius,
            &mut w.neighbour_sigma_per_s,
        ] {
            *v *= s;
        }
        w.lambda /= s;
        w.f_nav = w.f_nav.map(|v| v * s);
        w.goal = w.goal.map(|v| v * s);
        let d = &mut c.disturbance;
        for v in [
            &mut d.r_p,
            &mut d.speed,
            &mut d.noise,
            &mut d.fw_v_min,
            &mut d.fw_v_max,
            &mut d.r_hit,
        ] {
            *v *= s;
        }
        let f = &mut c.fission;
        for v in [
            &mut f.group_radius,
            &mut f.r_trap,
            &mut f.detect_margin,
            &mut f.disengage_margin,
            &mut f.d_join,
        ] {
            *v *= s;
        }
        let wo = &mut c.world;
        for v in [
            &mut wo.spread,
            &mut wo.altitude,
            &mut wo.altitude_jitter,
            &mut wo.uav_radius,
        ] {
            *v *= s;
        }
        let m = &mut c.metrics;
        for v in [
            &mut m.r_safe,
            &mut m.r_cluster,
            &mut m.r_coll,
            &mut m.track_match_m,
        ] {
            *v *= s;
        }
        c.channel.paper.d_floor *= s;
        c.channel.paper.jam_range *= s;
        c.reward.y_max *= s;
        c.reward.x_max *= s;
        let b = &mut c.perception.bodies;
        for v in [&mut b.uav_span, &mut b.disturbance_span] {
            *v *= s;
        }
        let d = &mut c.perception.detection;
        d.friend_sigma *= s;
        d.friend_sigma_per_s *= s;
        let r = &mut c.perception.tracker.reid;
        r.max_speed *= s;
        r.gate *= s;
        c.perception.tracker.extent *= s;
        c.perception.ground_truth_sigma *= s;
        c
    }

    /// Number of autopilot steps per swarm step.
    pub fn substeps(&self) -> usize {
        (self.time.dt_swarm / self.time.dt_autopilot).round() as usize
    }
}
