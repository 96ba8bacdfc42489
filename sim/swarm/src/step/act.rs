//! Act: every UAV's autopilot turns its desired velocity into a command and integrates `dt_swarm / dt_autopilot`
//! steps; then the disturbances home on the nearest UAV within R_p (else the parent centroid) and move.

use rayon::prelude::*;

use crate::autopilot::{Autopilot, command_from_velocity};
use crate::avoidance::Avoider;
use crate::flight;
use crate::grid::Grid;
use crate::links::UavLinks;
use crate::step::control::Control;
use crate::step::plan::Plan;
use crate::vehicle::Guidance;
use crate::world::World;

/// `links` (per UAV, what it heard this step) are read only by the avoidance (`[avoidance]`).
pub fn act(w: &mut World, plan: &Plan, controls: &[Control], links: &[UavLinks]) {
    let cfg = &w.cfg;
    let avoider = Avoider::new(cfg);
    if let Some(fleet) = w.fleet.as_mut() {
        fly_quadrotors(
            cfg,
            &w.autopilot,
            avoider.as_ref(),
            fleet,
            w.obstacles.as_ref(),
            &mut w.uavs,
            controls,
            links,
        );
    } else {
        fly_autopilots(
            cfg,
            &w.autopilot,
            avoider.as_ref(),
            &mut w.uavs,
            controls,
            links,
        );
    }
    let cfg = &w.cfg;
    // A coarse grid (cells of R_p / 2): a nearest-UAV query then visits at most 5 x 5 cells.
    let r_p = cfg.disturbance.r_p;
    let cell = (2.0 * cfg.swarm.d0).max(1e-3);
    let all = Grid::new(w.positions(), (r_p / 2.0).max(cell));
    let mut nn = Vec::new();
    for d in w.disturbances.iter_mut().filter(|d| d.active()) {
        all.knn(&d.position(), 1, r_p, None, &mut nn);
        let nearest = nn.first().map(|&(_, i)| *all.point(i));
        let target = w.dmodel.target(d, nearest, plan.stats[0].centroid);
        w.dmodel.step(d, target);
    }
}

/// The paper's autopilots fly one swarm step, each holding its controller's command; with avoidance on, every
/// UAV re-chooses it every `avoidance.every_s` against what it knows of the others at that moment.
fn fly_autopilots(
    cfg: &crate::config::SimConfig,
    ap: &Autopilot,
    avoider: Option<&Avoider>,
    uavs: &mut [crate::world::Uav],
    controls: &[Control],
    links: &[UavLinks],
) {
    let substeps = cfg.substeps();
    let nominal = |u: &crate::world::Uav| {
        command_from_velocity(
            &cfg.autopilot,
            &u.s,
            controls[u.id].velocity,
            cfg.time.dt_swarm,
        )
    };
    let Some(a) = avoider else {
        uavs.par_iter_mut().for_each(|u| {
            let cmd = nominal(u);
            u.path += ap.run(&mut u.s, &cmd, substeps);
        });
        return;
    };
    let commands: Vec<_> = uavs.iter().map(nominal).collect();
    let states = |uavs: &[crate::world::Uav]| -> Vec<_> {
        uavs.iter()
            .map(|u| (u.s.position(), u.s.velocity()))
            .collect()
    };
    let start = states(uavs);
    let mut done = 0;
    while done < substeps {
        let n = a.per.min(substeps - done);
        let t = done as f64 * cfg.time.dt_autopilot;
        let now = states(uavs);
        uavs.par_iter_mut().for_each_with(Vec::new(), |known, u| {
            a.gather(&links[u.id], &start, &now, t, &u.s, known);
            let cmd = a.choose(&u.s, &commands[u.id], known);
            u.path += ap.run(&mut u.s, &cmd, n);
        });
        done += n;
    }
}

/// The rigid-body quadrotors fly one swarm step. Each UAV's contact height is the ground under it; its desired
/// velocity reaches the cascade as `vehicle.guidance` says: through the autopilot's reference (a tracked point every
/// `dt_autopilot`), or as a velocity setpoint held over the step. The UAVs' kinematic state follows the bodies.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn fly_quadrotors(
    cfg: &crate::config::SimConfig,
    ap: &Autopilot,
    avoider: Option<&Avoider>,
    fleet: &mut quadrotor::Fleet,
    obstacles: &dyn site::Obstacles,
    uavs: &mut [crate::world::Uav],
    controls: &[Control],
    links: &[UavLinks],
) {
    for u in uavs.iter() {
        let p = fleet.p[u.id];
        fleet.ground[u.id] = obstacles.ground_z(p.x as f32, p.y as f32) as f64;
    }
    let dt = cfg.vehicle.dt_physics;
    match cfg.vehicle.guidance {
        Guidance::Velocity => {
            for u in uavs.iter() {
                let h = fleet.p[u.id].z;
                fleet.setpoints[u.id] = flight::setpoint(cfg, h, controls[u.id].velocity);
            }
            fleet.step(dt, (cfg.time.dt_swarm / dt).round() as usize);
        }
        Guidance::Autopilot => {
            let dt_ap = cfg.time.dt_autopilot;
            let mut refs: Vec<_> = uavs
                .iter()
                .map(|u| {
                    let s = flight::air_state(fleet, u.id);
                    let cmd = command_from_velocity(
                        &cfg.autopilot,
                        &s,
                        controls[u.id].velocity,
                        cfg.time.dt_swarm,
                    );
                    (u.id, s, cmd, cmd)
                })
                .collect();
            let per = (dt_ap / dt).round() as usize;
            let bodies = |fleet: &quadrotor::Fleet| -> Vec<_> {
                let at = |id| flight::air_state(fleet, id);
                uavs.iter()
                    .map(|u| (at(u.id).position(), at(u.id).velocity()))
                    .collect()
            };
            let start = avoider.map(|_| bodies(fleet));
            let mut known = Vec::new();
            for i in 0..cfg.substeps() {
                let now = match (avoider, &start) {
                    (Some(a), Some(_)) if i.is_multiple_of(a.per) => Some(bodies(fleet)),
                    _ => None,
                };
                for (id, s, nominal, cmd) in refs.iter_mut() {
                    if let (Some(a), Some(start), Some(now)) = (avoider, &start, &now) {
                        a.gather(&links[*id], start, now, i as f64 * dt_ap, s, &mut known);
                        *cmd = a.choose(s, nominal, &known);
                    }
                    let before = *s;
                    ap.step(s, cmd);
                    fleet.setpoints[*id] = flight::track(&before, s, dt_ap);
                }
                fleet.step(dt, per);
            }
        }
    }
    for u in uavs.iter_mut() {
        u.s = flight::air_state(fleet, u.id);
        u.path = fleet.path[u.id];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::{norm, sub};
    use crate::step::control::Control;
    use crate::step::plan::plan;
    use crate::step::sense::sense;
    use crate::step::tests::world;

    #[test]
    fn uavs_fly_their_commands_and_disturbances_home() {
        let mut w = world(4, 1);
        let s = sense(&mut w);
        let pl = plan(&mut w, &s);
        // Along the heading, toward the disturbance 8 ahead in +x.
        let go = Control {
            velocity: [1.0, 0.0, 0.0],
            u: [0.0; 3],
        };
        let gap = |w: &World| {
            w.positions()
                .iter()
                .map(|p| norm(sub(*p, w.disturbances[0].position())))
                .fold(f64::INFINITY, f64::min)
        };
        let before: Vec<_> = w.positions();
        let (g0, x0) = (gap(&w), w.disturbances[0].state.x);
        for _ in 0..3 {
            act(&mut w, &pl, &[go; 4], &[]);
        }
        for (a, b) in before.iter().zip(w.positions()) {
            assert!(b[0] > a[0] + 0.5, "{a:?} -> {b:?}");
            assert!((b[1] - a[1]).abs() < 0.2);
        }
        assert!(w.uavs.iter().all(|u| u.path > 0.5));
        let g1 = gap(&w);
        assert!(g1 < g0 - 1.0, "{g0} -> {g1}");
        assert!(
            w.disturbances[0].state.x < x0 - 0.5,
            "the disturbance homes on them"
        );
    }

    /// Two UAVs flying head-on at each other, each hearing the other: without avoidance they fly into contact
    /// between two swarm steps; with it they keep clear. (A 0.1 s swarm step here, so that the contact is seen.)
    #[test]
    fn avoidance_keeps_a_head_on_pair_apart() {
        let closest = |avoid: bool| {
            let mut w = world(2, 0);
            w.cfg.time.dt_swarm = 0.1;
            w.cfg.avoidance.enabled = avoid;
            let v = w.cfg.autopilot.v_max;
            for (u, (x, psi)) in w
                .uavs
                .iter_mut()
                .zip([(-1.0, 0.0), (1.0, std::f64::consts::PI)])
            {
                u.s.x = x;
                u.s.y = 0.0;
                u.s.h = 10.0;
                u.s.v = v;
                u.s.psi = psi;
            }
            let s = sense(&mut w);
            let pl = plan(&mut w, &s);
            let links: Vec<_> = (0..2u32)
                .map(|i| UavLinks {
                    heard: vec![1 - i],
                    ..UavLinks::default()
                })
                .collect();
            let head_on = [[v, 0.0, 0.0], [-v, 0.0, 0.0]].map(|velocity| Control {
                velocity,
                u: [0.0; 3],
            });
            let mut closest = f64::INFINITY;
            for _ in 0..25 {
                act(&mut w, &pl, &head_on, &links);
                let p = w.positions();
                closest = closest.min(norm(sub(p[0], p[1])));
            }
            closest
        };
        let r_coll = crate::config::MetricsConfig::default().r_coll;
        assert!(closest(false) < r_coll, "{}", closest(false));
        assert!(closest(true) > r_coll, "{}", closest(true));
    }
}
