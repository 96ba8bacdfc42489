//! Scenarios, VMAS-style: `make_world`, `reset`, `observation`, `reward`, each with a heuristic policy; one file
//! per scenario under `scenarios/`, a registry of built-ins, and TOML scenario files that name a built-in `base`
//! and override any config field.

use std::path::Path;
use std::sync::Arc;

use serde::Deserialize;
use site::Obstacles;

use crate::config::SimConfig;
use crate::controller::{V3, norm, scale, sub};
use crate::error::SimError;
use crate::fission::Phase;
use crate::guidance::{LureHeuristic, SubswarmGuidance};
use crate::scenarios::{fission_fusion::FissionFusion, sea_reconnaissance::SeaReconnaissance};
use crate::world::World;

pub trait Scenario: Send + Sync {
    fn name(&self) -> &str;
    /// The resolved config this scenario runs with.
    fn config(&self) -> &SimConfig;
    /// Build the world (UAVs, disturbances, obstacles) for `config().seed`.
    fn make_world(&self, obstacles: Arc<dyn Obstacles>) -> World;
    /// Reset an existing world to a fresh episode with a new seed.
    fn reset(&self, world: &mut World, seed: u64) {
        let mut cfg = self.config().clone();
        cfg.seed = seed;
        *world = self.with_config(cfg).make_world(world.obstacles.clone());
    }
    /// The same scenario with another config.
    fn with_config(&self, cfg: SimConfig) -> Box<dyn Scenario>;
    /// The heuristic policy the tests run (sub-swarm guidance).
    fn heuristic_policy(&self) -> Box<dyn SubswarmGuidance> {
        Box::new(LureHeuristic {
            cfg: self.config().fission.clone(),
        })
    }
    /// Observation of agent `agent` (a sub-swarm id) for a learning policy (§7), normalised by R_c and v_max.
    fn observation(&self, world: &World, agent: usize) -> Vec<f64> {
        default_observation(world, agent)
    }
    /// Reward of agent `agent` for the last step (§7 terms, unit weights).
    fn reward(&self, world: &World, agent: usize) -> f64 {
        default_reward(world, agent)
    }
    /// Scenario-specific summary values added to `metrics.json`.
    fn extra_summary(&self, _world: &World) -> serde_json::Map<String, serde_json::Value> {
        Default::default()
    }
    /// Called after each step (coverage bookkeeping and the like).
    fn after_step(&self, _world: &World) {}
}

pub fn default_observation(w: &World, agent: usize) -> Vec<f64> {
    let stats = w.group_stats();
    let (rc, vmax) = (w.cfg.swarm.r_c, w.cfg.autopilot.v_max);
    let Some(s) = w.subswarms.iter().find(|s| s.id == agent) else {
        return vec![0.0; 14];
    };
    let c_sub = stats[agent].centroid;
    let mut ds: Vec<V3> = s
        .disturbances
        .iter()
        .map(|&o| sub(w.disturbances[o].position(), c_sub))
        .collect();
    ds.sort_by(|a, b| norm(*a).total_cmp(&norm(*b)));
    let mut obs = Vec::with_capacity(14);
    for k in 0..2 {
        let d = ds.get(k).copied().unwrap_or([0.0; 3]);
        obs.extend(scale(d, 1.0 / rc));
    }
    obs.extend(scale(sub(stats[0].centroid, c_sub), 1.0 / rc));
    obs.extend(scale(stats[agent].velocity, 1.0 / vmax));
    obs.push(w.mean_parent_sinr());
    obs.push((w.t - s.t_fission) / w.cfg.fission.t_confront_max);
    obs
}

pub fn default_reward(w: &World, agent: usize) -> f64 {
    let stats = w.group_stats();
    let Some(s) = w.subswarms.iter().find(|s| s.id == agent) else {
        return 0.0;
    };
    let s_bar = w.mean_parent_sinr();
    let energy: f64 = s.members.iter().map(|&i| w.uavs[i].energy).sum::<f64>();
    let comm = s.members.len() as f64 / w.uavs.len() as f64;
    let y_max = 10.0 * w.cfg.units.length_scale;
    let risk: f64 = s
        .disturbances
        .iter()
        .map(|&o| {
            (1.0 - norm(sub(w.disturbances[o].position(), stats[0].centroid)) / y_max).max(0.0)
        })
        .sum();
    let x_max = 10.0 * w.cfg.units.length_scale;
    let cost = s.centroid_path.min(x_max) / x_max;
    let done = if s.phase == Phase::Done { 0.0 } else { 1.0 };
    done * (s_bar - energy / (w.steps.max(1) as f64) - comm - risk - cost)
}

/// The registry of built-in scenarios.
pub fn builtin(name: &str, cfg: Option<SimConfig>) -> Result<Box<dyn Scenario>, SimError> {
    let s: Box<dyn Scenario> = match name {
        "fission_fusion" => Box::new(FissionFusion::new(cfg)),
        "sea_reconnaissance" => Box::new(SeaReconnaissance::new(cfg)),
        _ => {
            return Err(SimError::UnknownScenario {
                name: name.to_string(),
                known: BUILTIN.join(", "),
            });
        }
    };
    s.config().validate()?;
    Ok(s)
}

pub const BUILTIN: [&str; 2] = ["fission_fusion", "sea_reconnaissance"];

/// Unknown keys are not allowed: they reach `SimConfig` (deny_unknown_fields) through the merge.
#[derive(Deserialize)]
struct ScenarioFile {
    /// The built-in scenario this file starts from.
    base: String,
    #[serde(flatten)]
    overrides: toml::Table,
}

/// Load a built-in by name, or a TOML file: `base = "fission_fusion"` plus any `[section] field = value`.
pub fn load(name_or_path: &str, seed: Option<u64>) -> Result<Box<dyn Scenario>, SimError> {
    let path = Path::new(name_or_path);
    let mut scenario = if path.extension().is_some_and(|e| e == "toml") || path.is_file() {
        let err = |message: String| SimError::ScenarioFile {
            path: path.to_path_buf(),
            message,
        };
        let text =
            std::fs::read_to_string(path).map_err(|e| err(format!("cannot read it: {e}")))?;
        let file: ScenarioFile = toml::from_str(&text).map_err(|e| err(e.to_string()))?;
        let base = builtin(&file.base, None).map_err(|e| err(e.to_string()))?;
        // Merge: the base scenario's config, then the file's tables on top.
        let mut merged = toml::Table::try_from(base.config()).map_err(|e| err(e.to_string()))?;
        merge(&mut merged, file.overrides);
        let cfg: SimConfig = merged
            .try_into()
            .map_err(|e: toml::de::Error| err(e.to_string()))?;
        cfg.validate().map_err(|e| err(e.to_string()))?;
        builtin(&file.base, Some(cfg))?
    } else {
        builtin(name_or_path, None)?
    };
    if let Some(seed) = seed {
        let mut cfg = scenario.config().clone();
        cfg.seed = seed;
        scenario = scenario.with_config(cfg);
    }
    Ok(scenario)
}

fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}
