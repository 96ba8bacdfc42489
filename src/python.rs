//! The project's Python stages (stage 1, `recon/drone_sfm` with pycolmap; stage 4, `sim/site_mesh` with open3d):
//! finding the environment, and running a stage while drawing its JSON progress events as bars.
//!
//! Event protocol (one JSON object per stdout line, `drone_sfm.progress`): `step` (`step`, `state`, `detail`,
//! `total`), `progress` (`step`, `done`, `total`, `detail`), `log` (`level`, `message`), `error` (`code`, `message`,
//! `hint`, `path`), `done`. Anything else on stdout and all of stderr goes to the stage's log file.

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use anyhow::{Context, Result, bail};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use serde_json::Value;

/// The Python interpreter to run `drone_sfm` with: `$SWARMTWIN_PYTHON`, else `.venv/` of the repository this
/// binary was built from, else a `.venv/` next to or above the current directory.
pub fn interpreter() -> Result<PathBuf> {
    if let Some(p) = std::env::var_os("SWARMTWIN_PYTHON") {
        let p = PathBuf::from(p);
        if !p.exists() {
            bail!(
                "SWARMTWIN_PYTHON={} does not exist; point it at the venv's bin/python",
                p.display()
            );
        }
        return Ok(p);
    }
    let mut candidates = vec![crate::repo_root().join(".venv/bin/python")];
    if let Ok(cwd) = std::env::current_dir() {
        candidates.extend(cwd.ancestors().map(|d| d.join(".venv/bin/python")));
    }
    candidates
        .into_iter()
        .find(|p| p.exists())
        .with_context(|| {
            format!(
                "no Python environment found at {}/.venv: run `make setup` in the repository, \
             or set SWARMTWIN_PYTHON to a Python with the `recon/` package installed",
                crate::repo_root().display()
            )
        })
}

/// Check that the interpreter can import `modules` (e.g. "drone_sfm, pycolmap").
pub fn check(python: &PathBuf, modules: &str) -> Result<()> {
    let out = Command::new(python)
        .args(["-c", &format!("import {modules}")])
        .output()
        .with_context(|| format!("cannot run {}", python.display()))?;
    if !out.status.success() {
        bail!(
            "{} cannot import {modules} ({}); run `make setup`",
            python.display(),
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .last()
                .unwrap_or("")
        );
    }
    Ok(())
}

struct Bars {
    multi: MultiProgress,
    current: Option<(String, ProgressBar)>,
}

impl Bars {
    fn bar(&mut self, step: &str, total: u64) -> &ProgressBar {
        if self.current.as_ref().map(|(s, _)| s.as_str()) != Some(step) {
            if let Some((_, b)) = self.current.take() {
                b.finish();
            }
            let b = self.multi.add(ProgressBar::new(total.max(1)));
            b.set_style(
                ProgressStyle::with_template(
                    "{prefix:>8} [{bar:30}] {pos}/{len} {elapsed_precise} {msg}",
                )
                .expect("valid template")
                .progress_chars("=> "),
            );
            b.set_prefix(step.to_string());
            self.current = Some((step.to_string(), b));
        }
        &self.current.as_ref().expect("set above").1
    }
}

/// The JSON report a Python stage wrote (`run_stage` returned: it is there).
pub fn read_report(path: &Path) -> Result<Value> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))
}

/// Run a Python stage (`cmd` without stdout/stderr set), drawing its progress events; its other output goes to
/// `log_path`, and to the terminal as well with `echo`. An `error` event becomes the error (message and hint).
pub fn run_stage(mut cmd: Command, log_path: &Path, echo: bool, what: &str) -> Result<()> {
    let mut log = std::fs::File::create(log_path)
        .with_context(|| format!("cannot write {}", log_path.display()))?;
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .with_context(|| format!("cannot start {:?}", cmd.get_program()))?;
    let stderr = child.stderr.take().expect("piped");
    let err_thread = std::thread::spawn(move || {
        let mut lines = Vec::new();
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if echo {
                eprintln!("{line}");
            }
            lines.push(line);
        }
        lines
    });
    let mut bars = Bars {
        multi: MultiProgress::new(),
        current: None,
    };
    let mut error: Option<Value> = None;
    for line in BufReader::new(child.stdout.take().expect("piped")).lines() {
        if crate::interrupt::requested() {
            let _ = child.kill();
            let _ = child.wait();
            bail!(
                "interrupted: the {what} stage was stopped (its log: {})",
                log_path.display()
            );
        }
        let line = line.with_context(|| format!("reading the {what} stage's output"))?;
        let Ok(ev) = serde_json::from_str::<Value>(&line) else {
            writeln!(log, "{line}").ok();
            continue;
        };
        let s = |k: &str| ev.get(k).and_then(Value::as_str).unwrap_or("").to_string();
        match s("event").as_str() {
            "step" => {
                let total = ev.get("total").and_then(Value::as_u64).unwrap_or(1);
                let b = bars.bar(&s("step"), total);
                b.set_message(s("detail"));
                if s("state") == "done" {
                    b.finish_with_message(s("detail"));
                }
            }
            "progress" => {
                let total = ev.get("total").and_then(Value::as_u64).unwrap_or(1);
                let b = bars.bar(&s("step"), total);
                b.set_length(total.max(1));
                b.set_position(ev.get("done").and_then(Value::as_u64).unwrap_or(0));
                b.set_message(s("detail"));
            }
            "log" => {
                let msg = s("message");
                match s("level").as_str() {
                    "warn" => bars.multi.suspend(|| tracing::warn!("{msg}")),
                    "info" => bars.multi.suspend(|| tracing::info!("{msg}")),
                    _ => bars.multi.suspend(|| tracing::debug!("{msg}")),
                }
            }
            "error" => error = Some(ev),
            _ => {}
        }
    }
    if let Some((_, b)) = bars.current.take() {
        b.finish();
    }
    let status = child
        .wait()
        .with_context(|| format!("waiting for the {what} stage"))?;
    let stderr_lines = err_thread.join().unwrap_or_default();
    for l in &stderr_lines {
        writeln!(log, "{l}").ok();
    }
    if let Some(e) = error {
        let msg = e
            .get("message")
            .and_then(Value::as_str)
            .unwrap_or("the stage failed");
        let hint = e.get("hint").and_then(Value::as_str).unwrap_or("");
        bail!("{msg}\n  hint: {hint}");
    }
    if !status.success() {
        let tail: Vec<&String> = stderr_lines
            .iter()
            .rev()
            .take(15)
            .collect::<Vec<_>>()
            .into_iter()
            .rev()
            .collect();
        bail!(
            "the {what} stage failed ({status}); last lines of {}:\n{}",
            log_path.display(),
            tail.iter()
                .map(|s| s.as_str())
                .collect::<Vec<_>>()
                .join("\n")
        );
    }
    Ok(())
}
