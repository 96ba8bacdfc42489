//! `swarmtwin._native`: the Python package's extension module. Thin: every class and function here calls the
//! library functions the CLI calls (`swarmtwin::simulate`, `swarmtwin::validate`, `swarmtwin::render::Scene`,
//! `policy::Confrontation` / `policy::VecConfrontation`, `swarm::agents::SwarmAgents`, `site::Site`) and only
//! converts arguments and results (numpy in and out, JSON text for configs and reports). The Gymnasium and
//! PettingZoo wrappers are Python (`python/swarmtwin/`).
//!
//! Errors: bad input raises `ValueError` with the library's message (the CLI's text); calling out of order raises
//! `RuntimeError` saying what to call; a panic becomes `RuntimeError` with its message. Long jobs (`simulate`,
//! `validate`) run with the GIL released and return promptly on Ctrl-C (`KeyboardInterrupt`).

use pyo3::prelude::*;

mod common;
mod detector;
mod envs;
mod episode;
mod jobs;
mod policy;
mod quadrotor;
mod scenarios;
mod site;
mod swarm_env;
mod vector_env;

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<envs::Confrontation>()?;
    m.add_class::<vector_env::VecConfrontation>()?;
    m.add_class::<swarm_env::Swarm>()?;
    m.add_class::<site::Site>()?;
    m.add_class::<policy::Policy>()?;
    m.add_function(wrap_pyfunction!(jobs::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(detector::colour_detector_onnx, m)?)?;
    m.add_function(wrap_pyfunction!(jobs::validate, m)?)?;
    m.add_function(wrap_pyfunction!(jobs::fly, m)?)?;
    m.add_function(wrap_pyfunction!(policy::episode_seed, m)?)?;
    m.add_function(wrap_pyfunction!(scenarios::builtin_scenarios, m)?)?;
    m.add_function(wrap_pyfunction!(jobs::private_runtime_dir, m)?)?;
    m.add_function(wrap_pyfunction!(scenarios::scenario_config, m)?)?;
    m.add_function(wrap_pyfunction!(scenarios::config_fields, m)?)?;
    m.add_function(wrap_pyfunction!(scenarios::metric_names, m)?)?;
    m.add_function(wrap_pyfunction!(scenarios::evaluate_checks, m)?)?;
    m.add_function(wrap_pyfunction!(scenarios::spread, m)?)?;
    m.add_function(wrap_pyfunction!(quadrotor::quadrotor_preset, m)?)?;
    m.add_function(wrap_pyfunction!(quadrotor::quadrotor_open_loop, m)?)?;
    m.add_function(wrap_pyfunction!(quadrotor::quadrotor_closed_loop, m)?)?;
    m.add("OBS_DIM", swarm::OBS_DIM)?;
    m.add("UAV_OBS_DIM", swarm::agents::UAV_OBS_DIM)?;
    m.add("REWARD_TERMS", ["sinr", "energy", "comm", "risk", "cost"])?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
