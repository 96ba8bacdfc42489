//! The tree keeps its shape: dependencies point one way (no two top-level modules of a crate import each other, and
//! nothing under `sim/` or `render/` depends on the root package) and files stay one concept each (no source file
//! over 700 lines). Doc comments may name any module; only code counts.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

const MAX_LINES: usize = 700;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Folders that are not the project's sources: build outputs, environments, run outputs.
fn skipped(name: &str) -> bool {
    name.starts_with('.') || ["target", "out", "node_modules", "__pycache__"].contains(&name)
}

fn files(dir: &Path, ext: &[&str], out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        let name = e.file_name().to_string_lossy().to_string();
        if p.is_dir() {
            if !skipped(&name) {
                files(&p, ext, out);
            }
        } else if ext.iter().any(|x| name.ends_with(x)) {
            out.push(p);
        }
    }
}

/// Every crate of the workspace: the folders holding a Cargo.toml and a `src/`.
fn crates() -> Vec<PathBuf> {
    let mut tomls = Vec::new();
    files(&repo(), &["Cargo.toml"], &mut tomls);
    tomls
        .into_iter()
        .filter_map(|t| t.parent().map(Path::to_path_buf))
        .filter(|d| d.join("src").is_dir())
        .collect()
}

/// The code of a Rust file: its lines before the test module, comments dropped.
fn code(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap();
    let body = text.split("#[cfg(test)]").next().unwrap_or_default();
    body.lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The top-level module a file of `src` belongs to (`None` for lib.rs / main.rs).
fn top_module(src: &Path, file: &Path) -> Option<String> {
    let rel = file.strip_prefix(src).ok()?;
    let first = rel
        .components()
        .next()?
        .as_os_str()
        .to_string_lossy()
        .to_string();
    let name = first.trim_end_matches(".rs").to_string();
    (!["lib", "main"].contains(&name.as_str())).then_some(name)
}

/// Top-level module -> the top-level modules of the same crate its code names through `crate::`.
fn module_graph(krate: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let src = krate.join("src");
    let mut rs = Vec::new();
    files(&src, &[".rs"], &mut rs);
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in rs {
        let Some(from) = top_module(&src, &f) else {
            continue;
        };
        let text = code(&f);
        for (i, _) in text.match_indices("crate::") {
            let to: String = text[i + 7..]
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            if !to.is_empty() && to != from {
                graph.entry(from.clone()).or_default().insert(to);
            }
        }
    }
    graph
}

/// A cycle of `graph`, if any (depth-first search).
fn cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(k) = path.iter().position(|p| p == n) {
            let mut c = path[k..].to_vec();
            c.push(n.to_string());
            return Some(c);
        }
        if done.contains(n) {
            return None;
        }
        path.push(n.to_string());
        for m in graph.get(n).into_iter().flatten() {
            if let Some(c) = visit(m, graph, path, done) {
                return Some(c);
            }
        }
        path.pop();
        done.insert(n.to_string());
        None
    }
    let mut done = BTreeSet::new();
    graph
        .keys()
        .find_map(|n| visit(n, graph, &mut Vec::new(), &mut done))
}

#[test]
fn no_module_of_a_crate_depends_on_one_that_depends_on_it() {
    let all = crates();
    assert!(all.len() > 10, "found only {all:?}");
    let mut cycles = Vec::new();
    for k in all {
        if let Some(c) = cycle(&module_graph(&k)) {
            cycles.push(format!("{}: {}", k.display(), c.join(" -> ")));
        }
    }
    assert!(cycles.is_empty(), "module cycles:\n{}", cycles.join("\n"));
}

#[test]
fn the_cycle_finder_finds_cycles() {
    let g = |edges: &[(&str, &str)]| {
        let mut m: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
        for (a, b) in edges {
            m.entry(a.to_string()).or_default().insert(b.to_string());
        }
        m
    };
    assert_eq!(cycle(&g(&[("a", "b"), ("b", "c")])), None);
    assert_eq!(
        cycle(&g(&[("a", "b"), ("b", "c"), ("c", "a")])),
        Some(vec!["a".into(), "b".into(), "c".into(), "a".into()])
    );
}

#[test]
fn nothing_under_sim_or_render_depends_on_the_root_package() {
    let mut offenders = Vec::new();
    for k in crates() {
        let rel = k.strip_prefix(repo()).unwrap().to_path_buf();
        let first = rel.components().next().map(|c| c.as_os_str().to_owned());
        if !matches!(
            first.as_deref().and_then(|s| s.to_str()),
            Some("sim" | "render")
        ) {
            continue;
        }
        let toml: toml::Table =
            toml::from_str(&std::fs::read_to_string(k.join("Cargo.toml")).unwrap()).unwrap();
        for section in ["dependencies", "dev-dependencies", "build-dependencies"] {
            if toml
                .get(section)
                .and_then(|d| d.as_table())
                .is_some_and(|d| d.contains_key("swarmtwin"))
            {
                offenders.push(format!("{} [{section}]", rel.display()));
            }
        }
    }
    assert!(
        offenders.is_empty(),
        "these depend on the root package: {offenders:?}"
    );
}

#[test]
fn no_source_file_is_over_700_lines() {
    let mut sources = Vec::new();
    files(&repo(), &[".rs", ".py"], &mut sources);
    let long: Vec<String> = sources
        .iter()
        .filter_map(|p| {
            let n = std::fs::read_to_string(p).ok()?.lines().count();
            (n > MAX_LINES).then(|| format!("{} ({n} lines)", p.display()))
        })
        .collect();
    assert!(
        long.is_empty(),
        "split these one concept per file: {long:?}"
    );
}
