//! Finding the project's Python environment (stage 1 runs in Python, pycolmap).

use std::path::PathBuf;
use std::process::Command;

use anyhow::{Context, Result, bail};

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

/// Check that the interpreter can import the reconstruction package.
pub fn check(python: &PathBuf) -> Result<()> {
    let out = Command::new(python)
        .args(["-c", "import drone_sfm, pycolmap"])
        .output()
        .with_context(|| format!("cannot run {}", python.display()))?;
    if !out.status.success() {
        bail!(
            "{} cannot import the reconstruction package ({}); run `make setup`",
            python.display(),
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .last()
                .unwrap_or("")
        );
    }
    Ok(())
}
