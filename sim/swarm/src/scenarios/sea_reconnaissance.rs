//! (b) Sea reconnaissance: a flat sea, 20 UAVs must reconnoitre a target disc (radius 15, 80 ahead along
//! `f_nav`). Two fixed-wing enemy UAVs come from both sides and track the nearest target; two threat groups form,
//! two luring sub-swarms (4 UAVs each) draw them away while the main swarm covers the target area, then they
//! disengage and rejoin. Extra summary: coverage fraction of the target area (cells of `10 d0` seen within R_c),
//! time to full coverage, enemy closest approach.

use std::sync::{Arc, Mutex};

use site::Obstacles;

use crate::config::{DisturbanceKinematics, Formation, LureDirection, NavKind, SimConfig};
use crate::controller::{add, norm, scale, sub, unit};
use crate::scenario::Scenario;
use crate::world::{World, above_ground, grid_positions};

pub struct SeaReconnaissance {
    cfg: SimConfig,
    pub target_distance: f64,
    pub target_radius: f64,
    seen: Mutex<(Vec<bool>, Option<f64>)>,
}

impl SeaReconnaissance {
    pub fn default_config() -> SimConfig {
        let mut c = SimConfig::default();
        c.time.duration = 160.0;
        c.world.formation = Formation::Grid;
        c.disturbance.count = 2;
        c.disturbance.kinematics = DisturbanceKinematics::FixedWing;
        c.fission.n_sub = 4;
        c.fission.group_radius = 5.0;
        c.fission.lure_direction = LureDirection::Lateral;
        c.fission.parent_nav_scale_split = 0.6;
        // The heuristic's fix (measured over 100 seeds: enemies kept outside r_safe in 16 of 100 with the
        // paper's rules, 98 with these; README, sea reconnaissance). An enemy tail-chasing the parent just
        // outside R_c is only detected when the parent slows down over the target, too late to lure: detect
        // it 3 units earlier. A sub-swarm that disengaged as soon as its enemy was R_c + 5 away led the enemy
        // home and fusion disarmed it by the parent: disengage only once the enemy has lost the sub-swarm, or
        // after 40 s, late enough to lure it far and early enough to rejoin within the run.
        c.fission.detect_margin = 3.0;
        c.fission.disengage_requires_sub_clear = true;
        c.fission.t_confront_max = 40.0;
        c.swarm.nav = NavKind::Goal;
        c.swarm.goal = [
            80.0 / std::f64::consts::SQRT_2,
            80.0 / std::f64::consts::SQRT_2,
            0.0,
        ];
        c.channel.realistic.model = radio_preset_over_sea();
        c
    }

    pub fn new(cfg: Option<SimConfig>) -> Self {
        let cfg = cfg.unwrap_or_else(Self::default_config);
        Self {
            cfg,
            target_distance: 80.0,
            target_radius: 15.0,
            seen: Mutex::new((Vec::new(), None)),
        }
    }

    fn cells(&self) -> Vec<[f64; 3]> {
        let s = self.cfg.units.length_scale;
        let centre = self.target_centre();
        let cell = 10.0 * self.cfg.swarm.d0;
        let r = self.target_radius * s;
        let n = (r / cell).ceil() as i64;
        let mut out = Vec::new();
        for i in -n..=n {
            for j in -n..=n {
                let p = [
                    centre[0] + i as f64 * cell,
                    centre[1] + j as f64 * cell,
                    centre[2],
                ];
                if norm(sub(p, centre)) <= r {
                    out.push(p);
                }
            }
        }
        out
    }

    fn target_centre(&self) -> [f64; 3] {
        let h = unit([self.cfg.swarm.f_nav[0], self.cfg.swarm.f_nav[1], 0.0]);
        add(
            [0.0, 0.0, self.cfg.world.altitude],
            scale(h, self.target_distance * self.cfg.units.length_scale),
        )
    }
}

/// Over-sea log-distance preset (Meng & Lee: n ≈ 1.4–2.46; take 2.0, σ 3 dB).
fn radio_preset_over_sea() -> radio::PathLossModel {
    radio::PathLossModel::LogDistance {
        law: radio::LogDistance {
            n: 2.0,
            sigma_db: 3.0,
            ..Default::default()
        },
        nlos_extra_db: 0.0,
    }
}

impl Scenario for SeaReconnaissance {
    fn name(&self) -> &str {
        "sea_reconnaissance"
    }

    /// The paper's outcome: the parent reconnoitres the whole target area unreached while the two sub-swarms
    /// lure the enemies off, then both rejoin and the swarm flies on aligned; no collision.
    fn expectations(&self) -> Vec<(&'static str, &'static str)> {
        vec![
            ("collisions", "== 0"),
            ("site_collisions", "== 0"),
            ("min_parent_distance_m", ">= protected_radius_m"),
            ("coverage_fraction", ">= 0.9"),
            ("fission_time_s", ">= 0"),
            ("fusion_time_s", ">= 0"),
            ("final_polarization", ">= 0.9"),
        ]
    }

    fn config(&self) -> &SimConfig {
        &self.cfg
    }

    fn with_config(&self, cfg: SimConfig) -> Box<dyn Scenario> {
        Box::new(Self::new(Some(cfg)))
    }

    /// With the cells seen so far and the time of full coverage.
    fn snapshot(&self) -> Box<dyn Scenario> {
        Box::new(Self {
            cfg: self.cfg.clone(),
            target_distance: self.target_distance,
            target_radius: self.target_radius,
            seen: Mutex::new(self.seen.lock().expect("not poisoned").clone()),
        })
    }

    fn make_world(&self, obstacles: Arc<dyn Obstacles>) -> World {
        let scaled = self.cfg.scaled();
        let c = &scaled;
        let radius = (c.world.n_uavs as f64).sqrt() * c.swarm.d0;
        let centre = [
            0.0,
            0.0,
            above_ground(obstacles.as_ref(), 0.0, 0.0, radius, c.world.altitude),
        ];
        let positions = grid_positions(c.world.n_uavs, c.world.grid_cols, c.swarm.d0, centre);
        let h = unit([c.swarm.f_nav[0], c.swarm.f_nav[1], 0.0]);
        let left = [-h[1], h[0], 0.0];
        let s = c.units.length_scale;
        // Two enemies, 45 ahead and 30 to either side, so they meet the swarm from both flanks.
        let threats = [1.0, -1.0]
            .iter()
            .take(c.disturbance.count.max(1))
            .map(|side| {
                add(
                    add(centre, scale(h, 45.0 * s)),
                    scale(left, side * 30.0 * s),
                )
            })
            .collect();
        *self.seen.lock().expect("not poisoned") = (vec![false; self.cells().len()], None);
        World::new(
            c.clone(),
            positions,
            h[1].atan2(h[0]),
            0.0,
            threats,
            obstacles,
            self.heuristic_policy(),
        )
    }

    fn after_step(&self, w: &World) {
        let cells = self.cells();
        let rc = w.cfg.swarm.r_c;
        let mut g = self.seen.lock().expect("not poisoned");
        if g.0.len() != cells.len() {
            g.0 = vec![false; cells.len()];
        }
        for (k, c) in cells.iter().enumerate() {
            if !g.0[k] && w.uavs.iter().any(|u| norm(sub(u.s.position(), *c)) < rc) {
                g.0[k] = true;
            }
        }
        if g.1.is_none() && g.0.iter().all(|&s| s) {
            g.1 = Some(w.t);
        }
    }

    fn extra_summary(&self, w: &World) -> serde_json::Map<String, serde_json::Value> {
        let g = self.seen.lock().expect("not poisoned");
        let frac = g.0.iter().filter(|&&s| s).count() as f64 / g.0.len().max(1) as f64;
        let mut m = serde_json::Map::new();
        m.insert("coverage_fraction".into(), frac.into());
        m.insert(
            "time_to_coverage_s".into(),
            g.1.map_or(serde_json::Value::Null, Into::into),
        );
        m.insert(
            "enemy_closest_approach_m".into(),
            w.min_parent_distance().into(),
        );
        m
    }
}
