//! (a) Multi-disturbance confrontation, the paper's main case: 20 UAVs form a stable swarm from random initial
//! positions and fly `f_nav`; 3 unknown homing disturbances approach together from ahead. Entering `R_c` they trigger
//! fission into a 15-UAV parent and a 5-UAV sub-swarm that lures them off; after the confrontation the sub-swarm
//! fuses back. The disturbances start `R_c + t_f (v_max + v_o)` ahead with `t_f = 34 s`, so contact comes near 34 s.

use std::sync::Arc;

use rand::Rng;
use site::Obstacles;

use crate::config::{Elasticity, Formation, LureDirection, SimConfig};
use crate::controller::{add, scale, unit};
use crate::rng::stream;
use crate::scenario::Scenario;
use crate::world::{World, above_ground, grid_positions, random_positions};

pub struct FissionFusion {
    cfg: SimConfig,
    /// Time to first contact used to place the disturbances (s).
    pub t_contact: f64,
}

impl FissionFusion {
    /// The scenario's defaults: Table 1 plus these scenario choices (all overridable in a scenario file):
    /// a random 3-D start; the parent evades as one body and hovers while its sub-swarm confronts and returns;
    /// the sub-swarm lures the threats across and slightly back from the parent's heading; fusion at 4 units; a
    /// threat held within R_c of its sub-swarm for 10 s is neutralised, so it does not follow the sub-swarm home
    /// (out of every camera's view, where only ground truth could still see it); collision avoidance at the
    /// autopilot's rate (the flocking alone, re-commanded once a second, collided in 20 of 400 runs).
    pub fn default_config() -> SimConfig {
        let mut c = SimConfig::default();
        c.time.duration = 150.0;
        c.world.formation = Formation::Random;
        c.world.spread = 2.5;
        c.world.altitude_jitter = 0.2;
        c.swarm.elasticity = Elasticity::Group;
        c.fission.lure_direction = LureDirection::Lateral;
        c.fission.lure_rearward = 0.25;
        c.fission.parent_nav_scale_split = 0.0;
        c.fission.parent_nav_scale_fuse = 0.0;
        c.fission.d_join = 4.0;
        c.disturbance.neutralise_after_s = Some(10.0);
        c.avoidance.enabled = true;
        c
    }

    pub fn new(cfg: Option<SimConfig>) -> Self {
        Self {
            cfg: cfg.unwrap_or_else(Self::default_config),
            t_contact: 34.0,
        }
    }
}

impl Scenario for FissionFusion {
    fn name(&self) -> &str {
        "fission_fusion"
    }

    /// The paper's outcome: no collision, the parent never reached (no disturbance within r_safe of its
    /// centroid), one fission and a fusion within 120 s (the paper fuses near 60 s), the swarm re-formed and
    /// aligned at the end, every disturbance countered.
    fn expectations(&self) -> Vec<(&'static str, &'static str)> {
        vec![
            ("collisions", "== 0"),
            ("site_collisions", "== 0"),
            ("min_parent_distance_m", ">= protected_radius_m"),
            ("fission_time_s", ">= 0"),
            ("fusion_time_s", "<= 120"),
            ("final_polarization", ">= 0.9"),
            ("counterpoint_accuracy", ">= 0.9"),
        ]
    }

    fn config(&self) -> &SimConfig {
        &self.cfg
    }

    fn with_config(&self, cfg: SimConfig) -> Box<dyn Scenario> {
        Box::new(Self {
            cfg,
            t_contact: self.t_contact,
        })
    }

    /// No per-episode state: the same scenario.
    fn snapshot(&self) -> Box<dyn Scenario> {
        self.with_config(self.cfg.clone())
    }

    fn make_world(&self, obstacles: Arc<dyn Obstacles>) -> World {
        let scaled = self.cfg.scaled();
        let c = &scaled;
        let mut rng = stream(c.seed, 0, 0);
        // `altitude` is above the ground: over a site, above its highest surface under the start area.
        let start_radius = c.world.spread + c.swarm.d0;
        let centre = [
            0.0,
            0.0,
            above_ground(obstacles.as_ref(), 0.0, 0.0, start_radius, c.world.altitude),
        ];
        let positions = match c.world.formation {
            Formation::Grid => {
                grid_positions(c.world.n_uavs, c.world.grid_cols, c.swarm.d0, centre)
            }
            Formation::Random => {
                random_positions(&mut rng, c.world.n_uavs, centre, c.world.spread, c.swarm.d0)
            }
        };
        let mut positions = positions;
        for p in positions.iter_mut() {
            p[2] += rng.random_range(-1.0..=1.0) * c.world.altitude_jitter;
        }
        let heading = unit([c.swarm.f_nav[0], c.swarm.f_nav[1], 0.0]);
        let psi0 = heading[1].atan2(heading[0]) + rng.random_range(-0.5..0.5);
        let dist = c.swarm.r_c + self.t_contact * (c.autopilot.v_max + c.disturbance.speed);
        let ahead = add(centre, scale(heading, dist));
        let threats = (0..c.disturbance.count)
            .map(|_| {
                let a = rng.random::<f64>() * std::f64::consts::TAU;
                let r = rng.random::<f64>() * 1.5 * c.units.length_scale;
                let (x, y) = (ahead[0] + r * a.cos(), ahead[1] + r * a.sin());
                [
                    x,
                    y,
                    above_ground(obstacles.as_ref(), x, y, 0.0, c.world.altitude).max(ahead[2]),
                ]
            })
            .collect();
        let mut w = World::new(
            c.clone(),
            positions,
            psi0,
            0.0,
            threats,
            obstacles,
            self.heuristic_policy(),
        );
        // The threats head for the swarm (matters for `fallback = "last_heading"`).
        for d in w.disturbances.iter_mut() {
            d.state.psi = (centre[1] - d.state.y).atan2(centre[0] - d.state.x);
        }
        w
    }
}
