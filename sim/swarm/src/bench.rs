//! `swarmtwin bench sim`: UAV-steps per second in an open world with flocking and disturbances.
//! One UAV-step is one physics step of one UAV (the autopilot's `dt_autopilot`, or the quadrotor's 1 ms rigid-body
//! step with its controller); the swarm controller runs every `dt_swarm`.

use std::sync::Arc;
use std::time::Instant;

use serde::Serialize;

use crate::config::SimConfig;
use crate::guidance::LureHeuristic;
use crate::rng::stream;
use crate::vehicle::VehicleModel;
use crate::world::{World, grid_positions};

#[derive(Debug, Clone, Serialize)]
pub struct SimBench {
    /// `autopilot` or `quadrotor`.
    pub vehicle: &'static str,
    /// The physics step (s).
    pub dt_physics: f64,
    pub uavs: usize,
    pub disturbances: usize,
    pub threads: usize,
    pub swarm_steps: usize,
    pub uav_steps_per_second: f64,
    pub uav_control_steps_per_second: f64,
    pub seconds: f64,
    /// Where the time goes: each stage's share of the step time, in `crate::step::STAGES` order.
    pub stage_fractions: std::collections::BTreeMap<String, f64>,
}

/// Time `swarm_steps` steps of `n` UAVs in a grid with `n / 100 + 1` disturbances (flocking + disturbances),
/// flown by `model`.
pub fn bench_world(n: usize, swarm_steps: usize, model: VehicleModel) -> SimBench {
    let mut cfg = SimConfig::default();
    cfg.vehicle.model = model;
    cfg.world.n_uavs = n;
    cfg.fission.enabled = false; // pure flocking + disturbances, like the target
    let cols = (n as f64).sqrt().ceil() as usize;
    let positions = grid_positions(n, cols, cfg.swarm.d0, [0.0, 0.0, 10.0]);
    let m = n / 100 + 1;
    let side = cols as f64 * cfg.swarm.d0;
    let mut rng = stream(1, 9, 0);
    use rand::Rng;
    let threats = (0..m)
        .map(|_| {
            [
                (rng.random::<f64>() - 0.5) * side * 2.0,
                (rng.random::<f64>() - 0.5) * side * 2.0,
                10.0,
            ]
        })
        .collect();
    let guidance = Box::new(LureHeuristic {
        cfg: cfg.fission.clone(),
    });
    let mut w = World::new(
        cfg.clone(),
        positions,
        0.785,
        0.5,
        threats,
        Arc::new(site::GroundPlane::default()),
        guidance,
    );
    w.step(); // warm-up
    let t = Instant::now();
    let mut stages = [0.0; 6];
    for _ in 0..swarm_steps {
        for (a, b) in stages.iter_mut().zip(w.step_profiled()) {
            *a += b;
        }
    }
    let s = t.elapsed().as_secs_f64();
    let total: f64 = stages.iter().sum::<f64>().max(1e-12);
    let stage_fractions = crate::step::STAGES
        .iter()
        .zip(stages)
        .map(|(name, v)| (name.to_string(), (v / total * 1000.0).round() / 1000.0))
        .collect();
    let control = (n * swarm_steps) as f64 / s;
    let (vehicle, dt_physics) = match model {
        VehicleModel::Autopilot => ("autopilot", cfg.time.dt_autopilot),
        VehicleModel::Quadrotor => ("quadrotor", cfg.vehicle.dt_physics),
    };
    SimBench {
        vehicle,
        dt_physics,
        uavs: n,
        disturbances: m,
        threads: rayon::current_num_threads(),
        swarm_steps,
        uav_steps_per_second: control * (cfg.time.dt_swarm / dt_physics).round(),
        uav_control_steps_per_second: control,
        seconds: s,
        stage_fractions,
    }
}
