//! Many confrontation environments stepped as one batch in Rust threads (Gymnasium's vector env).

use std::path::PathBuf;

use crate::common::*;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

/// `num_envs` confrontation environments stepped as one batch in Rust threads (`policy::VecConfrontation`),
/// Gymnasium's next-step autoreset.
#[pyclass(module = "swarmtwin._native")]
pub(crate) struct VecConfrontation {
    inner: policy::VecConfrontation,
}

#[pymethods]
impl VecConfrontation {
    #[new]
    // Python keyword arguments, one per setting of train-policy's [env] table.
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (scenario, num_envs, config=None, site=None, start_pool=0, dt_autopilot=None, act_while_fusing=false, risk_after_fusion_s=0.0))]
    fn new(
        scenario: &str,
        num_envs: usize,
        config: Option<&str>,
        site: Option<PathBuf>,
        start_pool: u64,
        dt_autopilot: Option<f64>,
        act_while_fusing: bool,
        risk_after_fusion_s: f64,
    ) -> PyResult<Self> {
        if num_envs == 0 {
            return Err(value_error("num_envs must be at least 1"));
        }
        let (s, env) = confronting(
            scenario,
            config,
            start_pool,
            dt_autopilot,
            act_while_fusing,
            risk_after_fusion_s,
        )?;
        let obstacles = obstacles(site)?;
        let starts = policy::confront::Starts::new();
        let envs = (0..num_envs)
            .map(|_| {
                policy::Confrontation::configured(
                    s.with_config(s.config().clone()),
                    obstacles.clone(),
                    env.clone(),
                    starts.clone(),
                )
            })
            .collect();
        Ok(Self {
            inner: policy::VecConfrontation::new(envs),
        })
    }

    /// Episode 0 of every environment from `seed`: observations `num_envs x OBS_DIM` (float32).
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let n = self.inner.len();
        let arr = PyArray2::<f32>::zeros(py, [n, swarm::OBS_DIM], false);
        {
            let mut rw = arr.readwrite();
            let obs = rw.as_slice_mut().map_err(value_error)?;
            let inner = &mut self.inner;
            py.detach(|| guard(|| inner.reset(seed, obs)))?;
        }
        Ok(arr)
    }

    /// One batch step: `(observations, rewards, terminated, truncated, reward_terms)`, arrays of `num_envs` rows.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray2<f64>>,
    )> {
        if !self.inner.started() {
            return Err(PyRuntimeError::new_err(
                "step() before reset(): call reset() first",
            ));
        }
        let n = self.inner.len();
        if actions.shape() != [n, 3] {
            return Err(value_error(format!(
                "actions: expected shape ({n}, 3), got {:?}",
                actions.shape()
            )));
        }
        let a = actions.as_slice().map_err(value_error)?;
        check_actions(a, n, "actions")?;
        let obs = PyArray2::<f32>::zeros(py, [n, swarm::OBS_DIM], false);
        let rew = PyArray1::<f64>::zeros(py, [n], false);
        let term = PyArray1::<bool>::zeros(py, [n], false);
        let trunc = PyArray1::<bool>::zeros(py, [n], false);
        let terms = PyArray2::<f64>::zeros(py, [n, policy::vec_env::TERMS], false);
        {
            let (mut o, mut r, mut te, mut tr, mut tm) = (
                obs.readwrite(),
                rew.readwrite(),
                term.readwrite(),
                trunc.readwrite(),
                terms.readwrite(),
            );
            let batch = policy::vec_env::Batch {
                obs: o.as_slice_mut().map_err(value_error)?,
                reward: r.as_slice_mut().map_err(value_error)?,
                terminated: te.as_slice_mut().map_err(value_error)?,
                truncated: tr.as_slice_mut().map_err(value_error)?,
                terms: tm.as_slice_mut().map_err(value_error)?,
            };
            let inner = &mut self.inner;
            py.detach(|| guard(|| inner.step(a, batch)))?;
        }
        Ok((obs, rew, term, trunc, terms))
    }

    /// Metrics of environment `index`'s current (or just finished) episode.
    fn episode_metrics(&self, index: usize) -> PyResult<Vec<(&'static str, f64)>> {
        self.inner
            .envs()
            .get(index)
            .map(|e| e.episode_metrics())
            .ok_or_else(|| value_error(format!("no environment {index}")))
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.len()
    }
}
