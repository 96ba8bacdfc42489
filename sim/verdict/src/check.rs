//! One acceptance check (`metric = "op value"`) and the set of them read from an `[expect]` table.

use std::fmt;
use std::path::Path;

use serde::Serialize;
use serde_json::Value;

use crate::error::VerdictError;

/// The share of seeds a check must pass on unless its table says otherwise (`rate = ...`). With one seed that
/// is the one run; with 20, 19 of them.
pub const DEFAULT_RATE: f64 = 0.95;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Op {
    #[serde(rename = "==")]
    Eq,
    #[serde(rename = "!=")]
    Ne,
    #[serde(rename = "<=")]
    Le,
    #[serde(rename = ">=")]
    Ge,
    #[serde(rename = "<")]
    Lt,
    #[serde(rename = ">")]
    Gt,
}

impl Op {
    /// Longest first, so `<=` is not read as `<`.
    const ALL: [(&'static str, Op); 6] = [
        ("==", Op::Eq),
        ("!=", Op::Ne),
        ("<=", Op::Le),
        (">=", Op::Ge),
        ("<", Op::Lt),
        (">", Op::Gt),
    ];

    pub fn holds(self, a: f64, b: f64) -> bool {
        match self {
            Op::Eq => a == b,
            Op::Ne => a != b,
            Op::Le => a <= b,
            Op::Ge => a >= b,
            Op::Lt => a < b,
            Op::Gt => a > b,
        }
    }

    pub fn symbol(self) -> &'static str {
        Self::ALL
            .iter()
            .find(|(_, o)| *o == self)
            .expect("listed")
            .0
    }
}

/// The right-hand side: a number, or another metric of the same run (`>= protected_radius_m`).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Rhs {
    Number(f64),
    Metric(String),
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Check {
    pub metric: String,
    pub op: Op,
    pub rhs: Rhs,
    /// The share of seeds (0 < rate <= 1) that must pass for the check to pass.
    pub rate: f64,
}

impl fmt::Display for Check {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let rhs = match &self.rhs {
            Rhs::Number(x) => x.to_string(),
            Rhs::Metric(m) => m.clone(),
        };
        write!(f, "{} {} {}", self.metric, self.op.symbol(), rhs)
    }
}

/// A metric of a run's `metrics.json` by name (`a.b` reaches into an object, as `detection.recall`): a number,
/// a boolean as 0/1, and `None` for null or absent (an unset fission or fusion time: it never happened).
pub fn metric_value(metrics: &Value, name: &str) -> Option<f64> {
    let mut v = metrics;
    for part in name.split('.') {
        v = v.get(part)?;
    }
    match v {
        Value::Number(n) => n.as_f64(),
        Value::Bool(b) => Some(f64::from(u8::from(*b))),
        _ => None,
    }
}

impl Check {
    /// Whether `metrics` pass; the left value and the right one as they were (None: the metric was unset, which
    /// fails every comparison).
    pub fn evaluate(&self, metrics: &Value) -> (bool, Option<f64>, Option<f64>) {
        let a = metric_value(metrics, &self.metric);
        let b = match &self.rhs {
            Rhs::Number(x) => Some(*x),
            Rhs::Metric(m) => metric_value(metrics, m),
        };
        let pass = matches!((a, b), (Some(a), Some(b)) if self.op.holds(a, b));
        (pass, a, b)
    }

    fn parse(metric: &str, value: &toml::Value, known: &[String]) -> Result<Self, VerdictError> {
        let malformed = |expr: &str, why: &str| VerdictError::Malformed {
            check: metric.to_string(),
            expr: expr.to_string(),
            why: why.to_string(),
        };
        let unknown = |name: &str| VerdictError::UnknownMetric {
            check: metric.to_string(),
            metric: name.to_string(),
            known: known.join(", "),
        };
        let (expr, rate) = match value {
            toml::Value::String(s) => (s.clone(), DEFAULT_RATE),
            toml::Value::Table(t) => {
                let expr = t
                    .get("check")
                    .and_then(toml::Value::as_str)
                    .ok_or_else(|| {
                        malformed(&value.to_string(), "the table has no `check = \"...\"`")
                    })?;
                let rate = match t.get("rate") {
                    None => DEFAULT_RATE,
                    Some(r) => r
                        .as_float()
                        .or_else(|| r.as_integer().map(|i| i as f64))
                        .ok_or_else(|| malformed(&value.to_string(), "`rate` is not a number"))?,
                };
                if let Some(k) = t.keys().find(|k| *k != "check" && *k != "rate") {
                    return Err(malformed(
                        &value.to_string(),
                        &format!("unknown key `{k}` (a check table has `check` and `rate`)"),
                    ));
                }
                (expr.to_string(), rate)
            }
            other => {
                return Err(malformed(
                    &other.to_string(),
                    "a check is a string or a table",
                ));
            }
        };
        if !(rate > 0.0 && rate <= 1.0) {
            return Err(malformed(&expr, "`rate` must be in (0, 1]"));
        }
        if !known.iter().any(|k| k == metric) {
            return Err(unknown(metric));
        }
        let e = expr.trim();
        let (sym, op) = Op::ALL
            .iter()
            .find(|(s, _)| e.starts_with(s))
            .copied()
            .ok_or_else(|| malformed(&expr, "it does not start with ==, !=, <=, >=, < or >"))?;
        let rest = e[sym.len()..].trim();
        if rest.is_empty() {
            return Err(malformed(&expr, "nothing follows the operator"));
        }
        let rhs = match rest.parse::<f64>() {
            Ok(x) if x.is_finite() => Rhs::Number(x),
            Ok(_) => return Err(malformed(&expr, "the number is not finite")),
            Err(_) => {
                if !rest
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '.')
                {
                    return Err(malformed(
                        &expr,
                        "the right side is neither a number nor a metric name",
                    ));
                }
                if !known.iter().any(|k| k == rest) {
                    return Err(unknown(rest));
                }
                Rhs::Metric(rest.to_string())
            }
        };
        Ok(Check {
            metric: metric.to_string(),
            op,
            rhs,
            rate,
        })
    }
}

/// The checks of one validation, in the table's (sorted) order.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Checks(pub Vec<Check>);

impl Checks {
    /// Parse an `[expect]` table (`metric = "op value"` or `metric = { check = "op value", rate = 0.95 }`);
    /// every metric named must be in `known`.
    pub fn parse(table: &toml::Table, known: &[String]) -> Result<Self, VerdictError> {
        let mut v: Vec<Check> = table
            .iter()
            .map(|(k, x)| Check::parse(k, x, known))
            .collect::<Result<_, _>>()?;
        v.sort_by(|a, b| a.metric.cmp(&b.metric));
        Ok(Self(v))
    }

    /// The `[expect]` table of a TOML file (`--expect FILE`): its `[expect]` table, or its top level when it has
    /// none.
    pub fn read_table(path: &Path) -> Result<toml::Table, VerdictError> {
        let err = |message: String| VerdictError::File {
            path: path.to_path_buf(),
            message,
        };
        let text =
            std::fs::read_to_string(path).map_err(|e| err(format!("cannot read it: {e}")))?;
        let mut t: toml::Table = toml::from_str(&text).map_err(|e| err(e.to_string()))?;
        Ok(match t.remove("expect") {
            Some(toml::Value::Table(e)) => e,
            Some(_) => return Err(err("`expect` is not a table".into())),
            None => t,
        })
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn known() -> Vec<String> {
        [
            "collisions",
            "fusion_time_s",
            "min_parent_distance_m",
            "protected_radius_m",
            "detection.recall",
        ]
        .map(String::from)
        .to_vec()
    }

    fn table(s: &str) -> toml::Table {
        toml::from_str(s).unwrap()
    }

    #[test]
    fn parses_numbers_metrics_and_rates() {
        let c = Checks::parse(
            &table(
                "collisions = \"== 0\"\nmin_parent_distance_m = \">= protected_radius_m\"\n\
                 fusion_time_s = { check = \"<= 120\", rate = 0.8 }",
            ),
            &known(),
        )
        .unwrap();
        assert_eq!(c.0.len(), 3);
        assert_eq!(c.0[0].to_string(), "collisions == 0");
        assert_eq!(c.0[0].rate, DEFAULT_RATE);
        assert_eq!(c.0[1].to_string(), "fusion_time_s <= 120");
        assert_eq!(c.0[1].rate, 0.8);
        assert_eq!(c.0[2].rhs, Rhs::Metric("protected_radius_m".into()));
        let m = serde_json::json!({"collisions": 0, "fusion_time_s": null, "min_parent_distance_m": 2.5,
                                   "protected_radius_m": 3.0, "detection": {"recall": 0.9}});
        assert_eq!(c.0[0].evaluate(&m), (true, Some(0.0), Some(0.0)));
        // An unset fusion time (the swarm never fused) fails.
        assert!(!c.0[1].evaluate(&m).0);
        assert_eq!(c.0[2].evaluate(&m), (false, Some(2.5), Some(3.0)));
        assert_eq!(metric_value(&m, "detection.recall"), Some(0.9));
    }

    #[test]
    fn errors_name_the_check_and_list_the_metrics() {
        let e = Checks::parse(&table("colisions = \"== 0\""), &known())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("colisions") && e.contains("collisions, fusion_time_s"),
            "{e}"
        );
        let e = Checks::parse(&table("collisions = \"= 0\""), &known())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`collisions`") && e.contains("does not start with"),
            "{e}"
        );
        let e = Checks::parse(&table("collisions = \">= r_saf\""), &known())
            .unwrap_err()
            .to_string();
        assert!(e.contains("r_saf") && e.contains("is not a metric"), "{e}");
        for bad in [
            "collisions = \"<=\"",
            "collisions = 3",
            "collisions = { check = \"== 0\", rate = 2 }",
            "collisions = { chek = \"== 0\" }",
            "collisions = \">= 1e999\"",
        ] {
            assert!(Checks::parse(&table(bad), &known()).is_err(), "{bad}");
        }
    }
}
