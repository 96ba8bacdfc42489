//! The book's generated reference pages (`docs/src/reference/cli.md`, `config.md`), made from the code so they cannot
//! drift: the command line from the clap definitions ([`crate::cli`]), every config field from its serde struct's
//! JSON Schema (schemars: the doc comment, the default, the type and the allowed values). `tests/reference.rs`
//! fails when the committed pages differ from these (`SWARMTWIN_UPDATE_REFERENCE=1` rewrites them).

use clap::CommandFactory;
use serde_json::Value;

/// Every command and flag, as markdown (clap-markdown over [`crate::cli::Cli`]).
pub fn cli_markdown() -> String {
    let body = clap_markdown::help_markdown_command(&crate::cli::Cli::command());
    format!(
        "<!-- Generated from src/cli.rs by swarmtwin::reference::cli_markdown; do not edit (tests/reference.rs). -->\n\n{}\n",
        body.trim_end()
    )
}

/// One config file's root: its title, where it is read, and its schema.
pub struct ConfigRoot {
    pub title: &'static str,
    pub used_by: &'static str,
    pub schema: Value,
    /// The allowed range of each field its validation checks (dotted path, range as the check's error states it);
    /// empty where the root's checks do not state them this way.
    pub ranges: Vec<(String, String)>,
}

/// The config files a user writes, each with its schema.
pub fn config_roots() -> Vec<ConfigRoot> {
    fn schema<T: schemars::JsonSchema>() -> Value {
        schemars::schema_for!(T).to_value()
    }
    vec![
        ConfigRoot {
            title: "Scenario (`simulate`, `validate`, `sweep`, `serve`, the Python package)",
            used_by: "A scenario file (`base = \"fission_fusion\"`, then any of these tables, and `[expect]`: see \
                      [Validate a swarm](../how-to/validate.md)), `--config` overrides, a sweep's grid keys.",
            schema: schema::<swarm::config::SimConfig>(),
            ranges: swarm::config::SimConfig::allowed_ranges(),
        },
        ConfigRoot {
            title: "Splat training (`train --config FILE.toml`)",
            used_by: "`swarmtwin train SITE --config FILE.toml` (flags given explicitly win); the resolved table is \
                      `config` in `train.json`.",
            schema: schema::<splat_train::TrainConfig>(),
            ranges: splat_train::TrainConfig::allowed_ranges(),
        },
        ConfigRoot {
            title: "PPO (`train-policy --config FILE.toml`)",
            used_by: "`swarmtwin train-policy --config FILE.toml`: these fields at the top level, the confrontation \
                      environment in `[env]` (also the Gymnasium env's keyword arguments).",
            schema: schema::<policy::PpoConfig>(),
            ranges: policy::PpoConfig::allowed_ranges(),
        },
        ConfigRoot {
            title: "Labelled dataset (`dataset --config FILE.toml`)",
            used_by: "`swarmtwin dataset SITE -o OUT --config FILE.toml` (flags win); the resolved options are \
                      `dataset.toml` in the output.",
            schema: schema::<perception::dataset::DatasetOptions>(),
            ranges: perception::dataset::DatasetOptions::allowed_ranges(),
        },
        ConfigRoot {
            title: "Detector training (`train-detector --config FILE.toml`)",
            used_by: "`swarmtwin train-detector DATASET -o DET_DIR --config FILE.toml` (flags win); the resolved \
                      config is `det.toml` in the detector folder and `config` in `det.json`.",
            schema: schema::<detnet::TrainConfig>(),
            ranges: detnet::TrainConfig::allowed_ranges(),
        },
    ]
}

/// Every config field of every root, as markdown: a section per TOML table, a row per field.
pub fn config_markdown() -> String {
    let mut out = String::from(
        "<!-- Generated from the config structs' doc comments by swarmtwin::reference::config_markdown; do not edit \
         (tests/reference.rs). -->\n\n# Configuration\n\nEvery field of every config file, with its doc comment, \
         type and default (the paper's value where the swarm model has one). Units are in each field's name or \
         its description. The allowed ranges are checked when a config is read: a value out of range exits 2 \
         naming the field and its range.\n",
    );
    for root in config_roots() {
        out.push_str(&format!("\n## {}\n\n{}\n", root.title, root.used_by));
        let with_ranges = !root.ranges.is_empty();
        if with_ranges {
            out.push_str(
                "\n`allowed`: what reading the config checks, in the words its error uses (from the checks \
                 themselves); `-` where any value of the type goes.\n",
            );
        }
        for (path, rows) in config_tables(&root.schema) {
            if rows.is_empty() {
                continue;
            }
            let heading = if path.is_empty() {
                "top level".to_string()
            } else {
                format!("`[{path}]`")
            };
            if with_ranges {
                out.push_str(&format!(
                    "\n### {heading}\n\n| field | type | default | allowed | description |\n|---|---|---|---|---|\n"
                ));
            } else {
                out.push_str(&format!(
                    "\n### {heading}\n\n| field | type | default | description |\n|---|---|---|---|\n"
                ));
            }
            for r in rows {
                if with_ranges {
                    let full = field_path(&path, &r.name);
                    let allowed: Vec<&str> = root
                        .ranges
                        .iter()
                        .filter(|(f, _)| *f == full)
                        .map(|(_, a)| a.as_str())
                        .collect();
                    let allowed = if allowed.is_empty() {
                        "-".to_string()
                    } else {
                        allowed.join("; ")
                    };
                    out.push_str(&format!(
                        "| `{}` | {} | {} | {} | {} |\n",
                        r.name,
                        cell(&r.kind),
                        cell(&r.default),
                        cell(&allowed),
                        cell(&r.description)
                    ));
                } else {
                    out.push_str(&format!(
                        "| `{}` | {} | {} | {} |\n",
                        r.name,
                        cell(&r.kind),
                        cell(&r.default),
                        cell(&r.description)
                    ));
                }
            }
        }
    }
    out
}

/// A field's dotted path: `table.name` (`name` at the top level).
pub fn field_path(table: &str, name: &str) -> String {
    if table.is_empty() {
        name.to_string()
    } else {
        format!("{table}.{name}")
    }
}

/// One field of a table.
pub struct FieldRow {
    pub name: String,
    pub kind: String,
    pub default: String,
    pub description: String,
}

/// Every (table path, fields) of a schema, depth first, tables in field order.
pub fn config_tables(schema: &Value) -> Vec<(String, Vec<FieldRow>)> {
    let mut tables = Vec::new();
    collect(schema, schema, "", &mut tables);
    tables
}

fn collect(root: &Value, schema: &Value, path: &str, out: &mut Vec<(String, Vec<FieldRow>)>) {
    let schema = resolve(root, schema);
    let Some(props) = schema.get("properties").and_then(Value::as_object) else {
        return;
    };
    let defaults = schema.get("default");
    let mut rows = Vec::new();
    let mut nested = Vec::new();
    for (name, field) in props {
        let target = resolve(root, field);
        let full = if path.is_empty() {
            name.clone()
        } else {
            format!("{path}.{name}")
        };
        let description = field
            .get("description")
            .or_else(|| target.get("description"))
            .and_then(Value::as_str)
            .unwrap_or("")
            .to_string();
        if target.get("properties").is_some() {
            nested.push((full, field.clone()));
            continue;
        }
        let default = field
            .get("default")
            .or_else(|| defaults.and_then(|d| d.get(name)))
            .map(toml_like)
            .unwrap_or_default();
        rows.push(FieldRow {
            name: name.clone(),
            kind: kind(root, field),
            default,
            description,
        });
    }
    out.push((path.to_string(), rows));
    for (full, field) in nested {
        collect(root, &field, &full, out);
    }
}

/// A `$ref` (also one wrapped in `allOf`) followed to its definition.
fn resolve<'a>(root: &'a Value, schema: &'a Value) -> &'a Value {
    if let Some(r) = schema.get("$ref").and_then(Value::as_str) {
        let name = r.rsplit('/').next().unwrap_or(r);
        for defs in ["$defs", "definitions"] {
            if let Some(d) = root.get(defs).and_then(|d| d.get(name)) {
                return resolve(root, d);
            }
        }
    }
    if let Some([one]) = schema
        .get("allOf")
        .and_then(Value::as_array)
        .map(Vec::as_slice)
    {
        return resolve(root, one);
    }
    schema
}

/// The field's type in words: `number`, `integer`, a list of allowed values, `T or none`, `list of T`.
fn kind(root: &Value, field: &Value) -> String {
    let s = resolve(root, field);
    if let Some(values) = s.get("enum").and_then(Value::as_array) {
        return one_of(values.iter().map(toml_like));
    }
    for key in ["oneOf", "anyOf"] {
        if let Some(options) = s.get(key).and_then(Value::as_array) {
            let consts: Option<Vec<String>> = options
                .iter()
                .map(|o| {
                    let o = resolve(root, o);
                    o.get("const").map(toml_like).or_else(|| {
                        o.get("enum")
                            .and_then(Value::as_array)
                            .filter(|e| e.len() == 1)
                            .map(|e| toml_like(&e[0]))
                    })
                })
                .collect();
            if let Some(c) = consts {
                return one_of(c.into_iter());
            }
            let parts: Vec<String> = options
                .iter()
                .filter(|o| o.get("type").and_then(Value::as_str) != Some("null"))
                .map(|o| kind(root, o))
                .collect();
            let nullable = options
                .iter()
                .any(|o| o.get("type").and_then(Value::as_str) == Some("null"));
            let joined = parts.join(" or ");
            return if nullable {
                format!("{joined} or none")
            } else {
                joined
            };
        }
    }
    if let Some(c) = s.get("const") {
        return toml_like(c);
    }
    let types: Vec<&str> = match s.get("type") {
        Some(Value::String(t)) => vec![t.as_str()],
        Some(Value::Array(ts)) => ts.iter().filter_map(Value::as_str).collect(),
        _ => vec![],
    };
    let nullable = types.contains(&"null");
    let main: Vec<String> = types
        .iter()
        .filter(|t| **t != "null")
        .map(|t| match *t {
            "array" => match s.get("items") {
                Some(items) if items.is_object() => format!("list of {}", kind(root, items)),
                Some(Value::Array(items)) => format!(
                    "[{}]",
                    items
                        .iter()
                        .map(|i| kind(root, i))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
                _ => "list".to_string(),
            },
            "object" => match s.get("additionalProperties") {
                Some(v) if v.is_object() => format!("table of {}", kind(root, v)),
                _ => "table".to_string(),
            },
            other => other.to_string(),
        })
        .collect();
    let mut out = if main.is_empty() {
        "any".to_string()
    } else {
        main.join(" or ")
    };
    for (key, word) in [
        ("minimum", ">="),
        ("exclusiveMinimum", ">"),
        ("maximum", "<="),
        ("exclusiveMaximum", "<"),
    ] {
        if let Some(v) = s
            .get(key)
            .filter(|_| key != "minimum" || !is_unsigned_zero(s))
        {
            out.push_str(&format!(", {word} {v}"));
        }
    }
    if nullable {
        out.push_str(" or none");
    }
    out
}

/// schemars gives every unsigned integer `minimum: 0`; that says nothing the type does not.
fn is_unsigned_zero(s: &Value) -> bool {
    s.get("minimum").and_then(Value::as_f64) == Some(0.0)
        && s.get("format")
            .and_then(Value::as_str)
            .is_some_and(|f| f.starts_with('u'))
}

fn one_of(values: impl Iterator<Item = String>) -> String {
    let v: Vec<String> = values.collect();
    format!("one of {}", v.join(", "))
}

/// A JSON value as it is written in TOML (strings quoted, arrays in brackets; null as `none`).
fn toml_like(v: &Value) -> String {
    match v {
        Value::Null => "none".to_string(),
        Value::String(s) => format!("\"{s}\""),
        Value::Array(a) => format!(
            "[{}]",
            a.iter().map(toml_like).collect::<Vec<_>>().join(", ")
        ),
        Value::Object(o) if o.is_empty() => "{}".to_string(),
        other => other.to_string(),
    }
}

/// Text fit for one markdown table cell: one line, pipes escaped.
fn cell(s: &str) -> String {
    s.split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
        .replace('|', "\\|")
}
