//! A trained confrontation policy, and the episode seeds `train-policy` uses.

use std::path::PathBuf;

use crate::common::*;
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;

/// A trained confrontation policy (`swarmtwin train-policy`), acting deterministically as `simulate --policy`
/// and `eval-policy` fly it: the observation normalised with its training statistics, the actor's mean, clipped.
#[pyclass(module = "swarmtwin._native")]
pub(crate) struct Policy {
    inner: policy::Policy,
}

#[pymethods]
impl Policy {
    #[new]
    #[pyo3(signature = (path, scenario=None))]
    fn new(path: PathBuf, scenario: Option<&str>) -> PyResult<Self> {
        let meta = policy::checkpoint::load_meta(&path).map_err(value_error)?;
        let name = scenario.map_or(meta.env.clone(), str::to_string);
        let inner = swarmtwin::ppo::load_policy(&path, &name).map_err(job_error)?;
        Ok(Self { inner })
    }

    /// The scenario it was trained on.
    #[getter]
    fn scenario(&self) -> String {
        self.inner.meta.env.clone()
    }

    /// The action (float32, 3) for one raw observation (`OBS_DIM` values).
    fn act<'py>(
        &self,
        py: Python<'py>,
        observation: PyReadonlyArray1<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let o = observation.as_slice().map_err(value_error)?;
        if o.len() != self.inner.meta.obs_dim {
            return Err(value_error(format!(
                "observation: expected {} values, got {}",
                self.inner.meta.obs_dim,
                o.len()
            )));
        }
        let o: Vec<f64> = o.iter().map(|&x| x as f64).collect();
        let a = self.inner.action(&o).map_err(value_error)?;
        Ok(PyArray1::from_vec(py, a))
    }
}

/// The seed of episode `episode` of environment `env` in a run seeded `seed` (`train-policy`'s).
#[pyfunction]
pub(crate) fn episode_seed(seed: u64, env: usize, episode: u64) -> u64 {
    policy::env::episode_seed(seed, env, episode)
}
