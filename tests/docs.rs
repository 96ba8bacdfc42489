//! The book (`docs/`) and README.md cannot rot: every internal link and image resolves (to a file, and to a heading
//! where it names one), every page is in `SUMMARY.md`, and README.md stays short. `make docs` runs this test before
//! building the book.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use pulldown_cmark::{Event, Options, Parser, Tag, TagEnd};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn markdown_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_dir() {
            markdown_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "md") {
            out.push(p);
        }
    }
}

/// mdBook's anchor of a heading: lower case, spaces to dashes, only alphanumerics, `-` and `_` kept.
fn slug(text: &str) -> String {
    text.trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

struct Page {
    links: Vec<String>,
    anchors: BTreeSet<String>,
}

fn parse(path: &Path) -> Page {
    let text = std::fs::read_to_string(path).unwrap();
    let mut links = Vec::new();
    let mut anchors = BTreeSet::new();
    let mut heading: Option<String> = None;
    let mut seen: std::collections::BTreeMap<String, usize> = Default::default();
    for event in Parser::new_ext(&text, Options::ENABLE_TABLES) {
        match event {
            Event::Start(Tag::Link { dest_url, .. })
            | Event::Start(Tag::Image { dest_url, .. }) => links.push(dest_url.to_string()),
            Event::Start(Tag::Heading { .. }) => heading = Some(String::new()),
            Event::Text(t) | Event::Code(t) => {
                if let Some(h) = heading.as_mut() {
                    h.push_str(&t);
                }
            }
            Event::End(TagEnd::Heading(_)) => {
                let s = slug(&heading.take().unwrap_or_default());
                let n = seen.entry(s.clone()).or_insert(0);
                anchors.insert(if *n == 0 {
                    s.clone()
                } else {
                    format!("{s}-{n}")
                });
                *n += 1;
            }
            _ => {}
        }
    }
    Page { links, anchors }
}

#[test]
fn every_internal_link_of_the_book_and_readme_resolves() {
    let mut files = vec![repo().join("README.md")];
    markdown_files(&repo().join("docs/src"), &mut files);
    let mut broken = Vec::new();
    for file in &files {
        let page = parse(file);
        for link in &page.links {
            if link.contains("://") || link.starts_with("mailto:") {
                continue;
            }
            let (target, anchor) = match link.split_once('#') {
                Some((t, a)) => (t, Some(a)),
                None => (link.as_str(), None),
            };
            let target_path = if target.is_empty() {
                file.clone()
            } else {
                file.parent().unwrap().join(target)
            };
            if !target_path.exists() {
                broken.push(format!(
                    "{}: {link} (no file {})",
                    file.display(),
                    target_path.display()
                ));
                continue;
            }
            if let Some(a) = anchor {
                let anchors = parse(&target_path).anchors;
                if !anchors.contains(a) {
                    broken.push(format!(
                        "{}: {link} (no heading #{a} there)",
                        file.display()
                    ));
                }
            }
        }
    }
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
}

#[test]
fn every_page_of_the_book_is_in_its_summary() {
    let src = repo().join("docs/src");
    let summary = parse(&src.join("SUMMARY.md"));
    let listed: BTreeSet<PathBuf> = summary.links.iter().map(|l| src.join(l)).collect();
    let mut files = Vec::new();
    markdown_files(&src, &mut files);
    let missing: Vec<String> = files
        .iter()
        .filter(|f| !f.ends_with("SUMMARY.md") && !listed.contains(*f))
        .map(|f| f.display().to_string())
        .collect();
    assert!(
        missing.is_empty(),
        "pages not in docs/src/SUMMARY.md: {missing:?}"
    );
}

#[test]
fn readme_is_short_and_opens_with_the_two_commands() {
    let text = std::fs::read_to_string(repo().join("README.md")).unwrap();
    let lines = text.lines().count();
    assert!(
        lines <= 150,
        "README.md has {lines} lines: move detail into the book (docs/src)"
    );
    let opening: String = text.lines().take(6).collect::<Vec<_>>().join("\n");
    assert!(
        opening.contains("make demo") && opening.contains("make test"),
        "{opening}"
    );
    // No dated measurements: they belong in docs/src/benchmarks.md with their commit and machine.
    let dated: Vec<&str> = text
        .lines()
        .filter(|l| l.contains("2026-") || l.contains("2025-"))
        .collect();
    assert!(dated.is_empty(), "dated lines in README.md: {dated:?}");
}

#[test]
fn slugs_follow_mdbook() {
    assert_eq!(
        slug("Which rasteriser: `--renderer auto|gpu|cpu`"),
        "which-rasteriser---renderer-autogpucpu"
    );
    assert_eq!(slug("Stage 2 (train)"), "stage-2-train");
}
