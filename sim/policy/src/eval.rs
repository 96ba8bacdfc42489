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
    /// The first fission's time, and the time by which every sub-swarm had fused back (none if one never did).
    pub fission_time_s: Option<f64>,
    pub fusion_time_s: Option<f64>,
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
                fission_time_s: r.summary.fission_time_s,
                fusion_time_s: r.summary.fusion_time_s,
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
    /// Fission and fusion times over the runs that had them (the paper fuses near 60 s).
    pub fission_time_s: Spread,
    pub fusion_time_s: Spread,
    /// Runs with a fission whose sub-swarms did not all fuse back before the end.
    pub runs_without_fusion: usize,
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
            fission_time_s: Spread::of(runs.iter().filter_map(|r| r.fission_time_s).collect()),
            fusion_time_s: Spread::of(runs.iter().filter_map(|r| r.fusion_time_s).collect()),
            runs_without_fusion: runs
                .iter()
                .filter(|r| r.fission && r.fusion_time_s.is_none())
                .count(),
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

/// A per-run figure of [`RunFigures`] for the paired comparison: name, value, whether larger is better.
type Figure = (&'static str, fn(&RunFigures) -> f64, bool);

/// The figures compared seed by seed, in the order of [`PolicyFigures::rows`].
const PAIRED: [Figure; 6] = [
    ("counterpoint_accuracy", |r| r.counterpoint_accuracy, true),
    ("min_parent_distance_m", |r| r.min_parent_distance_m, true),
    ("mean_parent_sinr", |r| r.mean_parent_sinr, true),
    ("energy", |r| r.energy, false),
    ("path_length_m", |r| r.path_length_m, false),
    ("risk", |r| r.risk, false),
];

/// One figure of the policy against the heuristic on the same seeds.
#[derive(Debug, Clone, Serialize)]
pub struct Paired {
    pub metric: &'static str,
    pub higher_is_better: bool,
    /// `ppo − heuristic` per seed: its mean, spread and 95 % interval (an interval that excludes 0 is a difference
    /// the seeds support).
    pub difference: Spread,
    /// Seeds on which the policy does better, worse, the same (exactly).
    pub better: usize,
    pub worse: usize,
    pub ties: usize,
}

/// Seeds by who let a disturbance within `r_safe` of the parent.
#[derive(Debug, Clone, Serialize, PartialEq, Eq)]
pub struct Breaches {
    pub both: usize,
    pub only_ppo: usize,
    pub only_heuristic: usize,
    pub neither: usize,
}

/// The paired, seed-by-seed comparison of the policy's runs with the heuristic's on the same seeds.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    pub figures: Vec<Paired>,
    pub breaches: Breaches,
}

impl Comparison {
    /// `ppo` and `heuristic` are runs on the same seeds in the same order ([`run_seeds`] with one seed list).
    pub fn of(ppo: &[RunFigures], heuristic: &[RunFigures]) -> Self {
        assert!(
            ppo.iter()
                .map(|r| r.seed)
                .eq(heuristic.iter().map(|r| r.seed)),
            "a paired comparison needs both policies' runs on the same seeds"
        );
        let pairs = || ppo.iter().zip(heuristic);
        let figures = PAIRED
            .iter()
            .map(|&(metric, value, higher_is_better)| {
                let d: Vec<f64> = pairs().map(|(p, h)| value(p) - value(h)).collect();
                let gain = |x: f64| if higher_is_better { x } else { -x };
                Paired {
                    metric,
                    higher_is_better,
                    better: d.iter().filter(|&&x| gain(x) > 0.0).count(),
                    worse: d.iter().filter(|&&x| gain(x) < 0.0).count(),
                    ties: d.iter().filter(|&&x| x == 0.0).count(),
                    difference: Spread::of(d),
                }
            })
            .collect();
        let count =
            |f: fn(bool, bool) -> bool| pairs().filter(|(p, h)| f(p.breach, h.breach)).count();
        Self {
            figures,
            breaches: Breaches {
                both: count(|p, h| p && h),
                only_ppo: count(|p, h| p && !h),
                only_heuristic: count(|p, h| !p && h),
                neither: count(|p, h| !p && !h),
            },
        }
    }
}

/// `{"heuristic": ..., "paired": ..., "ppo": ...}` with sorted keys.
pub fn eval_json(
    ppo: &PolicyFigures,
    heuristic: &PolicyFigures,
    paired: &Comparison,
) -> serde_json::Value {
    let mut m = BTreeMap::new();
    m.insert(
        "heuristic",
        serde_json::to_value(heuristic).expect("serialisable"),
    );
    m.insert(
        "paired",
        serde_json::to_value(paired).expect("serialisable"),
    );
    m.insert("ppo", serde_json::to_value(ppo).expect("serialisable"));
    serde_json::to_value(m).expect("serialisable")
}

/// A plain-text table of both policies' means and medians, then the paired differences.
pub fn table(ppo: &PolicyFigures, heuristic: &PolicyFigures, paired: &Comparison) -> String {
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
    s += &format!(
        "{:<24} {:>12.1} {:>12.1}   (runs not fused: {} / {})\n",
        "median fusion time (s)",
        ppo.fusion_time_s.median,
        heuristic.fusion_time_s.median,
        ppo.runs_without_fusion,
        heuristic.runs_without_fusion
    );
    s += &format!(
        "\npaired over {} seeds (ppo - heuristic)\n{:<24} {:>12} {:>24} {:>20}\n",
        ppo.seeds.len(),
        "metric",
        "mean diff",
        "95 % interval",
        "ppo better/worse/tie"
    );
    for p in &paired.figures {
        let d = &p.difference;
        s += &format!(
            "{:<24} {:>12.4} {:>24} {:>20}\n",
            p.metric,
            d.mean,
            format!("[{:.4}, {:.4}]", d.ci95[0], d.ci95[1]),
            format!("{}/{}/{}", p.better, p.worse, p.ties)
        );
    }
    let b = &paired.breaches;
    s += &format!(
        "{:<24} both {}, only ppo {}, only heuristic {}, neither {}\n",
        "r_safe breaches by seed", b.both, b.only_ppo, b.only_heuristic, b.neither
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(seed: u64, risk: f64, path: f64, breach: bool) -> RunFigures {
        RunFigures {
            seed,
            counterpoint_accuracy: 1.0,
            min_parent_distance_m: 4.0,
            mean_parent_sinr: 1.0,
            energy: 10.0,
            path_length_m: path,
            risk,
            breach,
            fission: true,
            fission_time_s: Some(34.0),
            fusion_time_s: seed.is_multiple_of(2).then_some(60.0 + seed as f64),
        }
    }

    #[test]
    fn the_paired_comparison_is_seed_by_seed_with_the_metric_direction() {
        let ppo: Vec<_> = (0..10)
            .map(|s| run(s, 0.1, 30.0 + s as f64, s == 3))
            .collect();
        let heur: Vec<_> = (0..10)
            .map(|s| run(s, 0.2 + 0.01 * s as f64, 35.0, s >= 8))
            .collect();
        let c = Comparison::of(&ppo, &heur);
        let get = |m: &str| c.figures.iter().find(|p| p.metric == m).unwrap();
        let risk = get("risk");
        assert!(
            (risk.difference.mean + 0.145).abs() < 1e-9,
            "{:?}",
            risk.difference
        );
        assert!(
            risk.difference.ci95[1] < 0.0,
            "lower risk on every seed is significant"
        );
        assert_eq!((risk.better, risk.worse, risk.ties), (10, 0, 0));
        // Path 30..39 against 35: shorter on 5 seeds, longer on 4, equal on 1.
        let path = get("path_length_m");
        assert_eq!((path.better, path.worse, path.ties), (5, 4, 1));
        assert_eq!(get("energy").ties, 10);
        assert_eq!(
            c.breaches,
            Breaches {
                both: 0,
                only_ppo: 1,
                only_heuristic: 2,
                neither: 7
            }
        );
        // Fusion times over the runs that fused (the even seeds: 60, 62, ..., 68), the others counted apart.
        let pf = PolicyFigures::of(&ppo);
        assert_eq!(pf.fusion_time_s.n, 5);
        assert_eq!(pf.fusion_time_s.median, 64.0);
        assert_eq!(pf.runs_without_fusion, 5);
        let t = table(&PolicyFigures::of(&ppo), &PolicyFigures::of(&heur), &c);
        assert!(
            t.contains("10/0/0") && t.contains("only heuristic 2"),
            "{t}"
        );
        let j = eval_json(&PolicyFigures::of(&ppo), &PolicyFigures::of(&heur), &c);
        assert_eq!(j["paired"]["figures"][5]["metric"], "risk");
    }

    #[test]
    #[should_panic(expected = "same seeds")]
    fn runs_on_different_seeds_are_not_paired() {
        Comparison::of(&[run(0, 0.1, 1.0, false)], &[run(1, 0.1, 1.0, false)]);
    }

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
