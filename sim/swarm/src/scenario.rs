//! The scenario trait, VMAS-style: `make_world`, `reset`, `observation`, `reward`, each scenario with a heuristic
//! policy; the default observation and reward (§7). The scenarios themselves, their registry and scenario files
//! are in `crate::scenarios`.

use std::sync::Arc;

use site::Obstacles;

use crate::config::SimConfig;
use crate::controller::{V3, norm, scale, sub};
use crate::fission::Phase;
use crate::guidance::{LureHeuristic, SubswarmGuidance};
use crate::world::World;

pub trait Scenario: Send + Sync {
    fn name(&self) -> &str;
    /// The resolved config this scenario runs with.
    fn config(&self) -> &SimConfig;
    /// Build the world (UAVs, disturbances, obstacles) for `config().seed`.
    fn make_world(&self, obstacles: Arc<dyn Obstacles>) -> World;
    /// A fresh episode for `seed`: the scenario with that seed (its per-episode state new) and its world.
    /// Training environments and multi-seed evaluations start every episode here.
    fn reset(&self, obstacles: Arc<dyn Obstacles>, seed: u64) -> (Box<dyn Scenario>, World) {
        let mut cfg = self.config().clone();
        cfg.seed = seed;
        let scenario = self.with_config(cfg);
        let world = scenario.make_world(obstacles);
        (scenario, world)
    }
    /// The same scenario with another config.
    fn with_config(&self, cfg: SimConfig) -> Box<dyn Scenario>;
    /// A copy of this scenario with its per-episode state as it is now (coverage bookkeeping and the like), to go
    /// with a [`World::snapshot`] of its world.
    fn snapshot(&self) -> Box<dyn Scenario>;
    /// The heuristic policy the tests run (sub-swarm guidance).
    fn heuristic_policy(&self) -> Box<dyn SubswarmGuidance> {
        Box::new(LureHeuristic {
            cfg: self.config().fission.clone(),
        })
    }
    /// Observation of agent `agent` (a sub-swarm id) for a learning policy (§7): [`OBS_DIM`] values.
    fn observation(&self, world: &World, agent: usize) -> Vec<f64> {
        default_observation(world, agent)
    }
    /// Reward of agent `agent` for the last step (§7 terms, weights from `reward` in the config).
    fn reward(&self, world: &World, agent: usize) -> RewardTerms {
        default_reward(world, agent)
    }
    /// The acceptance checks a run of this scenario should pass (`metric`, `"op value"`), from the paper: what
    /// `validate` evaluates when no scenario file or `--expect` file overrides them (the `verdict` crate parses
    /// them).
    fn expectations(&self) -> Vec<(&'static str, &'static str)> {
        Vec::new()
    }
    /// Scenario-specific summary values added to `metrics.json`.
    fn extra_summary(&self, _world: &World) -> serde_json::Map<String, serde_json::Value> {
        Default::default()
    }
    /// Called after each step (coverage bookkeeping and the like).
    fn after_step(&self, _world: &World) {}
}

/// Length of [`default_observation`].
pub const OBS_DIM: usize = 21;

/// The observation of sub-swarm `agent` (§7), lengths over `R_c`, speeds over `v_max`:
/// the two nearest assigned disturbances relative to `c_sub` (position, then velocity relative to the sub-swarm's;
/// zero-padded), `c_parent − c_sub`, the sub-swarm's mean velocity, the parent's mean linear SINR, the time
/// since fission over `t_confront_max`, and 1 once the sub-swarm has disengaged and flies home (else 0). All zeros
/// for an unknown or finished sub-swarm.
pub fn default_observation(w: &World, agent: usize) -> Vec<f64> {
    let stats = w.group_stats();
    let (rc, vmax) = (w.cfg.swarm.r_c, w.cfg.autopilot.v_max.max(1e-9));
    let Some(s) = w
        .subswarms
        .iter()
        .find(|s| s.id == agent && s.phase != Phase::Done)
    else {
        return vec![0.0; OBS_DIM];
    };
    let (c_sub, v_sub) = (stats[agent].centroid, stats[agent].velocity);
    let mut ds: Vec<(V3, V3)> = s
        .disturbances
        .iter()
        .map(|&o| {
            let d = &w.threats[o];
            (sub(d.position, c_sub), sub(d.velocity, v_sub))
        })
        .collect();
    ds.sort_by(|a, b| norm(a.0).total_cmp(&norm(b.0)));
    let mut obs = Vec::with_capacity(OBS_DIM);
    for k in 0..2 {
        let (p, v) = ds.get(k).copied().unwrap_or_default();
        obs.extend(scale(p, 1.0 / rc));
        obs.extend(scale(v, 1.0 / vmax));
    }
    obs.extend(scale(sub(stats[0].centroid, c_sub), 1.0 / rc));
    obs.extend(scale(v_sub, 1.0 / vmax));
    obs.push(w.mean_parent_sinr());
    obs.push((w.t - s.t_fission) / w.cfg.fission.t_confront_max);
    obs.push(if s.phase == Phase::Fuse { 1.0 } else { 0.0 });
    debug_assert_eq!(obs.len(), OBS_DIM);
    obs
}

/// The §7 reward of one step, term by term (each before its weight) and the weighted total.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct RewardTerms {
    /// Mean linear SINR of the parent swarm's UAVs.
    pub sinr: f64,
    /// The sub-swarm members' control energy `Σ ‖u‖² Δt` of the last step.
    pub energy: f64,
    /// Communication cost `n_sub / N`.
    pub comm: f64,
    /// `Σ_o max(0, 1 − ‖p_o − c_parent‖ / y_max)` over the sub-swarm's disturbances.
    pub risk: f64,
    /// `min(x, x_max) / x_max`, `x` the sub-swarm centroid's path since fission.
    pub cost: f64,
    /// `w_sinr·sinr − w_energy·energy − w_comm·comm − w_risk·risk − w_cost·cost`.
    pub total: f64,
}

impl std::ops::AddAssign for RewardTerms {
    /// Term by term (the reward of several steps taken as one).
    fn add_assign(&mut self, o: Self) {
        self.sinr += o.sinr;
        self.energy += o.energy;
        self.comm += o.comm;
        self.risk += o.risk;
        self.cost += o.cost;
        self.total += o.total;
    }
}

impl RewardTerms {
    /// Names and values of the terms (without the total), for logs and CSV headers.
    pub fn named(&self) -> [(&'static str, f64); 5] {
        [
            ("sinr", self.sinr),
            ("energy", self.energy),
            ("comm", self.comm),
            ("risk", self.risk),
            ("cost", self.cost),
        ]
    }
}

/// The risk of one disturbance at distance `y` from the parent centroid: `max(0, 1 − y / y_max)`.
pub fn risk(y: f64, y_max: f64) -> f64 {
    (1.0 - y / y_max).max(0.0)
}

/// The §7 risk term of the threats `threats` (indices into the threat picture) to a parent centroid at `parent`:
/// `Σ_o max(0, 1 − ‖p_o − c_parent‖ / y_max)`.
pub fn threats_risk(w: &World, threats: &[usize], parent: V3) -> f64 {
    threats
        .iter()
        .map(|&o| risk(norm(sub(w.threats[o].position, parent)), w.cfg.reward.y_max))
        .sum()
}

/// The §7 reward of sub-swarm `agent` for the last step (all zero once it is done or unknown).
pub fn default_reward(w: &World, agent: usize) -> RewardTerms {
    let Some(s) = w
        .subswarms
        .iter()
        .find(|s| s.id == agent && s.phase != Phase::Done)
    else {
        return RewardTerms::default();
    };
    let rc = &w.cfg.reward;
    let parent = w.group_stats()[0].centroid;
    let mut t = RewardTerms {
        sinr: w.mean_parent_sinr(),
        energy: s.members.iter().map(|&i| w.uavs[i].step_energy).sum(),
        comm: s.members.len() as f64 / w.uavs.len().max(1) as f64,
        risk: threats_risk(w, &s.disturbances, parent),
        cost: s.centroid_path.min(rc.x_max) / rc.x_max,
        total: 0.0,
    };
    t.total = rc.w_sinr * t.sinr
        - rc.w_energy * t.energy
        - rc.w_comm * t.comm
        - rc.w_risk * t.risk
        - rc.w_cost * t.cost;
    t
}
