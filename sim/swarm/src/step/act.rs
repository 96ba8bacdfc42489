//! Act: every UAV's autopilot turns its desired velocity into a command and integrates `dt_swarm / dt_autopilot`
//! steps; then the disturbances home on the nearest UAV within R_p (else the parent centroid) and move.

use rayon::prelude::*;

use crate::autopilot::command_from_velocity;
use crate::grid::Grid;
use crate::step::control::Control;
use crate::step::plan::Plan;
use crate::world::World;

pub fn act(w: &mut World, plan: &Plan, controls: &[Control]) {
    let cfg = &w.cfg;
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
    // A coarse grid (cells of R_p / 2): a nearest-UAV query then visits at most 5 x 5 cells.
    let r_p = cfg.disturbance.r_p;
    let cell = (2.0 * cfg.swarm.d0).max(1e-3);
    let all = Grid::new(w.positions(), (r_p / 2.0).max(cell));
    let mut nn = Vec::new();
    for d in w.disturbances.iter_mut() {
        all.knn(&d.position(), 1, r_p, None, &mut nn);
        let nearest = nn.first().map(|&(_, i)| *all.point(i));
        let target = w.dmodel.target(d, nearest, plan.stats[0].centroid);
        w.dmodel.step(d, target);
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
