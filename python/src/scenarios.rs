//! Scenarios from Python: the built-ins, resolved configs, the fields a sweep may vary, the metrics, the acceptance checks and a metric's spread.

use crate::common::*;
use pyo3::prelude::*;

/// The built-in scenarios.
#[pyfunction]
pub(crate) fn builtin_scenarios() -> Vec<&'static str> {
    swarm::BUILTIN.to_vec()
}

/// The resolved config of a scenario (with overrides) as JSON text.
#[pyfunction]
#[pyo3(signature = (scenario, config=None))]
pub(crate) fn scenario_config(scenario: &str, config: Option<&str>) -> PyResult<String> {
    let s = self::scenario(scenario, config)?;
    serde_json::to_string(s.config()).map_err(value_error)
}

/// The config fields of a scenario as dotted paths (`fission.n_sub`, ...), sorted: what sweeps may vary.
#[pyfunction]
pub(crate) fn config_fields(scenario: &str) -> PyResult<Vec<String>> {
    fn walk(prefix: &str, t: &toml::Table, out: &mut Vec<String>) {
        for (k, v) in t {
            let path = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match v {
                toml::Value::Table(inner) => walk(&path, inner, out),
                _ => out.push(path),
            }
        }
    }
    let s = self::scenario(scenario, None)?;
    let t = toml::Table::try_from(s.config()).map_err(value_error)?;
    let mut out = Vec::new();
    walk("", &t, &mut out);
    out.sort();
    Ok(out)
}

/// The numeric metrics a run of `scenario` writes (`metrics.json`), sorted.
#[pyfunction]
pub(crate) fn metric_names(scenario: &str) -> PyResult<Vec<String>> {
    Ok(swarm::output::metric_names(
        self::scenario(scenario, None)?.as_ref(),
    ))
}

/// The acceptance checks of `scenario` (its `[expect]` over the built-in's) with `expect` (a JSON table) over
/// them, evaluated over `runs` (JSON list of `[seed, metrics]`): the verdict as JSON text (`verdict` crate).
#[pyfunction]
#[pyo3(signature = (scenario, runs, expect=None, name="runs"))]
pub(crate) fn evaluate_checks(
    scenario: &str,
    runs: &str,
    expect: Option<&str>,
    name: &str,
) -> PyResult<String> {
    let mut table = swarm::expectations(scenario).map_err(value_error)?;
    if let Some(e) = expect {
        swarm::merge_expectations(&mut table, overrides(Some(e))?);
    }
    let known = swarm::output::metric_names(self::scenario(scenario, None)?.as_ref());
    let checks = verdict::Checks::parse(&table, &known).map_err(value_error)?;
    let seeds: Vec<(u64, serde_json::Value)> = serde_json::from_str(runs).map_err(value_error)?;
    let v = verdict::Verdict::evaluate(
        &checks,
        &[verdict::RunGroup {
            name: name.to_string(),
            seeds,
        }],
    );
    serde_json::to_string(&v).map_err(value_error)
}

/// A metric's spread over runs (`swarm::stats::Spread`: n, mean, std, ci95, median, min, max, values) as JSON.
#[pyfunction]
pub(crate) fn spread(values: Vec<f64>) -> PyResult<String> {
    serde_json::to_string(&swarm::stats::Spread::of(values)).map_err(value_error)
}
