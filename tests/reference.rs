//! The book's reference pages are generated from the code (`swarmtwin::reference`), so a flag or config field
//! without an entry fails here. `SWARMTWIN_UPDATE_REFERENCE=1 cargo test --release --test reference` (or `make
//! reference`) rewrites the pages after a change.

use std::path::PathBuf;

use clap::CommandFactory;

fn page(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("docs/src/reference")
        .join(name)
}

fn check(name: &str, generated: &str) {
    let path = page(name);
    if std::env::var_os("SWARMTWIN_UPDATE_REFERENCE").is_some() {
        std::fs::write(&path, generated).unwrap();
        return;
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    if committed != generated {
        let first = committed
            .lines()
            .zip(generated.lines())
            .position(|(a, b)| a != b)
            .unwrap_or(committed.lines().count().min(generated.lines().count()));
        panic!(
            "{} is out of date (first difference at line {}): run `make reference` and commit it",
            path.display(),
            first + 1
        );
    }
}

#[test]
fn the_command_line_reference_is_current() {
    check("cli.md", &swarmtwin::reference::cli_markdown());
}

#[test]
fn the_configuration_reference_is_current() {
    check("config.md", &swarmtwin::reference::config_markdown());
}

/// Every flag of every subcommand has its entry (with help text) in the generated page.
#[test]
fn every_flag_has_help_and_an_entry() {
    let text = swarmtwin::reference::cli_markdown();
    let mut missing = Vec::new();
    let mut undocumented = Vec::new();
    let root = swarmtwin::cli::Cli::command();
    for sub in root.get_subcommands() {
        for arg in sub.get_arguments() {
            if arg.is_hide_set() || arg.get_id() == "help" || arg.get_id() == "version" {
                continue;
            }
            let entry = match arg.get_long() {
                Some(l) => format!("`--{l}"),
                None => format!(
                    "`<{}>`",
                    arg.get_value_names().and_then(|v| v.first()).map_or_else(
                        || arg.get_id().to_string().to_uppercase(),
                        |v| v.to_string()
                    )
                ),
            };
            if !text.contains(&entry) {
                missing.push(format!("{} {}", sub.get_name(), entry));
            }
            if arg.get_help().is_none() {
                undocumented.push(format!("{} {}", sub.get_name(), arg.get_id()));
            }
        }
    }
    assert!(missing.is_empty(), "flags without an entry: {missing:?}");
    assert!(
        undocumented.is_empty(),
        "flags without a doc comment: {undocumented:?}"
    );
}

/// Every config field has a doc comment: the reference's description column is never empty.
#[test]
fn every_config_field_is_described() {
    let mut undocumented = Vec::new();
    let mut fields = 0;
    for root in swarmtwin::reference::config_roots() {
        for (table, rows) in swarmtwin::reference::config_tables(&root.schema) {
            for r in rows {
                fields += 1;
                if r.description.trim().is_empty() {
                    undocumented.push(if table.is_empty() {
                        r.name
                    } else {
                        format!("{table}.{}", r.name)
                    });
                }
            }
        }
    }
    assert!(fields > 200, "only {fields} config fields found");
    assert!(
        undocumented.is_empty(),
        "{} of {fields} config fields without a doc comment: {undocumented:?}",
        undocumented.len()
    );
}

#[test]
fn every_allowed_range_names_a_field() {
    for root in swarmtwin::reference::config_roots() {
        let fields: std::collections::BTreeSet<String> =
            swarmtwin::reference::config_tables(&root.schema)
                .into_iter()
                .flat_map(|(table, rows)| {
                    rows.into_iter()
                        .map(move |r| swarmtwin::reference::field_path(&table, &r.name))
                })
                .collect();
        let stray: Vec<&String> = root
            .ranges
            .iter()
            .map(|(f, _)| f)
            .filter(|f| !fields.contains(*f))
            .collect();
        assert!(
            stray.is_empty(),
            "{}: checks name fields the schema does not have: {stray:?}",
            root.title
        );
    }
    let scenario = &swarmtwin::reference::config_roots()[0];
    assert!(
        scenario.ranges.len() > 80,
        "only {} ranges",
        scenario.ranges.len()
    );
}
