//! Running a scenario to the end: the per-step timeline, trajectories and the summary.

use std::sync::Arc;

use site::Obstacles;

use crate::metrics::{StepMetrics, Summary};
use crate::policy_hook::{ConfrontPolicy, apply_policy};
use crate::scenario::Scenario;
use crate::world::World;

/// One trajectory row: time, entity kind, id, group, position, velocity.
#[derive(Debug, Clone)]
pub struct TrajectoryRow {
    pub t: f64,
    pub kind: &'static str,
    pub id: usize,
    pub group: usize,
    pub p: [f64; 3],
    pub v: [f64; 3],
}

pub struct RunResult {
    pub world: World,
    pub timeline: Vec<StepMetrics>,
    pub trajectories: Vec<TrajectoryRow>,
    pub summary: Summary,
    pub extra: serde_json::Map<String, serde_json::Value>,
}

fn record(w: &World, out: &mut Vec<TrajectoryRow>) {
    for u in &w.uavs {
        out.push(TrajectoryRow {
            t: w.t,
            kind: "uav",
            id: u.id,
            group: u.group,
            p: u.s.position(),
            v: u.s.velocity(),
        });
    }
    for d in &w.disturbances {
        out.push(TrajectoryRow {
            t: w.t,
            kind: "disturbance",
            id: d.id,
            group: d.group.unwrap_or(0),
            p: d.position(),
            v: d.state.velocity(),
        });
    }
}

/// Run `scenario` for its configured duration, with `policy` (if any) acting on top of the heuristic guidance in
/// every confrontation; `on_step(world, k, n)` sees the world after step `k` of `n` (progress, extra metrics).
pub fn run_scenario(
    scenario: &dyn Scenario,
    obstacles: Arc<dyn Obstacles>,
    policy: Option<&dyn ConfrontPolicy>,
    mut on_step: impl FnMut(&World, usize, usize),
) -> RunResult {
    let mut world = scenario.make_world(obstacles);
    let n = (world.cfg.time.duration / world.cfg.time.dt_swarm).round() as usize;
    let every = world.cfg.metrics.trajectory_every;
    let mut timeline = Vec::with_capacity(n + 1);
    let mut trajectories = Vec::new();
    timeline.push(StepMetrics::compute(&world));
    record(&world, &mut trajectories);
    for k in 0..n {
        if let Some(p) = policy {
            apply_policy(p, scenario, &mut world);
        }
        world.step();
        scenario.after_step(&world);
        timeline.push(StepMetrics::compute(&world));
        if (k + 1) % every == 0 {
            record(&world, &mut trajectories);
        }
        on_step(&world, k + 1, n);
    }
    let summary = Summary::from_run(&world, &timeline);
    let extra = scenario.extra_summary(&world);
    RunResult {
        world,
        timeline,
        trajectories,
        summary,
        extra,
    }
}
