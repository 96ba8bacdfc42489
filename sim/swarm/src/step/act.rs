//! Act: every UAV's autopilot turns its desired velocity into a command and integrates `dt_swarm / dt_autopilot`
//! steps; then the disturbances home on the nearest UAV within R_p (else the parent centroid) and move.

use rayon::prelude::*;

use crate::autopilot::command_from_velocity;
use crate::flight;
use crate::grid::Grid;
use crate::step::control::Control;
use crate::step::plan::Plan;
use crate::vehicle::Guidance;
use crate::world::World;

pub fn act(w: &mut World, plan: &Plan, controls: &[Control]) {
    let cfg = &w.cfg;
    if let Some(fleet) = w.fleet.as_mut() {
        fly_quadrotors(
            cfg,
            &w.autopilot,
            fleet,
            w.obstacles.as_ref(),
            &mut w.uavs,
            controls,
        );
    } else {
        let ap = &w.autopilot;
        let substeps = cfg.substeps();
        w.uavs.par_iter_mut().for_each(|u| {
            let cmd = command_from_velocity(
                &cfg.autopilot,
                &u.s,
                controls[u.id].velocity,
                cfg.time.dt_swarm,
            );
            u.path += ap.run(&mut u.s, &cmd, substeps);
        });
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

/// The rigid-body quadrotors fly one swarm step. Each UAV's contact height is the ground under it; its desired
/// velocity reaches the cascade as `vehicle.guidance` says: through the autopilot's reference (a tracked point every
/// `dt_autopilot`), or as a velocity setpoint held over the step. The UAVs' kinematic state follows the bodies.
#[inline(never)]
fn fly_quadrotors(
    cfg: &crate::config::SimConfig,
    ap: &crate::autopilot::Autopilot,
    fleet: &mut quadrotor::Fleet,
    obstacles: &dyn site::Obstacles,
    uavs: &mut [crate::world::Uav],
    controls: &[Control],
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
                    (u.id, s, cmd)
                })
                .collect();
            let per = (dt_ap / dt).round() as usize;
            for _ in 0..cfg.substeps() {
                for (id, s, cmd) in refs.iter_mut() {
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
            act(&mut w, &pl, &[go; 4]);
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
}
