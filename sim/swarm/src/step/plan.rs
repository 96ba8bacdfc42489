//! Plan: the swarm-level decision on the sensed threat picture. Fission–fusion first ([`super::regroup`]), then
//! each group's navigation (the parent's base or goal navigation, scaled while sub-swarms are out; a confronting
//! sub-swarm's guidance; a fusing sub-swarm's return), plus the learned policy's actions. Also builds what the
//! per-UAV stages query: members and neighbour grids per group, and the grid of known threats.

use crate::config::{NavKind, ParentFuse};
use crate::controller::{V3, add, norm, scale, sub, unit};
use crate::fission::Phase;
use crate::grid::Grid;
use crate::step::sense::Sensed;
use crate::world::{GroupStats, World};

/// What the per-UAV stages need from the plan.
pub struct Plan {
    /// Per group (0 = parent): centroid, mean velocity, size after this step's fission–fusion.
    pub stats: Vec<GroupStats>,
    /// Per group: the UAV ids, ascending.
    pub members: Vec<Vec<usize>>,
    /// Per group: its members' positions, for neighbour queries (point `i` is `members[g][i]`).
    pub grids: Vec<Grid>,
    /// Per group: the navigation force `u_nav`.
    pub nav: Vec<V3>,
    /// Per group: whether its members add the trap ring spring around their own threats.
    pub trap: Vec<bool>,
    /// Per threat: its position as known.
    pub threat_pos: Vec<V3>,
    /// Per threat: the group whose members ignore it in `u_e` (confronting it; fusing too unless
    /// `fission.avoid_own_threats_when_fusing`).
    pub threat_group: Vec<Option<usize>>,
    /// The live threats (dropped tracks are left out): point `i` is threat `threat_ids[i]`.
    pub threat_grid: Grid,
    pub threat_ids: Vec<usize>,
}

pub fn plan(w: &mut World, sensed: &Sensed) -> Plan {
    let mut stats = w.group_stats();
    if w.cfg.fission.enabled && !w.threats.is_empty() {
        super::regroup::regroup(w, &stats);
        stats = w.group_stats();
    }
    let n_groups = stats.len();
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); n_groups];
    for u in &w.uavs {
        members[u.group].push(u.id);
    }
    let cell = (2.0 * w.cfg.swarm.d0).max(1e-3);
    let grids: Vec<Grid> = members
        .iter()
        .map(|m| Grid::new(m.iter().map(|&i| sensed.positions[i]).collect(), cell))
        .collect();
    let avoid = w.cfg.fission.avoid_own_threats_when_fusing;
    let confronting_groups: Vec<usize> = w
        .active_subswarms()
        .filter(|s| s.phase == Phase::Confront || !avoid)
        .map(|s| s.id)
        .collect();
    let threat_group: Vec<Option<usize>> = w
        .threats
        .iter()
        .map(|t| t.group.filter(|g| confronting_groups.contains(g)))
        .collect();
    let threat_pos: Vec<V3> = w.threats.iter().map(|t| t.position).collect();
    let threat_ids: Vec<usize> = (0..w.threats.len())
        .filter(|&o| w.threats[o].alive)
        .collect();
    let threat_grid = Grid::new(
        threat_ids.iter().map(|&o| threat_pos[o]).collect(),
        w.cfg.swarm.r_c.max(1e-3),
    );
    let (nav, trap) = navigation(w, &stats);
    Plan {
        stats,
        members,
        grids,
        nav,
        trap,
        threat_pos,
        threat_group,
        threat_grid,
        threat_ids,
    }
}

/// Each group's navigation force and trap flag (policy actions added and consumed).
pub fn navigation(w: &mut World, stats: &[GroupStats]) -> (Vec<V3>, Vec<bool>) {
    let n_groups = stats.len();
    let sc = &w.cfg.swarm;
    let fc = &w.cfg.fission;
    let fusing = w.active_subswarms().any(|s| s.phase == Phase::Fuse);
    let confronting = w.active_subswarms().any(|s| s.phase == Phase::Confront);
    let base = match sc.nav {
        NavKind::Constant => sc.f_nav,
        NavKind::Normalised => unit(sc.f_nav),
        NavKind::Goal => {
            // Horizontal: toward the goal's (x, y) at the current altitude.
            let to = sub(sc.goal, stats[0].centroid);
            scale(unit([to[0], to[1], 0.0]), norm(sc.f_nav))
        }
    };
    // Waiting for a returning sub-swarm stops when its former threats come within R_c: then the parent flies
    // on (`fission.parent_flies_on_when_threatened`), out-running them (v_o < v_max) while the sub catches up.
    let threatened = fc.parent_flies_on_when_threatened
        && w.active_subswarms()
            .filter(|s| s.phase == Phase::Fuse)
            .any(|s| {
                s.disturbances.iter().any(|&o| {
                    w.threats[o]
                        .estimate(
                            w.t,
                            w.cfg.perception.tracker.reid.memory_s,
                            Some(stats[s.id].centroid),
                        )
                        .is_some_and(|p| norm(sub(p, stats[0].centroid)) < sc.r_c)
                })
            });
    let parent_scale = if fusing && threatened {
        1.0
    } else if fusing {
        fc.parent_nav_scale_fuse
    } else if confronting {
        fc.parent_nav_scale_split
    } else {
        1.0
    };
    let mut nav: Vec<V3> = vec![[0.0; 3]; n_groups];
    nav[0] = scale(base, parent_scale);
    if fusing && fc.parent_fuse == ParentFuse::Meet {
        // Meet the nearest returning sub-swarm.
        let c0 = stats[0].centroid;
        let target = w
            .active_subswarms()
            .filter(|s| s.phase == Phase::Fuse)
            .map(|s| stats[s.id].centroid)
            .min_by(|a, b| norm(sub(*a, c0)).total_cmp(&norm(sub(*b, c0))));
        if let Some(t) = target {
            nav[0] = scale(unit(sub(t, c0)), norm(sc.f_nav) * fc.parent_nav_scale_fuse);
        }
    }
    let mut trap: Vec<bool> = vec![false; n_groups];
    for s in w.active_subswarms() {
        nav[s.id] = match s.phase {
            Phase::Confront => {
                trap[s.id] = w.guidance.traps();
                w.guidance.confront_nav(&w.guidance_view(s, stats))
            }
            _ => add(
                scale(
                    unit(sub(stats[0].centroid, stats[s.id].centroid)),
                    norm(sc.f_nav),
                ),
                stats[0].velocity,
            ),
        };
    }
    for (g, a) in w.policy_actions.drain(..) {
        if g < n_groups {
            nav[g] = add(nav[g], a);
        }
    }
    (nav, trap)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::step::sense::sense;
    use crate::step::tests::world;

    #[test]
    fn groups_grids_and_threats_are_consistent() {
        let mut w = world(9, 2);
        w.threats[1].alive = false;
        let s = sense(&mut w);
        let p = plan(&mut w, &s);
        assert_eq!(p.members.iter().map(Vec::len).sum::<usize>(), 9);
        for (g, m) in p.members.iter().enumerate() {
            assert!(m.windows(2).all(|x| x[0] < x[1]));
            assert_eq!(p.grids[g].len(), m.len());
        }
        assert_eq!(p.threat_pos[0], w.threats[0].position);
        assert_eq!(
            p.threat_ids,
            vec![0],
            "a dropped track is out of every query"
        );
        assert_eq!(
            p.nav[0], w.cfg.swarm.f_nav,
            "no sub-swarm: the parent flies f_nav"
        );
    }

    #[test]
    fn policy_actions_add_to_navigation_once() {
        let mut w = world(4, 0);
        w.policy_actions.push((0, [1.0, 0.0, 0.0]));
        let stats = w.group_stats();
        let (nav, _) = navigation(&mut w, &stats);
        assert_eq!(nav[0][0], w.cfg.swarm.f_nav[0] + 1.0);
        assert!(w.policy_actions.is_empty());
    }
}
