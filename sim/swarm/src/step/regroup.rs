//! Algorithm 1 (§6), the stateful part: each step, the sub-swarms' phase changes (confront → fuse → done) and
//! new fissions for threat groups that entered R_c of the parent. It reads and writes only the threat picture and
//! the groups; the rules themselves (grouping, member choice, disengagement) are `crate::fission`'s.

use crate::controller::{V3, norm, sub};
use crate::fission::{Event, Phase, Subswarm, agglomerate, closest, may_disengage, single_linkage};
use crate::grid::dist2;
use crate::guidance::centroid;
use crate::world::{GroupStats, World};

/// Algorithm 1 on the threat picture: phase changes of existing sub-swarms, then detection and fission of new threat
/// groups. Whatever the perception, it reads the picture alone (the outputs' labels on the disturbances are the
/// account stage's, [`super::account::label_disturbances`]).
pub fn regroup(w: &mut World, stats: &[GroupStats]) {
    w.regroup(stats);
}

impl World {
    fn regroup(&mut self, stats: &[GroupStats]) {
        let fc = self.cfg.fission.clone();
        let r_c = self.cfg.swarm.r_c;
        let r_p = self.cfg.disturbance.r_p;
        let memory_s = self.cfg.perception.tracker.reid.memory_s;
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
                    // The group's threats where the swarm believes they are: tracked, or lost and still
                    // remembered (with their lure, this sub-swarm); forgotten ones are no reason to stay.
                    let known: Vec<V3> = s
                        .disturbances
                        .iter()
                        .filter_map(|&o| {
                            self.threats[o].estimate(self.t, memory_s, Some(stats[s.id].centroid))
                        })
                        .collect();
                    let d: Vec<f64> = known.iter().map(|p| norm(sub(*p, c_parent))).collect();
                    // For each of the group's threats: is any of `uavs` within R_p of it?
                    let within_rp = |uavs: &[V3]| -> Vec<bool> {
                        known
                            .iter()
                            .map(|p| uavs.iter().any(|q| dist2(q, p) < r_p * r_p))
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
                            false_alarm: None,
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
                            self.threats[o].group = None;
                            self.threats[o].armed = false;
                        }
                        self.events.push(Event {
                            t: self.t,
                            kind: "fusion",
                            group: s.id,
                            members: s.members.clone(),
                            disturbances: s.disturbances.clone(),
                            false_alarm: None,
                        });
                    }
                }
                Phase::Done => {}
            }
        }
        // Re-arm threats that have left the confrontation range (tracked ones: a lost one is where nobody knows).
        let t = self.t;
        let events = &self.events;
        // How long ago threat `o`'s last group fused (its disarming).
        let since_fusion = |o: usize| {
            events
                .iter()
                .rev()
                .find(|e| e.kind == "fusion" && e.disturbances.contains(&o))
                .map_or(f64::INFINITY, |e| t - e.t)
        };
        for (o, d) in self.threats.iter_mut().enumerate() {
            // A lost threat keeps its state: where it is now is not known.
            if !d.armed
                && d.alive
                && d.group.is_none()
                && (norm(sub(d.position, c_parent)) >= r_c + fc.disengage_margin
                    || fc
                        .rearm_after_s
                        .is_some_and(|after| since_fusion(o) >= after))
            {
                d.armed = true;
            }
        }
        // Detection: an armed, unassigned, live threat inside R_c of the parent centroid.
        let free: Vec<usize> = (0..self.threats.len())
            .filter(|&o| {
                let d = &self.threats[o];
                d.group.is_none() && d.armed && d.alive
            })
            .collect();
        let r_detect = r_c + fc.detect_margin;
        let detected = |o: usize, w: &World| norm(sub(w.threats[o].position, c_parent)) < r_detect;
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
            let p = self.threats[o].position;
            let near = self.subswarms.iter().position(|s| {
                s.phase == Phase::Confront
                    && s.disturbances.iter().any(|&q| {
                        dist2(&self.threats[q].position, &p) <= fc.group_radius * fc.group_radius
                    })
            });
            if let Some(k) = near {
                self.join_subswarm(o, k);
                joined.push(o);
            }
        }
        let free: Vec<usize> = free.into_iter().filter(|o| !joined.contains(o)).collect();
        // Threat groups: single linkage over all free disturbances (so threats approaching together form one
        // group), keeping the groups that contain a detected one; nearest group first.
        let pts: Vec<V3> = free.iter().map(|&o| self.threats[o].position).collect();
        let mut groups: Vec<Vec<usize>> = single_linkage(&pts, fc.group_radius)
            .into_iter()
            .map(|g| g.into_iter().map(|i| free[i]).collect::<Vec<usize>>())
            .filter(|g| g.iter().any(|&o| detected(o, self)))
            .collect();
        if fc.subswarms > 0 {
            // A fixed number of sub-swarms: the threats split into the free slots, or join the nearest
            // confronting sub-swarm when none is free.
            let threats: Vec<usize> = groups.concat();
            let confronting: Vec<usize> = (0..self.subswarms.len())
                .filter(|&k| self.subswarms[k].phase == Phase::Confront)
                .collect();
            let slots = fc.subswarms.saturating_sub(confronting.len());
            if slots == 0 {
                for o in threats {
                    let p = self.threats[o].position;
                    let nearest = confronting.iter().copied().min_by(|&a, &b| {
                        let d = |k: usize| {
                            let s = &self.subswarms[k];
                            s.disturbances
                                .iter()
                                .map(|&q| dist2(&self.threats[q].position, &p))
                                .fold(f64::INFINITY, f64::min)
                        };
                        d(a).total_cmp(&d(b))
                    });
                    if let Some(k) = nearest {
                        self.join_subswarm(o, k);
                    }
                }
                return;
            }
            let pts: Vec<V3> = threats.iter().map(|&o| self.threats[o].position).collect();
            groups = agglomerate(&pts, slots)
                .into_iter()
                .map(|g| g.into_iter().map(|i| threats[i]).collect())
                .collect();
        }
        let gc = |g: &Vec<usize>, w: &World| {
            centroid(&g.iter().map(|&o| w.threats[o].position).collect::<Vec<_>>())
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
                self.threats[o].group = Some(id);
                self.threats[o].ever_assigned = true;
            }
            // For the decision metrics only: was a disturbance really there (within the detection range, give or
            // take the outputs' labelling gate R_c / 4 for the estimate's error)?
            let genuine = self
                .disturbances
                .iter()
                .any(|d| norm(sub(d.position(), c_parent)) < r_detect + r_c / 4.0);
            self.events.push(Event {
                t: self.t,
                kind: "fission",
                group: id,
                members: members.clone(),
                disturbances: g.clone(),
                false_alarm: Some(!genuine),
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

impl World {
    /// Disturbance `o` joins the threats of sub-swarm `k` (by index).
    fn join_subswarm(&mut self, o: usize, k: usize) {
        self.subswarms[k].disturbances.push(o);
        self.threats[o].group = Some(self.subswarms[k].id);
        self.threats[o].ever_assigned = true;
    }
}
