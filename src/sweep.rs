//! `swarmtwin sweep SWEEP.toml -o OUT`: a grid or random sample of runs times seeds on Ray. The work is the
//! Python package's `swarmtwin.sweep` (each run a Ray task calling the same library `simulate` does); this
//! subcommand hands its arguments over and returns its exit status (2 for bad input).

use std::path::PathBuf;
use std::process::Command;

use anyhow::{Context, Result};

#[derive(clap::Args, Clone)]
pub struct Args {
    /// The sweep file: `scenario`, `seeds`, a `[grid]` of config paths -> values (or `[random]`).
    pub sweep: PathBuf,
    /// Output folder: results.{jsonl,parquet,csv}, summary.{csv,json,png}. A rerun resumes it.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Join an existing Ray cluster (HOST:PORT of its head, as `ray start --head --port PORT` prints); without
    /// it Ray starts a local cluster on this machine.
    #[arg(long)]
    pub address: Option<String>,
    /// CPUs of the local cluster (default: all).
    #[arg(long)]
    pub workers: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub no_progress: bool,
}

/// Run the sweep; the Python entry point's exit status.
pub fn run(a: Args) -> Result<i32> {
    let python = crate::python::interpreter()?;
    crate::python::check(&python, "swarmtwin, ray, pyarrow")?;
    let mut cmd = Command::new(&python);
    cmd.args(["-m", "swarmtwin.sweep"])
        .arg(&a.sweep)
        .arg("-o")
        .arg(&a.output);
    if let Some(addr) = &a.address {
        cmd.args(["--address", addr]);
    }
    if let Some(w) = a.workers {
        cmd.args(["--workers", &w.to_string()]);
    }
    if a.no_progress {
        cmd.arg("--no-progress");
    }
    let status = cmd
        .status()
        .with_context(|| format!("running {} -m swarmtwin.sweep", python.display()))?;
    Ok(status.code().unwrap_or(1))
}
