//! Helpers shared by the end-to-end tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn swarmtwin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_swarmtwin"))
}

pub fn run_ok(cmd: &mut Command) -> Output {
    let out = cmd.output().expect("run swarmtwin");
    assert!(
        out.status.success(),
        "command failed ({}):\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Run a command that must fail; its standard error.
pub fn run_err(cmd: &mut Command) -> String {
    let out = cmd.output().expect("run swarmtwin");
    assert!(
        !out.status.success(),
        "command succeeded but should have failed:\nstdout:\n{}",
        String::from_utf8_lossy(&out.stdout)
    );
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// `simulate fission_fusion --site SITE -o RUN` (no plots); the run's metrics.json.
pub fn simulate_in(site: &Path, run: &Path) -> serde_json::Value {
    run_ok(
        swarmtwin()
            .args(["simulate", "fission_fusion", "--no-plots", "--site"])
            .arg(site)
            .arg("-o")
            .arg(run),
    );
    serde_json::from_str(&std::fs::read_to_string(run.join("metrics.json")).unwrap()).unwrap()
}

/// The project's Python (`make setup` creates `.venv`; CI sets SWARMTWIN_PYTHON).
pub fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("SWARMTWIN_PYTHON") {
        return PathBuf::from(p);
    }
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python");
    assert!(
        p.exists(),
        "no Python environment at {}: run `make setup` first",
        p.display()
    );
    p
}

pub fn py(code: &str) -> String {
    let out = Command::new(python())
        .args(["-c", code])
        .output()
        .expect("run python");
    assert!(
        out.status.success(),
        "python failed:\n{}\n{}",
        code,
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// A small synthetic survey with GPS and known poses (rendered by `drone_sfm.synthetic`).
pub fn synthetic_survey(dir: &Path, rows: usize, cols: usize) -> PathBuf {
    py(&format!(
        "from pathlib import Path\nfrom drone_sfm.synthetic import SurveySpec, make_survey\n\
         make_survey(Path({:?}), SurveySpec(rows={rows}, cols={cols}))",
        dir.to_str().unwrap()
    ));
    dir.join("images")
}

/// Every top-level key of `report` (the file `name`, as a stage wrote it) has its entry in the book's reports
/// reference (`docs/src/reference/reports.md`: an entry `` - `key`: ... `` or `` - `key`, `other`: ... `` under the
/// heading `` ## `name` ``), so the reference cannot fall behind what the stages write.
pub fn assert_documented(name: &str, report: &serde_json::Value) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/src/reference/reports.md");
    let text = std::fs::read_to_string(&path).unwrap();
    let heading = format!("## `{name}`");
    let section: Vec<&str> = text
        .lines()
        .skip_while(|l| l.trim() != heading)
        .skip(1)
        .take_while(|l| !l.starts_with("## "))
        .collect();
    assert!(
        !section.is_empty(),
        "{} has no section {heading}",
        path.display()
    );
    let keys = report
        .as_object()
        .map(|o| o.keys().cloned().collect::<Vec<_>>())
        .unwrap_or_default();
    // The names an entry documents: the backticked names before its first ": " ("- `a`, `b`: what they are").
    let documented: Vec<&str> = section
        .iter()
        .filter_map(|l| l.trim_start().strip_prefix("- "))
        .flat_map(|l| {
            let head = l.split(": ").next().unwrap_or("");
            head.split('`').skip(1).step_by(2)
        })
        .collect();
    let missing: Vec<String> = keys
        .into_iter()
        .filter(|k| !documented.contains(&k.as_str()))
        .collect();
    assert!(
        missing.is_empty(),
        "keys of {name} without an entry under {heading} in {}: {missing:?}",
        path.display()
    );
}

/// A synthetic site in `dir`: a textured ground plane of splats (`perception::synthetic::ground`) and its collision
/// mesh, a 400 m square at z = 0.
pub fn write_site(dir: &Path) {
    std::fs::create_dir_all(dir).unwrap();
    gaussians::write_ply(
        &dir.join("splats.ply"),
        &perception::synthetic::ground(80.0, 1.5, 1),
        &["synthetic test site"],
    )
    .unwrap();
    std::fs::write(
        dir.join("collision.ply"),
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n\
         element face 2\nproperty list uchar int vertex_indices\nend_header\n\
         -200 -200 0\n200 -200 0\n200 200 0\n-200 200 0\n3 0 1 2\n3 0 2 3\n",
    )
    .unwrap();
}
