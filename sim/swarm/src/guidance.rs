//! Sub-swarm guidance during a confrontation: [`SubswarmGuidance`] is the navigation the world computes itself
//! ([`LureHeuristic`], §6.4, the default). A learned policy acts on top of it (`crate::policy_hook`).

use crate::config::{ConfrontMode, FissionConfig, LureDirection};
use crate::controller::{V3, add, norm, scale, sub, unit};

/// What a sub-swarm's guidance sees (all positions scene ENU).
#[derive(Debug, Clone)]
pub struct GuidanceView {
    pub group: usize,
    pub c_sub: V3,
    pub v_sub: V3,
    pub c_parent: V3,
    pub v_parent: V3,
    /// The parent's velocity at fission (reference heading of a lateral lure).
    pub heading_ref: V3,
    /// The positions of the disturbances assigned to this sub-swarm.
    pub disturbances: Vec<V3>,
    pub t_since_fission: f64,
    /// Magnitude of the configured navigation force.
    pub nav_magnitude: f64,
    pub r_p: f64,
}

/// Navigation for a sub-swarm in its confront phase (before disengaging).
pub trait SubswarmGuidance: Send + Sync {
    fn name(&self) -> &str;
    /// The sub-swarm's navigation force `u_nav`.
    fn confront_nav(&self, view: &GuidanceView) -> V3;
    /// Whether members add the trap ring spring (handled by the world, per UAV).
    fn traps(&self) -> bool {
        false
    }
}

/// The heuristic lure/trap policy of §6.4.
pub struct LureHeuristic {
    pub cfg: FissionConfig,
}

impl LureHeuristic {
    /// The point the sub-swarm flies to: beyond the disturbances, away from the parent (or its path).
    pub fn lure_point(&self, v: &GuidanceView) -> V3 {
        let o = centroid(&v.disturbances).unwrap_or(v.c_sub);
        let away = sub(o, v.c_parent);
        let dir = match self.cfg.lure_direction {
            LureDirection::Away => unit(away),
            LureDirection::Lateral => {
                // Across the parent's heading (on the side the threat or, head-on, the sub-swarm is), tilted
                // back by `lure_rearward`, so the threats end up behind the parent: a stern chase it wins.
                let h = unit([v.heading_ref[0], v.heading_ref[1], 0.0]);
                let left = [-h[1], h[0], 0.0];
                let along = away[0] * h[0] + away[1] * h[1];
                let across = sub(away, scale(h, along));
                let side = if norm(across) > 0.5 {
                    unit(across)
                } else {
                    let s = sub(v.c_sub, v.c_parent);
                    if s[0] * left[0] + s[1] * left[1] >= 0.0 {
                        left
                    } else {
                        scale(left, -1.0)
                    }
                };
                unit(sub(side, scale(h, self.cfg.lure_rearward)))
            }
        };
        match self.cfg.lure_direction {
            // The design note's rule: a point beyond the threats, away from the parent.
            LureDirection::Away => add(o, scale(dir, self.cfg.lure_distance * v.r_p)),
            // Run across (from where the sub-swarm is): it never flies through its threats, which follow it.
            LureDirection::Lateral => add(v.c_sub, scale(dir, self.cfg.lure_distance * v.r_p)),
        }
    }
}

pub fn centroid(ps: &[V3]) -> Option<V3> {
    if ps.is_empty() {
        return None;
    }
    let s = ps.iter().fold([0.0; 3], |a, p| add(a, *p));
    Some(scale(s, 1.0 / ps.len() as f64))
}

impl SubswarmGuidance for LureHeuristic {
    fn name(&self) -> &str {
        match self.cfg.mode {
            ConfrontMode::Lure => "lure_heuristic",
            ConfrontMode::Trap => "trap_heuristic",
        }
    }

    fn confront_nav(&self, v: &GuidanceView) -> V3 {
        match self.cfg.mode {
            ConfrontMode::Lure => {
                let goal = self.lure_point(v);
                scale(unit(sub(goal, v.c_sub)), v.nav_magnitude)
            }
            ConfrontMode::Trap => {
                let o = centroid(&v.disturbances).unwrap_or(v.c_sub);
                scale(unit(sub(o, v.c_sub)), v.nav_magnitude * 0.5)
            }
        }
    }

    fn traps(&self) -> bool {
        self.cfg.mode == ConfrontMode::Trap
    }
}
