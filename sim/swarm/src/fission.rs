//! The fission–fusion algorithm (§6, the paper's Algorithm 1): detect threats near the parent swarm, group them,
//! split off the closest UAVs as a sub-swarm per group, confront (lure/trap), disengage, and fuse back.

use serde::Serialize;

use crate::config::FissionConfig;
use crate::controller::{V3, norm, sub};
use crate::grid::dist2;
use crate::guidance::centroid;
use crate::world::{GroupStats, World};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    Confront,
    Fuse,
    Done,
}

#[derive(Debug, Clone)]
pub struct Subswarm {
    /// 1-based group id (0 is the parent swarm).
    pub id: usize,
    pub members: Vec<usize>,
    pub disturbances: Vec<usize>,
    pub phase: Phase,
    pub t_fission: f64,
    pub t_disengage: Option<f64>,
    pub t_fusion: Option<f64>,
    /// Path length of the sub-swarm centroid since fission (the PPO cost term).
    pub centroid_path: f64,
    pub last_centroid: Option<V3>,
    /// The parent's mean velocity at fission: the reference heading of a lateral lure (kept fixed so the lure
    /// does not chase the parent's own evasive turns).
    pub parent_velocity_at_fission: V3,
}

#[derive(Debug, Clone, Serialize)]
pub struct Event {
    pub t: f64,
    pub kind: &'static str,
    pub group: usize,
    pub members: Vec<usize>,
    pub disturbances: Vec<usize>,
}

/// Single-linkage grouping of points within `radius`; groups are returned as index lists, each sorted.
pub fn single_linkage(points: &[V3], radius: f64) -> Vec<Vec<usize>> {
    crate::grid::connected_components(points, radius)
}

/// The `n` candidates closest to `point` (ties by index).
pub fn closest(candidates: &[(usize, V3)], point: V3, n: usize) -> Vec<usize> {
    let mut v: Vec<(f64, usize)> = candidates
        .iter()
        .map(|(i, p)| (norm(sub(*p, point)), *i))
        .collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    v.into_iter().take(n).map(|e| e.1).collect()
}

/// Whether a confronting sub-swarm may disengage: every disturbance is at least `R_c + margin` from the parent
/// centroid with no parent UAV within `R_p`, or the confrontation has lasted `t_confront_max`.
pub fn may_disengage(
    cfg: &FissionConfig,
    r_c: f64,
    elapsed: f64,
    dist_to_parent: &[f64],
    parent_uav_within_rp: &[bool],
    sub_uav_within_rp: &[bool],
) -> bool {
    let far = dist_to_parent
        .iter()
        .all(|&d| d >= r_c + cfg.disengage_margin);
    let parent_clear = parent_uav_within_rp.iter().all(|&b| !b);
    let sub_clear = !cfg.disengage_requires_sub_clear || sub_uav_within_rp.iter().all(|&b| !b);
    elapsed >= cfg.t_confront_max || (far && parent_clear && sub_clear)
}

impl World {
    /// Algorithm 1: phase changes of existing sub-swarms, then detection and fission of new threat groups.
    pub(crate) fn update_fission(&mut self, stats: &[GroupStats]) {
        let fc = self.cfg.fission.clone();
        let r_c = self.cfg.swarm.r_c;
        let r_p = self.cfg.disturbance.r_p;
        let c_parent = stats[0].centroid;
        let parent_pos: Vec<V3> = self
            .uavs
            .iter()
            .filter(|u| u.group == 0)
            .map(|u| u.s.position())
            .collect();
        // Phase changes.
        for k in 0..self.subswarms.len() {
            let s = &self.subswarms[k];
            match s.phase {
                Phase::Confront => {
                    let d: Vec<f64> = s
                        .disturbances
                        .iter()
                        .map(|&o| norm(sub(self.disturbances[o].position(), c_parent)))
                        .collect();
                    // For each of the group's threats: is any of `uavs` within R_p of it?
                    let within_rp = |uavs: &[V3]| -> Vec<bool> {
                        s.disturbances
                            .iter()
                            .map(|&o| {
                                let p = self.disturbances[o].position();
                                uavs.iter().any(|q| dist2(q, &p) < r_p * r_p)
                            })
                            .collect()
                    };
                    let sub_pos: Vec<V3> = s
                        .members
                        .iter()
                        .map(|&m| self.uavs[m].s.position())
                        .collect();
                    let near = within_rp(&parent_pos);
                    let sub_near = within_rp(&sub_pos);
                    if may_disengage(&fc, r_c, self.t - s.t_fission, &d, &near, &sub_near) {
                        let s = &mut self.subswarms[k];
                        s.phase = Phase::Fuse;
                        s.t_disengage = Some(self.t);
                        self.events.push(Event {
                            t: self.t,
                            kind: "disengage",
                            group: s.id,
                            members: s.members.clone(),
                            disturbances: s.disturbances.clone(),
                        });
                    }
                }
                Phase::Fuse => {
                    let c_sub = stats[s.id].centroid;
                    if norm(sub(c_sub, c_parent)) < fc.d_join {
                        let s = &mut self.subswarms[k];
                        s.phase = Phase::Done;
                        s.t_fusion = Some(self.t);
                        for &m in &s.members {
                            self.uavs[m].group = 0;
                        }
                        for &o in &s.disturbances {
                            self.disturbances[o].group = None;
                            self.disturbances[o].armed = false;
                        }
                        self.events.push(Event {
                            t: self.t,
                            kind: "fusion",
                            group: s.id,
                            members: s.members.clone(),
                            disturbances: s.disturbances.clone(),
                        });
                    }
                }
                Phase::Done => {}
            }
        }
        // Re-arm disturbances that have left the confrontation range.
        for d in self.disturbances.iter_mut() {
            if !d.armed
                && d.group.is_none()
                && norm(sub(d.position(), c_parent)) >= r_c + fc.disengage_margin
            {
                d.armed = true;
            }
        }
        // Detection: an armed, unassigned disturbance inside R_c of the parent centroid.
        let free: Vec<usize> = self
            .disturbances
            .iter()
            .filter(|d| d.group.is_none() && d.armed)
            .map(|d| d.id)
            .collect();
        let detected =
            |o: usize, w: &World| norm(sub(w.disturbances[o].position(), c_parent)) < r_c;
        if !free.iter().any(|&o| detected(o, self)) {
            return;
        }
        // A detection close to a group already being confronted joins that group.
        let mut joined = Vec::new();
        let newly: Vec<usize> = free
            .iter()
            .copied()
            .filter(|&o| detected(o, self))
            .collect();
        for o in newly {
            let p = self.disturbances[o].position();
            let near = self.subswarms.iter().position(|s| {
                s.phase == Phase::Confront
                    && s.disturbances.iter().any(|&q| {
                        dist2(&self.disturbances[q].position(), &p)
                            <= fc.group_radius * fc.group_radius
                    })
            });
            if let Some(k) = near {
                self.subswarms[k].disturbances.push(o);
                self.disturbances[o].group = Some(self.subswarms[k].id);
                self.disturbances[o].ever_assigned = true;
                joined.push(o);
            }
        }
        let free: Vec<usize> = free.into_iter().filter(|o| !joined.contains(o)).collect();
        // Threat groups: single linkage over all free disturbances (so threats approaching together form one
        // group), keeping the groups that contain a detected one; nearest group first.
        let pts: Vec<V3> = free
            .iter()
            .map(|&o| self.disturbances[o].position())
            .collect();
        let mut groups: Vec<Vec<usize>> = single_linkage(&pts, fc.group_radius)
            .into_iter()
            .map(|g| g.into_iter().map(|i| free[i]).collect::<Vec<usize>>())
            .filter(|g| g.iter().any(|&o| detected(o, self)))
            .collect();
        let gc = |g: &Vec<usize>, w: &World| {
            centroid(
                &g.iter()
                    .map(|&o| w.disturbances[o].position())
                    .collect::<Vec<_>>(),
            )
            .unwrap_or(c_parent)
        };
        groups.sort_by(|a, b| {
            norm(sub(gc(a, self), c_parent))
                .total_cmp(&norm(sub(gc(b, self), c_parent)))
                .then(a.cmp(b))
        });
        for g in groups {
            let cands: Vec<(usize, V3)> = self
                .uavs
                .iter()
                .filter(|u| u.group == 0)
                .map(|u| (u.id, u.s.position()))
                .collect();
            // Keep the parent at least as large as the sub-swarm.
            let n = fc
                .n_sub
                .min(cands.len().saturating_sub(fc.n_sub.max(fc.n_min)));
            if n < fc.n_min {
                continue;
            }
            let members = closest(&cands, gc(&g, self), n);
            let id = self.subswarms.len() + 1;
            for &m in &members {
                self.uavs[m].group = id;
            }
            for &o in &g {
                self.disturbances[o].group = Some(id);
                self.disturbances[o].ever_assigned = true;
            }
            self.events.push(Event {
                t: self.t,
                kind: "fission",
                group: id,
                members: members.clone(),
                disturbances: g.clone(),
            });
            self.subswarms.push(Subswarm {
                id,
                members,
                disturbances: g,
                phase: Phase::Confront,
                t_fission: self.t,
                t_disengage: None,
                t_fusion: None,
                centroid_path: 0.0,
                last_centroid: None,
                parent_velocity_at_fission: stats[0].velocity,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grouping_and_selection() {
        let pts = [
            [0.0, 0.0, 0.0],
            [4.0, 0.0, 0.0],
            [20.0, 0.0, 0.0],
            [8.5, 0.0, 0.0],
        ];
        assert_eq!(single_linkage(&pts, 5.0), vec![vec![0, 1, 3], vec![2]]);
        let cands = [
            (7, [1.0, 0.0, 0.0]),
            (3, [1.0, 0.0, 0.0]),
            (5, [0.5, 0.0, 0.0]),
            (9, [9.0, 0.0, 0.0]),
        ];
        assert_eq!(closest(&cands, [0.0; 3], 3), vec![5, 3, 7]);
    }

    #[test]
    fn disengage_rule() {
        let c = FissionConfig::default();
        let f = [false, false];
        assert!(!may_disengage(&c, 10.0, 5.0, &[16.0, 14.0], &f, &f));
        assert!(may_disengage(
            &c,
            10.0,
            5.0,
            &[16.0, 15.0],
            &f,
            &[true, true]
        ));
        assert!(!may_disengage(
            &c,
            10.0,
            5.0,
            &[16.0, 15.0],
            &[false, true],
            &f
        ));
        assert!(may_disengage(&c, 10.0, 60.0, &[1.0], &[true], &[true]));
        let strict = FissionConfig {
            disengage_requires_sub_clear: true,
            ..c
        };
        assert!(!may_disengage(
            &strict,
            10.0,
            5.0,
            &[16.0, 15.0],
            &f,
            &[false, true]
        ));
        assert!(may_disengage(&strict, 10.0, 5.0, &[16.0, 15.0], &f, &f));
    }
}
