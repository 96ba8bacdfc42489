//! Checks evaluated over runs: every check on every seed of every run, a pass rate per (run, check), the verdict.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::Serialize;
use serde_json::Value;
use swarm::stats::Spread;

use crate::check::{Check, Checks, metric_value};

/// One run of a validation (ground truth, a camera condition, a channel) over its seeds: each seed's
/// `metrics.json`.
#[derive(Debug, Clone)]
pub struct RunGroup {
    pub name: String,
    pub seeds: Vec<(u64, Value)>,
}

#[derive(Debug, Clone, Serialize)]
pub struct SeedOutcome {
    pub seed: u64,
    pub passed: bool,
    /// The metric's value (None: unset in that run).
    pub value: Option<f64>,
    /// What it was compared with (the number, or the other metric's value).
    pub bound: Option<f64>,
}

/// One check on one run over all its seeds.
#[derive(Debug, Clone, Serialize)]
pub struct CheckResult {
    pub run: String,
    pub check: String,
    pub metric: String,
    /// The share of seeds required to pass.
    pub rate: f64,
    pub seeds: usize,
    pub passed_seeds: usize,
    pub pass_rate: f64,
    pub passed: bool,
    pub outcomes: Vec<SeedOutcome>,
}

impl CheckResult {
    fn of(check: &Check, run: &RunGroup) -> Self {
        let outcomes: Vec<SeedOutcome> = run
            .seeds
            .iter()
            .map(|(seed, m)| {
                let (passed, value, bound) = check.evaluate(m);
                SeedOutcome {
                    seed: *seed,
                    passed,
                    value,
                    bound,
                }
            })
            .collect();
        let seeds = outcomes.len();
        let passed_seeds = outcomes.iter().filter(|o| o.passed).count();
        // At least ceil(rate * seeds) seeds (the epsilon keeps 0.95 * 20 = 19 from rounding up to 20).
        let needed = ((check.rate * seeds as f64) - 1e-9).ceil().max(1.0) as usize;
        Self {
            run: run.name.clone(),
            check: check.to_string(),
            metric: check.metric.clone(),
            rate: check.rate,
            seeds,
            passed_seeds,
            pass_rate: if seeds == 0 {
                0.0
            } else {
                passed_seeds as f64 / seeds as f64
            },
            passed: seeds > 0 && passed_seeds >= needed,
            outcomes,
        }
    }

    /// What failed, in words: the failing seeds and their values.
    pub fn message(&self) -> String {
        let fmt = |v: Option<f64>| v.map_or("unset".to_string(), |x| format!("{x:.4}"));
        let failing: Vec<String> = self
            .outcomes
            .iter()
            .filter(|o| !o.passed)
            .take(10)
            .map(|o| format!("seed {}: {} (bound {})", o.seed, fmt(o.value), fmt(o.bound)))
            .collect();
        let more = self.seeds - self.passed_seeds;
        format!(
            "{} passed on {} of {} seeds ({:.0} %, needs {:.0} %){}{}",
            self.check,
            self.passed_seeds,
            self.seeds,
            100.0 * self.pass_rate,
            100.0 * self.rate,
            if failing.is_empty() {
                String::new()
            } else {
                format!("; failing {}", failing.join(", "))
            },
            if more > failing.len() {
                format!(" and {} more", more - failing.len())
            } else {
                String::new()
            }
        )
    }
}

/// Every check on every run.
#[derive(Debug, Clone, Serialize)]
pub struct Verdict {
    /// PASS when every (run, check) passed; FAIL otherwise; PASS with no checks.
    pub verdict: &'static str,
    pub passed: bool,
    pub checks: usize,
    pub failed: usize,
    pub results: Vec<CheckResult>,
}

impl Verdict {
    pub fn evaluate(checks: &Checks, runs: &[RunGroup]) -> Self {
        let results: Vec<CheckResult> = runs
            .iter()
            .flat_map(|r| checks.0.iter().map(move |c| CheckResult::of(c, r)))
            .collect();
        let failed = results.iter().filter(|r| !r.passed).count();
        Self {
            verdict: if failed == 0 { "PASS" } else { "FAIL" },
            passed: failed == 0,
            checks: results.len(),
            failed,
            results,
        }
    }

    /// The PASS/FAIL table as text, one row per (run, check).
    pub fn table(&self) -> String {
        // Column widths: the longest entry or the heading.
        let width = |f: fn(&CheckResult) -> usize, head: &str| {
            self.results
                .iter()
                .map(f)
                .chain([head.len()])
                .max()
                .unwrap_or(0)
        };
        let w = width(|r| r.run.len(), "run");
        let c = width(|r| r.check.len(), "check");
        let mut s = format!(
            "{:<4}  {:<w$}  {:<c$}  {:>11}  values\n",
            "", "run", "check", "seeds"
        );
        for r in &self.results {
            let values: Vec<String> = r
                .outcomes
                .iter()
                .take(4)
                .map(|o| o.value.map_or("unset".into(), |x| format!("{x:.3}")))
                .collect();
            let _ = writeln!(
                s,
                "{:<4}  {:<w$}  {:<c$}  {:>5}/{:<5}  {}{}",
                if r.passed { "PASS" } else { "FAIL" },
                r.run,
                r.check,
                r.passed_seeds,
                r.seeds,
                values.join(" "),
                if r.outcomes.len() > 4 { " ..." } else { "" }
            );
        }
        let _ = writeln!(
            s,
            "verdict: {} ({} of {} checks failed)",
            self.verdict, self.failed, self.checks
        );
        s
    }
}

/// Each named metric over runs (seeds): its spread over the runs where it is set, and how many left it unset
/// (as `unset`), sorted by name.
pub fn metric_spreads(runs: &[Value], names: &[String]) -> BTreeMap<String, Value> {
    names
        .iter()
        .map(|name| {
            let values: Vec<f64> = runs.iter().filter_map(|m| metric_value(m, name)).collect();
            let unset = runs.len() - values.len();
            let mut v = serde_json::to_value(Spread::of(values)).expect("serialisable");
            v.as_object_mut()
                .expect("struct")
                .insert("unset".into(), unset.into());
            (name.clone(), v)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn checks(s: &str) -> Checks {
        let known: Vec<String> = ["collisions", "fusion_time_s"].map(String::from).to_vec();
        Checks::parse(&toml::from_str(s).unwrap(), &known).unwrap()
    }

    #[test]
    fn pass_rates_over_seeds() {
        let c = checks("collisions = \"== 0\"\nfusion_time_s = { check = \"<= 120\", rate = 0.5 }");
        let seeds: Vec<(u64, Value)> = (0..20)
            .map(|s| {
                (
                    s,
                    serde_json::json!({"collisions": u64::from(s == 7), "fusion_time_s": if s % 2 == 0 { Value::from(90.0) } else { Value::Null }}),
                )
            })
            .collect();
        let v = Verdict::evaluate(
            &c,
            &[RunGroup {
                name: "gt".into(),
                seeds: seeds.clone(),
            }],
        );
        // 19 of 20 clean: 95 % passes; half fused: 50 % passes.
        assert!(v.passed, "{}", v.table());
        let mut worse = seeds;
        worse[3].1["collisions"] = 2.into();
        let v = Verdict::evaluate(
            &c,
            &[RunGroup {
                name: "gt".into(),
                seeds: worse,
            }],
        );
        assert!(!v.passed);
        assert_eq!(v.failed, 1);
        let r = &v.results[0];
        assert_eq!((r.passed_seeds, r.seeds), (18, 20));
        assert!(r.message().contains("seed 3: 2.0000"), "{}", r.message());
        assert!(
            v.table().contains("FAIL  gt   collisions == 0"),
            "{}",
            v.table()
        );
    }

    #[test]
    fn spreads_count_unset_values() {
        let runs = [
            serde_json::json!({"fusion_time_s": 90.0}),
            serde_json::json!({"fusion_time_s": null}),
        ];
        let s = metric_spreads(&runs, &["fusion_time_s".to_string()]);
        assert_eq!(s["fusion_time_s"]["n"], 1);
        assert_eq!(s["fusion_time_s"]["unset"], 1);
        assert_eq!(s["fusion_time_s"]["mean"], 90.0);
    }
}
