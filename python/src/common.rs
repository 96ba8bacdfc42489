//! Errors and inputs every binding shares: a job's error or panic as a Python exception, long jobs with the GIL released and Ctrl-C honoured, config overrides, scenarios, a site's obstacles, action batches.

use std::panic::AssertUnwindSafe;
use std::path::PathBuf;
use std::sync::Arc;

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use site::Obstacles;

pub(crate) fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// An anyhow error with its causes, as the CLI prints them (one line, causes after `: `).
pub(crate) fn job_error(e: anyhow::Error) -> PyErr {
    PyValueError::new_err(format!("{e:#}"))
}

pub(crate) fn panic_message(p: Box<dyn std::any::Any + Send>) -> String {
    p.downcast_ref::<String>()
        .cloned()
        .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_else(|| "a panic without a message".into())
}

/// A panic's payload as `RuntimeError` with its message.
pub(crate) fn panic_error(p: Box<dyn std::any::Any + Send>) -> PyErr {
    PyRuntimeError::new_err(format!("swarmtwin: {}", panic_message(p)))
}

/// Run `f`, turning a panic into `RuntimeError` with its message.
pub(crate) fn guard<T>(f: impl FnOnce() -> T) -> PyResult<T> {
    std::panic::catch_unwind(AssertUnwindSafe(f)).map_err(panic_error)
}

/// Run a long job with the GIL released on a worker thread while this (the caller's) thread checks for signals
/// every 50 ms; on Ctrl-C the library's interrupt flag stops the job between steps and the signal's exception
/// (`KeyboardInterrupt`) is raised.
pub(crate) fn interruptible<T: Send>(
    py: Python<'_>,
    job: impl FnOnce() -> anyhow::Result<T> + Send,
) -> PyResult<T> {
    swarmtwin::interrupt::clear();
    py.detach(|| {
        std::thread::scope(|s| {
            let h = s.spawn(job);
            let mut signal: Option<PyErr> = None;
            while !h.is_finished() {
                std::thread::sleep(std::time::Duration::from_millis(50));
                if signal.is_none()
                    && let Err(e) = Python::attach(|py| py.check_signals())
                {
                    signal = Some(e);
                    swarmtwin::interrupt::request();
                }
            }
            let r = h.join();
            swarmtwin::interrupt::clear();
            if let Some(e) = signal {
                return Err(e);
            }
            match r {
                Ok(Ok(v)) => Ok(v),
                Ok(Err(e)) => Err(job_error(e)),
                Err(p) => Err(panic_error(p)),
            }
        })
    })
}

/// Config overrides from JSON text (`{section: {field: value}}` or dotted keys).
pub(crate) fn overrides(config: Option<&str>) -> PyResult<toml::Table> {
    let Some(text) = config else {
        return Ok(toml::Table::new());
    };
    let v: serde_json::Value = serde_json::from_str(text).map_err(value_error)?;
    toml::Table::try_from(v).map_err(|e| {
        value_error(format!(
            "config: {e} (give a dict of config sections or dotted keys with numbers, strings, booleans, lists)"
        ))
    })
}

pub(crate) fn scenario(name: &str, config: Option<&str>) -> PyResult<Box<dyn swarm::Scenario>> {
    let s = swarm::load(name, None).map_err(value_error)?;
    swarm::with_overrides(s, overrides(config)?).map_err(value_error)
}

/// The obstacles of a site folder as `swarmtwin simulate --site` takes them (the ground plane without one).
pub(crate) fn obstacles(site: Option<PathBuf>) -> PyResult<Arc<dyn Obstacles>> {
    Ok(swarmtwin::simulate::site_for_sim(site.as_ref())
        .map_err(job_error)?
        .obstacles)
}

/// A scenario with a confrontation and the environment settings of `train-policy`'s `[env]` table
/// (`policy::env::EnvConfig`), both checked there (the training step against the scenario's swarm step).
pub(crate) fn confronting(
    name: &str,
    config: Option<&str>,
    start_pool: u64,
    dt_autopilot: Option<f64>,
    act_while_fusing: bool,
    risk_after_fusion_s: f64,
) -> PyResult<(Box<dyn swarm::Scenario>, policy::env::EnvConfig)> {
    let s = scenario(name, config)?;
    let env = policy::env::EnvConfig {
        start_pool,
        dt_autopilot,
        act_while_fusing,
        risk_after_fusion_s,
    };
    policy::Confrontation::check(s.as_ref(), &env).map_err(value_error)?;
    Ok((s, env))
}

/// Check an action batch: `rows x 3`, finite.
pub(crate) fn check_actions(a: &[f32], rows: usize, what: &str) -> PyResult<()> {
    if a.len() != rows * 3 {
        return Err(value_error(format!(
            "{what}: expected {rows} x 3 values, got {}",
            a.len()
        )));
    }
    if let Some(k) = a.iter().position(|x| !x.is_finite()) {
        return Err(value_error(format!(
            "{what}: value {} at index {k} is not finite; actions must be finite numbers in [-1, 1]",
            a[k]
        )));
    }
    Ok(())
}
