//! Several seeds of one run: which seeds, the metrics they share, each metric's spread over them.

use anyhow::Result;

/// `--seeds N`: the seeds to fly, from `--seed` (or the scenario's own) on; an error for N = 0.
pub fn seed_list(first: Option<u64>, scenario: &str, n: u64) -> Result<Vec<u64>> {
    if n == 0 {
        anyhow::bail!("--seeds 0: fly at least one seed (--seeds 1 or more)");
    }
    let first = match first {
        Some(s) => s,
        None => swarm::load(scenario, None)?.config().seed,
    };
    Ok((first..first + n).collect())
}

/// The numeric metrics a run of `scenario` writes (`swarm::output::metric_names`), with camera perception's
/// `detection.<key>` figures when `detection`: what acceptance checks and spreads may name.
pub fn metric_names(scenario: &dyn swarm::Scenario, detection: bool) -> Vec<String> {
    let mut names = swarm::output::metric_names(scenario);
    if detection {
        names.extend(
            perception::DETECTION_METRICS
                .iter()
                .map(|k| format!("detection.{k}")),
        );
    }
    names
}

/// Each metric's spread over `runs` (their `metrics.json`).
pub fn spreads_json(
    scenario: &dyn swarm::Scenario,
    runs: &[serde_json::Value],
) -> serde_json::Value {
    let detection = runs.iter().any(|m| m.get("detection").is_some());
    serde_json::to_value(verdict::metric_spreads(
        runs,
        &metric_names(scenario, detection),
    ))
    .expect("serialisable")
}
