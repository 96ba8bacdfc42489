//! One swarm step (Δt_swarm), as the loop of a sensor-in-the-loop simulator. Each stage is a function of what the
//! stages before it handed over (explicit structs), so each can be tested alone:
//!
//! 1. [`sense`]: the state at step k, and the threat picture refreshed from its source (ground truth, or the
//!    tracks fused from camera detections).
//! 2. [`plan`]: the swarm-level decision on that picture: fission–fusion (Algorithm 1, [`regroup`]), then each
//!    group's navigation. It runs before links are searched because links are searched within the groups it forms.
//! 3. [`communicate`]: per UAV, the neighbours it hears over working links (the channel model decides), the jamming
//!    it suffers and its downlink SINR.
//! 4. [`control`]: per UAV, the controller's desired velocity from what it heard and the threats it knows, plus
//!    the UAV's own action when an outside policy drives it (`World::uav_actions`).
//! 5. [`act`]: the autopilot integrates the commands; the disturbances home.
//! 6. [`account`]: time, energy, contacts and collisions, neutralisations, closest approaches, sub-swarm paths.

pub mod account;
pub mod act;
pub mod communicate;
pub mod control;
pub mod plan;
pub mod regroup;
pub mod sense;

use crate::world::World;

/// The stages' names, in order.
pub const STAGES: [&str; 6] = ["sense", "plan", "communicate", "control", "act", "account"];

impl World {
    /// One swarm step: sense → plan → communicate → control → act → account.
    pub fn step(&mut self) {
        self.run_stages(|_| {});
    }

    /// One step, timed stage by stage: seconds per stage in [`STAGES`] order (what `bench sim` reports).
    pub fn step_profiled(&mut self) -> [f64; 6] {
        let mut out = [0.0; 6];
        let mut last = std::time::Instant::now();
        self.run_stages(|k| {
            let now = std::time::Instant::now();
            out[k] = (now - last).as_secs_f64();
            last = now;
        });
        out
    }

    /// The stages in order; `lap(k)` is called after stage `k`.
    fn run_stages(&mut self, mut lap: impl FnMut(usize)) {
        let sensed = sense::sense(self);
        lap(0);
        let plan = plan::plan(self, &sensed);
        lap(1);
        let links = communicate::communicate(
            &self.cfg,
            self.obstacles.as_ref(),
            &mut self.uavs,
            &sensed,
            &plan,
        );
        lap(2);
        let residuals = std::mem::take(&mut self.uav_actions);
        let controls = control::control(
            &self.cfg,
            self.t,
            &mut self.uavs,
            &sensed,
            &plan,
            &links,
            &residuals,
        );
        lap(3);
        act::act(self, &plan, &controls, &links);
        lap(4);
        account::account(self, &sensed, &controls);
        self.links = links;
        lap(5);
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use std::sync::Arc;

    use crate::config::SimConfig;
    use crate::guidance::LureHeuristic;
    use crate::world::{World, grid_positions};

    /// `n` UAVs at rest on a 4-column grid (spacing d0) around (0, 0, 10); `m` disturbances 8 units ahead in x,
    /// already in the threat picture (two ground-truth ticks before t = 0 confirmed their tracks).
    pub fn world(n: usize, m: usize) -> World {
        let mut w = fresh_world(n, m);
        let dt = w.cfg.time.dt_swarm;
        for k in [2.0, 1.0] {
            w.t = -k * dt;
            super::sense::sense(&mut w);
        }
        w.t = 0.0;
        w
    }

    /// [`world`] as `World::new` makes it: nothing perceived yet.
    pub fn fresh_world(n: usize, m: usize) -> World {
        let cfg = SimConfig::default();
        let positions = grid_positions(n, 4, cfg.swarm.d0, [0.0, 0.0, 10.0]);
        let threats = (0..m).map(|k| [8.0, k as f64, 10.0]).collect();
        let guidance = Box::new(LureHeuristic {
            cfg: cfg.fission.clone(),
        });
        World::new(
            cfg,
            positions,
            0.0,
            0.0,
            threats,
            Arc::new(site::GroundPlane::default()),
            guidance,
        )
    }

    #[test]
    fn a_step_runs_every_stage() {
        let mut w = world(8, 1);
        let t0 = w.t;
        w.step();
        assert!(w.t > t0);
        assert_eq!(w.steps, 1);
        assert!(w.uavs.iter().all(|u| u.heard > 0 && u.sinr > 0.0));
    }
}
