//! Policy against heuristic on the same seeds (§7's objective): whole scenario runs, one per seed, with and
//! without the policy; per run the counterpoint accuracy, the closest any disturbance came to the parent centroid,
//! the parent's mean SINR, the energy and path of the sub-swarms, and the risk.

use std::collections::BTreeMap;
use std::sync::Arc;

use rayon::prelude::*;
use serde::Serialize;
use site::Obstacles;
use swarm::{ConfrontPolicy, Scenario};

/// One run's figures.
#[derive(Debug, Clone, Serialize)]
pub struct RunFigures {
    pub seed: u64,
    pub counterpoint_accuracy: f64,
    /// Smallest distance of any disturbance to the parent centroid over the run.
    pub min_parent_distance_m: f64,
    /// Time mean of the parent swarm's mean linear SINR.
    pub mean_parent_sinr: f64,
    /// Control energy `Σ ‖u‖² Δt` of the UAVs that were sent into sub-swarms, over the run.
    pub energy: f64,
    /// Path length of the sub-swarm centroids from fission to fusion, summed over sub-swarms.
    pub path_length_m: f64,
    /// Time mean of `Σ_o max(0, 1 − ‖p_o − c_parent‖ / y_max)` over all disturbances.
    pub risk: f64,
    /// Whether a disturbance came within `metrics.r_safe` of the parent centroid.
    pub breach: bool,
    pub fission: bool,
}

/// Run `scenario` once per seed (in parallel, merged in seed order).
pub fn run_seeds(
    scenario: &dyn Scenario,
    obstacles: Arc<dyn Obstacles>,
    policy: Option<&dyn ConfrontPolicy>,
    seeds: &[u64],
) -> Vec<RunFigures> {
    seeds
        .par_iter()
        .map(|&seed| {
            let mut cfg = scenario.config().clone();
            cfg.seed = seed;
            let s = scenario.with_config(cfg);
            let r = swarm::run_scenario(s.as_ref(), obstacles.clone(), policy, |_, _, _| {});
            let w = &r.world;
            let energy = w
                .subswarms
                .iter()
                .flat_map(|s| s.members.iter())
                .map(|&i| w.uavs[i].energy)
                .sum();
            let path = w.subswarms.iter().map(|s| s.centroid_path).sum();
            let min_d = r.summary.min_parent_distance_m;
            RunFigures {
                seed,
                counterpoint_accuracy: r.summary.counterpoint_accuracy,
                min_parent_distance_m: min_d,
                mean_parent_sinr: r.summary.mean_parent_sinr,
                energy,
                path_length_m: path,
                risk: r.summary.parent_risk,
                breach: min_d < w.cfg.metrics.r_safe,
                fission: !w.subswarms.is_empty(),
            }
        })
        .collect()
}

pub use swarm::stats::Spread;

/// The figures of one policy over all seeds, as `eval.json` holds them.
#[derive(Debug, Clone, Serialize)]
pub struct PolicyFigures {
    pub counterpoint_accuracy: Spread,
    pub min_parent_distance_m: Spread,
    pub mean_parent_sinr: Spread,
    pub energy: Spread,
    pub path_length_m: Spread,
    pub risk: Spread,
    /// Runs in which a disturbance came within `r_safe` of the parent.
    pub breaches: usize,
    /// Runs without a fission (nothing to confront).
    pub runs_without_fission: usize,
    pub seeds: Vec<u64>,
}

impl PolicyFigures {
    pub fn of(runs: &[RunFigures]) -> Self {
        let f = |g: fn(&RunFigures) -> f64| Spread::of(runs.iter().map(g).collect());
        Self {
            counterpoint_accuracy: f(|r| r.counterpoint_accuracy),
            min_parent_distance_m: f(|r| r.min_parent_distance_m),
            mean_parent_sinr: f(|r| r.mean_parent_sinr),
            energy: f(|r| r.energy),
            path_length_m: f(|r| r.path_length_m),
            risk: f(|r| r.risk),
            breaches: runs.iter().filter(|r| r.breach).count(),
            runs_without_fission: runs.iter().filter(|r| !r.fission).count(),
            seeds: runs.iter().map(|r| r.seed).collect(),
        }
    }

    /// `(name, spread)` for tables and plots, in a fixed order.
    pub fn rows(&self) -> Vec<(&'static str, &Spread)> {
        vec![
            ("counterpoint_accuracy", &self.counterpoint_accuracy),
            ("min_parent_distance_m", &self.min_parent_distance_m),
            ("mean_parent_sinr", &self.mean_parent_sinr),
            ("energy", &self.energy),
            ("path_length_m", &self.path_length_m),
            ("risk", &self.risk),
        ]
    }
}

/// `{"ppo": ..., "heuristic": ...}` with sorted keys.
pub fn eval_json(ppo: &PolicyFigures, heuristic: &PolicyFigures) -> serde_json::Value {
    let mut m = BTreeMap::new();
    m.insert(
        "heuristic",
        serde_json::to_value(heuristic).expect("serialisable"),
    );
    m.insert("ppo", serde_json::to_value(ppo).expect("serialisable"));
    serde_json::to_value(m).expect("serialisable")
}

/// A plain-text table of both policies' means and medians.
pub fn table(ppo: &PolicyFigures, heuristic: &PolicyFigures) -> String {
    let mut s = format!(
        "{:<24} {:>12} {:>12} {:>12} {:>12}\n",
        "metric", "ppo mean", "heur. mean", "ppo median", "heur. median"
    );
    for ((name, p), (_, h)) in ppo.rows().into_iter().zip(heuristic.rows()) {
        s += &format!(
            "{:<24} {:>12.4} {:>12.4} {:>12.4} {:>12.4}\n",
            name, p.mean, h.mean, p.median, h.median
        );
    }
    s += &format!(
        "{:<24} {:>12} {:>12}\n",
        "r_safe breaches", ppo.breaches, heuristic.breaches
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heuristic_runs_are_deterministic() {
        let sc = swarm::builtin("fission_fusion", None).unwrap();
        let ground: Arc<dyn Obstacles> = Arc::new(site::GroundPlane::default());
        let a = run_seeds(sc.as_ref(), ground.clone(), None, &[0, 1]);
        let b = run_seeds(sc.as_ref(), ground, None, &[0, 1]);
        assert_eq!(
            serde_json::to_string(&a).unwrap(),
            serde_json::to_string(&b).unwrap()
        );
        assert!(
            a.iter()
                .all(|r| r.fission && r.risk.is_finite() && r.energy > 0.0)
        );
    }
}
