//! Built-in scenarios, one file each; their registry, and TOML scenario files that name a built-in `base` and
//! override any config field.

pub mod fission_fusion;
pub mod sea_reconnaissance;

use std::path::Path;

use serde::Deserialize;

use crate::config::SimConfig;
use crate::error::SimError;
use crate::scenario::Scenario;
use fission_fusion::FissionFusion;
use sea_reconnaissance::SeaReconnaissance;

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
    /// Acceptance checks over the run's metrics (the `verdict` crate reads them; see [`expectations`]).
    #[serde(default)]
    expect: toml::Table,
    #[serde(flatten)]
    overrides: toml::Table,
    /// The base's config with `overrides` merged and validated (set by [`scenario_file`]).
    #[serde(skip)]
    config: Option<SimConfig>,
}

/// A scenario file named by `name_or_path` (a `.toml` path or an existing file), read and parsed; `None` for a
/// built-in's name.
fn scenario_file(name_or_path: &str) -> Result<Option<ScenarioFile>, SimError> {
    let path = Path::new(name_or_path);
    if !(path.extension().is_some_and(|e| e == "toml") || path.is_file()) {
        return Ok(None);
    }
    let err = |message: String| SimError::ScenarioFile {
        path: path.to_path_buf(),
        message,
    };
    let text = std::fs::read_to_string(path).map_err(|e| err(format!("cannot read it: {e}")))?;
    let mut file: ScenarioFile = toml::from_str(&text).map_err(|e| err(e.to_string()))?;
    // Merge: the base scenario's config, then the file's tables on top.
    let base = builtin(&file.base, None).map_err(|e| err(e.to_string()))?;
    let mut merged = toml::Table::try_from(base.config()).map_err(|e| err(e.to_string()))?;
    merge(&mut merged, std::mem::take(&mut file.overrides));
    let cfg: SimConfig = merged
        .try_into()
        .map_err(|e: toml::de::Error| err(e.to_string()))?;
    cfg.validate().map_err(|e| err(e.to_string()))?;
    file.config = Some(cfg);
    Ok(Some(file))
}

/// Load a built-in by name, or a TOML file: `base = "fission_fusion"` plus any `[section] field = value`.
pub fn load(name_or_path: &str, seed: Option<u64>) -> Result<Box<dyn Scenario>, SimError> {
    let mut scenario = match scenario_file(name_or_path)? {
        Some(file) => builtin(&file.base, file.config)?,
        None => builtin(name_or_path, None)?,
    };
    if let Some(seed) = seed {
        let mut cfg = scenario.config().clone();
        cfg.seed = seed;
        scenario = scenario.with_config(cfg);
    }
    Ok(scenario)
}

/// The acceptance checks of a built-in scenario or a scenario file: the built-in's defaults
/// ([`Scenario::expectations`]) with the file's `[expect]` table over them (a check set to `"off"` is dropped).
/// Values are left as written (a string `"op value"` or a table `{ check = "op value", rate = 0.95 }`).
pub fn expectations(name_or_path: &str) -> Result<toml::Table, SimError> {
    let (base, file_expect) = match scenario_file(name_or_path)? {
        Some(file) => (builtin(&file.base, None)?, file.expect),
        None => (builtin(name_or_path, None)?, toml::Table::new()),
    };
    let mut out: toml::Table = base
        .expectations()
        .into_iter()
        .map(|(k, v)| (k.to_string(), toml::Value::String(v.to_string())))
        .collect();
    merge_expectations(&mut out, file_expect);
    Ok(out)
}

/// `over`'s checks replace `base`'s of the same metric; `"off"` removes one.
pub fn merge_expectations(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        if v.as_str().is_some_and(|s| s.trim() == "off") {
            base.remove(&k);
        } else {
            base.insert(k, v);
        }
    }
}

/// `scenario` with `overrides` (`{section: {field: value}}`, or dotted keys `"section.field"`) merged over its
/// config, as a scenario file's tables are: an unknown field or a value out of range is an error naming it.
pub fn with_overrides(
    scenario: Box<dyn Scenario>,
    overrides: toml::Table,
) -> Result<Box<dyn Scenario>, SimError> {
    if overrides.is_empty() {
        return Ok(scenario);
    }
    let err = |message: String| SimError::Overrides { message };
    let mut nested = toml::Table::new();
    for (k, v) in overrides {
        let mut parts: Vec<&str> = k.split('.').collect();
        let last = parts.pop().expect("split yields one part");
        let mut table = toml::Table::new();
        table.insert(last.to_string(), v);
        for p in parts.into_iter().rev() {
            let mut outer = toml::Table::new();
            outer.insert(p.to_string(), toml::Value::Table(table));
            table = outer;
        }
        merge(&mut nested, table);
    }
    let mut merged = toml::Table::try_from(scenario.config()).map_err(|e| err(e.to_string()))?;
    merge(&mut merged, nested);
    let cfg: SimConfig = merged
        .try_into()
        .map_err(|e: toml::de::Error| err(e.to_string()))?;
    cfg.validate().map_err(|e| err(e.to_string()))?;
    Ok(scenario.with_config(cfg))
}

fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            // `duration = 30` for a real-valued field: the integer is meant as that number.
            (Some(toml::Value::Float(_)), toml::Value::Integer(i)) => {
                base.insert(k, toml::Value::Float(i as f64));
            }
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_merge_nested_and_dotted_and_name_unknown_fields() {
        let s = builtin("fission_fusion", None).unwrap();
        let mut o = toml::Table::new();
        o.insert("world.n_uavs".into(), toml::Value::Integer(12));
        let mut t = toml::Table::new();
        t.insert("duration".into(), toml::Value::Float(30.0));
        o.insert("time".into(), toml::Value::Table(t));
        let s = with_overrides(s, o).unwrap();
        assert_eq!(s.config().world.n_uavs, 12);
        assert_eq!(s.config().time.duration, 30.0);
        let mut bad = toml::Table::new();
        bad.insert("world.n_uav".into(), toml::Value::Integer(3));
        let e = with_overrides(s, bad).err().unwrap().to_string();
        assert!(e.contains("n_uav"), "{e}");
    }
}
