//! The whole swarm as agents, for the PettingZoo env (`swarmtwin.swarm_v0`).

use std::path::PathBuf;

use crate::common::*;
use crate::episode::*;
use numpy::ndarray::Array2;
use numpy::{PyArray1, PyArray2, PyArray3, PyReadonlyArray2};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

/// The whole swarm as agents (`swarm::agents::SwarmAgents`): every UAV's observation, reward and a velocity
/// residual as its action.
#[pyclass(module = "swarmtwin._native")]
pub(crate) struct Swarm {
    inner: swarm::agents::SwarmAgents,
    episode: Episode,
}

#[pymethods]
impl Swarm {
    #[new]
    #[pyo3(signature = (scenario, config=None, site=None))]
    fn new(scenario: &str, config: Option<&str>, site: Option<PathBuf>) -> PyResult<Self> {
        Ok(Self {
            inner: swarm::agents::SwarmAgents::new(
                self::scenario(scenario, config)?,
                obstacles(site)?,
            ),
            episode: Episode::default(),
        })
    }

    #[getter]
    fn n_agents(&self) -> usize {
        self.inner.n_agents()
    }

    /// A new episode from `seed`: observations `n_agents x UAV_OBS_DIM` (float32).
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let inner = &mut self.inner;
        py.detach(|| guard(|| inner.reset(seed)))?;
        self.episode.reset();
        self.observations(py)
    }

    /// One swarm step: `ids` (UAV ids) with their `actions` (`len(ids) x 3`, in [-1, 1]); returns
    /// `(observations, rewards, groups, time, truncated)`: the step's results and every UAV's group after it
    /// (what the environment's infos carry), in one call.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        ids: Vec<usize>,
        actions: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<f64>>,
        Vec<usize>,
        f64,
        bool,
    )> {
        self.episode.check_step()?;
        let n = self.inner.n_agents();
        if let Some(bad) = ids.iter().find(|&&i| i >= n) {
            return Err(value_error(format!(
                "no agent uav_{bad}: agents are uav_0 .. uav_{}",
                n - 1
            )));
        }
        let a = actions.as_slice().map_err(value_error)?;
        check_actions(a, ids.len(), "actions")?;
        let acts: Vec<(usize, [f64; 3])> = ids
            .iter()
            .zip(a.chunks_exact(3))
            .map(|(&i, c)| (i, [c[0] as f64, c[1] as f64, c[2] as f64]))
            .collect();
        let inner = &mut self.inner;
        let (truncated, rewards) = py.detach(|| {
            guard(|| {
                let t = inner.step(&acts);
                (t, inner.rewards())
            })
        })?;
        self.episode.done = truncated;
        let (groups, t) = self.groups_and_time()?;
        Ok((
            self.observations(py)?,
            PyArray1::from_vec(py, rewards),
            groups,
            t,
            truncated,
        ))
    }

    /// Every agent's observation now (`n_agents x UAV_OBS_DIM`, float32).
    fn observations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        if !self.episode.started {
            return Err(PyRuntimeError::new_err("call reset() first"));
        }
        let n = self.inner.n_agents();
        let mut o = vec![0.0f64; n * swarm::agents::UAV_OBS_DIM];
        self.inner.observe_into(&mut o);
        let o: Vec<f32> = o.into_iter().map(|x| x as f32).collect();
        let arr =
            Array2::from_shape_vec((n, swarm::agents::UAV_OBS_DIM), o).map_err(value_error)?;
        Ok(PyArray2::from_owned_array(py, arr))
    }

    /// Every UAV's group now (0: the parent swarm; g > 0: sub-swarm g) and the simulated time (s).
    fn groups_and_time(&self) -> PyResult<(Vec<usize>, f64)> {
        let w = self
            .inner
            .world()
            .ok_or_else(|| PyRuntimeError::new_err("call reset() first"))?;
        Ok((w.uavs.iter().map(|u| u.group).collect(), w.t))
    }

    fn top_view<'py>(
        &self,
        py: Python<'py>,
        width: u32,
        height: u32,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        top_view(py, self.inner.world(), width, height)
    }
}
