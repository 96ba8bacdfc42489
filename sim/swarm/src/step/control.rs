//! Control: per UAV, the swarm controller's desired velocity (`crate::controller`) from what it heard this step,
//! the threats it knows within R_c (its own sub-swarm's confronted threats excluded), its group's navigation, and
//! the trap ring spring around its own threats when its guidance traps.

use rayon::prelude::*;

use crate::config::SimConfig;
use crate::controller::{Inputs, V3, add, desired_velocity, norm, scale, sub, unit};
use crate::links::UavLinks;
use crate::step::plan::Plan;
use crate::step::sense::Sensed;
use crate::world::Uav;

/// One UAV's controller output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Control {
    /// Desired velocity (the autopilot's reference).
    pub velocity: V3,
    /// The control input `u` (its ‖u‖² Δt is the control energy).
    pub u: V3,
}

/// Per UAV (by id), its controller output (draws the controller noise from each UAV's stream); `residuals`
/// (UAV id, velocity) are added to those UAVs' desired velocities (an outside policy's per-UAV action).
pub fn control(
    cfg: &SimConfig,
    t: f64,
    uavs: &mut [Uav],
    sensed: &Sensed,
    plan: &Plan,
    links: &[UavLinks],
    residuals: &[(usize, V3)],
) -> Vec<Control> {
    let sc = &cfg.swarm;
    uavs.par_iter_mut()
        .map_with(
            (Vec::new(), Vec::new(), Vec::new()),
            |(neighbours, near, invaders), u| {
                let (p, v, g) = (sensed.positions[u.id], sensed.velocities[u.id], u.group);
                neighbours.clear();
                neighbours.extend(
                    links[u.id]
                        .heard
                        .iter()
                        .map(|&j| (sensed.positions[j as usize], sensed.velocities[j as usize])),
                );
                // A neighbour known only from old news: where it should be, brought nearer by twice its
                // uncertainty (at most halfway), so the UAV keeps apart from wherever it may be.
                neighbours.extend(links[u.id].stale.iter().map(|&(q, vq, sigma)| {
                    let r = norm(sub(q, p)).max(1e-9);
                    let shrink = (r - 2.0 * sigma).max(0.5 * r) / r;
                    (add(p, scale(sub(q, p), shrink)), vq)
                }));
                plan.threat_grid.within(&p, sc.r_c, None, near);
                for k in near.iter_mut() {
                    *k = plan.threat_ids[*k];
                }
                near.sort_unstable();
                invaders.clear();
                invaders.extend(
                    near.iter()
                        .filter(|&&o| {
                            !(g > 0 && plan.threat_group[o] == Some(g))
                                && norm(sub(plan.threat_pos[o], p)) < sc.r_c
                        })
                        .map(|&o| plan.threat_pos[o]),
                );
                let extra = if plan.trap[g] {
                    trap_spring(cfg, p, g, plan)
                } else {
                    [0.0; 3]
                };
                let x = Inputs {
                    p,
                    v,
                    centroid: plan.stats[g].centroid,
                    neighbours,
                    invaders,
                    nav: plan.nav[g],
                    extra,
                    t,
                };
                let (mut velocity, u_ctl) =
                    desired_velocity(sc, cfg.autopilot.v_max, &x, &mut u.rng);
                for (_, r) in residuals.iter().filter(|(i, _)| *i == u.id) {
                    velocity = add(velocity, *r);
                }
                Control { velocity, u: u_ctl }
            },
        )
        .collect()
}

/// The trap ring spring (§6.4) on a UAV of group `g` at `p`: toward radius `r_trap` around each live threat its
/// group confronts, plus a tangential push that keeps the ring turning.
pub fn trap_spring(cfg: &SimConfig, p: V3, g: usize, plan: &Plan) -> V3 {
    let k_e = cfg.swarm.k_e;
    let mut extra = [0.0; 3];
    for &o in &plan.threat_ids {
        if plan.threat_group[o] == Some(g) {
            let d = sub(plan.threat_pos[o], p);
            let r = norm(d).max(1e-9);
            let radial = scale(d, k_e * (r - cfg.fission.r_trap) / r);
            let tangent = scale(unit([-d[1], d[0], 0.0]), k_e);
            extra = add(extra, add(radial, tangent));
        }
    }
    extra
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::step::communicate::communicate;
    use crate::step::plan::plan;
    use crate::step::sense::sense;
    use crate::step::tests::world;

    #[test]
    fn a_known_threat_pushes_a_uav_away_and_an_unheard_one_does_not() {
        let mut w = world(1, 1);
        w.cfg.swarm.f_nav = [0.0; 3];
        w.cfg.swarm.noise = 0.0;
        let p0 = w.uavs[0].s.position();
        w.disturbances[0].state.x = p0[0] + 0.5 * w.cfg.swarm.r_c;
        w.disturbances[0].state.y = p0[1];
        w.disturbances[0].state.h = p0[2];
        let s = sense(&mut w);
        let pl = plan(&mut w, &s);
        let l = communicate(&w.cfg, w.obstacles.as_ref(), &mut w.uavs, &s, &pl);
        let c = control(&w.cfg, 0.0, &mut w.uavs, &s, &pl, &l, &[]);
        assert!(c[0].velocity[0] < 0.0, "flees -x: {:?}", c[0].velocity);
        // The same threat missing from the picture (camera perception has not seen it): no reaction.
        w.threats[0].alive = false;
        let s = sense(&mut w);
        let pl = plan(&mut w, &s);
        let c = control(&w.cfg, 0.0, &mut w.uavs, &s, &pl, &l, &[]);
        assert!(c[0].velocity[0].abs() < 1e-9, "{:?}", c[0].velocity);
    }

    #[test]
    fn a_residual_adds_to_its_uav_only() {
        let mut w = world(2, 0);
        w.cfg.swarm.noise = 0.0;
        let s = sense(&mut w);
        let pl = plan(&mut w, &s);
        let l = communicate(&w.cfg, w.obstacles.as_ref(), &mut w.uavs, &s, &pl);
        let base = control(&w.cfg, 0.0, &mut w.uavs, &s, &pl, &l, &[]);
        let pushed = control(
            &w.cfg,
            0.0,
            &mut w.uavs,
            &s,
            &pl,
            &l,
            &[(1, [0.0, 0.3, 0.0])],
        );
        assert_eq!(pushed[0], base[0]);
        assert!((pushed[1].velocity[1] - base[1].velocity[1] - 0.3).abs() < 1e-12);
        assert_eq!(pushed[1].u, base[1].u);
    }

    #[test]
    fn trap_spring_pulls_to_the_ring() {
        let mut w = world(1, 1);
        let s = sense(&mut w);
        let mut pl = plan(&mut w, &s);
        pl.threat_group = vec![Some(1)];
        pl.threat_pos = vec![[0.0; 3]];
        let r = w.cfg.fission.r_trap;
        let outside = trap_spring(&w.cfg, [3.0 * r, 0.0, 0.0], 1, &pl);
        let inside = trap_spring(&w.cfg, [0.5 * r, 0.0, 0.0], 1, &pl);
        assert!(outside[0] < 0.0 && inside[0] > 0.0);
        assert_eq!(trap_spring(&w.cfg, [3.0 * r, 0.0, 0.0], 2, &pl), [0.0; 3]);
    }
}
