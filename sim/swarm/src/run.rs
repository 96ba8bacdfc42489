//! Running a scenario to the end: the per-step timeline, trajectories and the summary.

use std::ops::ControlFlow;
use std::sync::Arc;

use site::Obstacles;

use crate::metrics::{StepMetrics, Summary};
use crate::perception::Sensor;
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
    for d in w.disturbances.iter().filter(|d| d.active()) {
        out.push(TrajectoryRow {
            t: w.t,
            kind: "disturbance",
            id: d.id,
            group: d.group.unwrap_or(0),
            p: d.position(),
            v: d.state.velocity(),
        });
    }
    // With camera perception, also what the swarm believes: its live tracks.
    if w.camera.is_some() {
        for (id, th) in w.threats.iter().enumerate().filter(|(_, t)| t.alive) {
            out.push(TrajectoryRow {
                t: w.t,
                kind: "track",
                id,
                group: th.group.unwrap_or(0),
                p: th.position,
                v: th.velocity,
            });
        }
    }
}

/// How the run perceived threats: the mode, the tracks and threats of its picture, and with cameras the
/// sighting counts.
fn perception_summary(w: &World) -> serde_json::Value {
    let tracks = &w.picture.tracker.tracks;
    let friend = w.picture.tracker.cfg.friend_fraction;
    let mut out = serde_json::json!({
        "mode": match w.camera { None => "ground_truth", Some(_) => "camera" },
        "tracks": tracks.len(),
        "confirmed_tracks": tracks.iter().filter(|t| t.confirmed).count(),
        "friend_tracks": tracks.iter().filter(|t| t.confirmed && t.is_friend(friend)).count(),
        "threats": w.threats.len(),
        "reidentified": w.picture.reidentified,
    });
    if let Some(c) = &w.camera {
        out["detections"] = c.detections.into();
        out["delivered_over_links"] = c.delivered.into();
        out["delivered_foes"] = c.delivered_foes.into();
        out["error"] = serde_json::json!(c.error);
    }
    out
}

/// Run `scenario` for its configured duration, with `policy` (if any) acting on top of the heuristic guidance in
/// every confrontation; `on_step(world, k, n)` sees the world after step `k` of `n` (progress, extra metrics).
pub fn run_scenario(
    scenario: &dyn Scenario,
    obstacles: Arc<dyn Obstacles>,
    policy: Option<&dyn ConfrontPolicy>,
    on_step: impl FnMut(&World, usize, usize),
) -> RunResult {
    run_scenario_with_sensor(scenario, obstacles, policy, None, on_step)
}

/// [`run_scenario`] with camera perception when `sensor` is given: the threat picture comes from its detections
/// (`perception` in the config) instead of the disturbances' true states.
pub fn run_scenario_with_sensor(
    scenario: &dyn Scenario,
    obstacles: Arc<dyn Obstacles>,
    policy: Option<&dyn ConfrontPolicy>,
    sensor: Option<Box<dyn Sensor>>,
    mut on_step: impl FnMut(&World, usize, usize),
) -> RunResult {
    run_scenario_until(scenario, obstacles, policy, sensor, |w, k, n| {
        on_step(w, k, n);
        ControlFlow::Continue(())
    })
    .expect("never stopped")
}

/// [`run_scenario_with_sensor`] that stops when `on_step` breaks (an interrupt): `None` then.
pub fn run_scenario_until(
    scenario: &dyn Scenario,
    obstacles: Arc<dyn Obstacles>,
    policy: Option<&dyn ConfrontPolicy>,
    sensor: Option<Box<dyn Sensor>>,
    mut on_step: impl FnMut(&World, usize, usize) -> ControlFlow<()>,
) -> Option<RunResult> {
    let mut world = scenario.make_world(obstacles);
    if let Some(s) = sensor {
        world.attach_sensor(s);
    }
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
        if on_step(&world, k + 1, n).is_break() {
            return None;
        }
    }
    let summary = Summary::from_run(&world, &timeline);
    let mut extra = scenario.extra_summary(&world);
    extra.insert("perception".into(), perception_summary(&world));
    extra.insert(
        "tracking".into(),
        serde_json::to_value(&summary.tracking).expect("serialisable"),
    );
    // Who steered the confrontations: a learned policy on top of the guidance, or the guidance alone.
    extra.insert(
        "policy".into(),
        policy.map_or("heuristic", |p| p.name()).into(),
    );
    Some(RunResult {
        world,
        timeline,
        trajectories,
        summary,
        extra,
    })
}
