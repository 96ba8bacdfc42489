//! Fission–fusion confrontation (swarm-model §6).

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ConfrontMode {
    Lure,
    Trap,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum LureDirection {
    /// Straight away from the parent centroid (`p_o + 0.8 R_p unit(p_o − c_parent)`).
    Away,
    /// Away from the parent's path: the component of `p_o − c_parent` across the parent's heading.
    Lateral,
}

/// What the parent does while a sub-swarm returns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ParentFuse {
    /// Keep flying `f_nav` (scaled by `parent_nav_scale_fuse`).
    Continue,
    /// Turn to meet the returning sub-swarm (navigation toward its centroid, scaled by `parent_nav_scale_fuse`).
    Meet,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct FissionConfig {
    /// Fission–fusion on (off: the swarm only flocks).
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
    /// Upper bound of the sub-swarm size when a policy chooses it.
    pub n_max: usize,
    /// How a sub-swarm confronts: `lure` (draws the disturbances away) or `trap` (encircles them at `r_trap`).
    pub mode: ConfrontMode,
    /// `away` (straight away from the parent centroid) or `lateral` (across the parent's path).
    pub lure_direction: LureDirection,
    /// Lure target distance beyond the disturbance, as a fraction of R_p.
    pub lure_distance: f64,
    /// With `lure_direction = "lateral"`: how far the lure direction tilts back against the parent's heading
    /// (0 = straight across, 1 = 45° back, −1 = 45° forward).
    pub lure_rearward: f64,
    /// Radius of the trap ring (`mode = "trap"`).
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
