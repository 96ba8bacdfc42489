//! Sweeps on Ray against a loop (`bench sweep`).

use anyhow::{Context, Result, bail};

use super::args::Args;

/// The Python package against the library it wraps: the vector env (`--envs`, random actions) and the PettingZoo
/// swarm env (20 agents, random actions) stepped from Python vs the same Rust calls alone, `--min-seconds` each,
/// in 3 interleaved rounds (medians).
/// Sweeps on Ray (`swarmtwin.sweep.bench`): `--sweep-runs` fission_fusion runs in a loop of library calls, then on
/// Ray's local cluster with each of `--workers`; one JSON line each (runs/s, overhead per run against the loop).
pub(super) fn bench_sweep(a: &Args) -> Result<()> {
    if a.sweep_runs == 0 || a.workers.contains(&0) {
        bail!("bench sweep: --sweep-runs and every --workers value must be >= 1");
    }
    let python = crate::python::interpreter()?;
    crate::python::check(&python, "swarmtwin, ray, pyarrow")?;
    let workers: Vec<String> = a.workers.iter().map(|w| w.to_string()).collect();
    let code = format!(
        "import json, swarmtwin.sweep as s\nfor r in s.bench({}, [{}]): print(json.dumps(r), flush=True)",
        a.sweep_runs,
        workers.join(", ")
    );
    let out = std::process::Command::new(&python)
        .args(["-c", &code])
        // The loop on one core, as each Ray worker runs.
        .env("RAYON_NUM_THREADS", "1")
        .stderr(std::process::Stdio::inherit())
        .output()
        .with_context(|| format!("running {}", python.display()))?;
    if !out.status.success() {
        bail!("the sweep benchmark failed (its error is above)");
    }
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let Ok(v) = serde_json::from_str::<serde_json::Value>(line) else {
            continue;
        };
        if a.json {
            println!("{v}");
        } else {
            println!("{v:#}");
        }
    }
    Ok(())
}
