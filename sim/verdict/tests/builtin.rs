//! The built-in scenarios' own acceptance checks against their runs.

use std::sync::Arc;

use verdict::{Checks, RunGroup, Verdict};

fn verdict_of(name: &str, seed: u64) -> Verdict {
    let s = swarm::load(name, Some(seed)).unwrap();
    let r = swarm::run_scenario(
        s.as_ref(),
        Arc::new(site::GroundPlane::default()),
        None,
        |_, _, _| {},
    );
    let metrics = swarm::output::summary_json(s.as_ref(), &r);
    let checks = Checks::parse(
        &swarm::expectations(name).unwrap(),
        &swarm::output::metric_names(s.as_ref()),
    )
    .unwrap();
    assert!(checks.0.len() >= 5, "{name} ships its checks");
    Verdict::evaluate(
        &checks,
        &[RunGroup {
            name: name.into(),
            seeds: vec![(seed, metrics)],
        }],
    )
}

/// fission_fusion passes the paper's outcome on its default seed (ground truth): no collision, the parent never
/// reached, fission and fusion within 120 s, the swarm re-formed, every disturbance countered.
#[test]
fn fission_fusion_meets_its_expectations_on_its_default_seed() {
    let v = verdict_of("fission_fusion", 0);
    assert!(v.passed, "{}", v.table());
}

/// A broken run fails: the same checks over a run whose parent is reached (sub-swarms disabled).
#[test]
fn a_run_without_fission_fails_the_checks() {
    let s = swarm::load("fission_fusion", Some(0)).unwrap();
    let mut o = toml::Table::new();
    o.insert("fission.enabled".into(), toml::Value::Boolean(false));
    let s = swarm::with_overrides(s, o).unwrap();
    let r = swarm::run_scenario(
        s.as_ref(),
        Arc::new(site::GroundPlane::default()),
        None,
        |_, _, _| {},
    );
    let checks = Checks::parse(
        &swarm::expectations("fission_fusion").unwrap(),
        &swarm::output::metric_names(s.as_ref()),
    )
    .unwrap();
    let v = Verdict::evaluate(
        &checks,
        &[RunGroup {
            name: "no_fission".into(),
            seeds: vec![(0, swarm::output::summary_json(s.as_ref(), &r))],
        }],
    );
    assert!(!v.passed);
    let failed: Vec<&str> = v
        .results
        .iter()
        .filter(|r| !r.passed)
        .map(|r| r.metric.as_str())
        .collect();
    assert!(failed.contains(&"fission_time_s"), "{}", v.table());
}
