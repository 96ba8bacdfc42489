//! One confrontation environment (`train-policy`'s), for `swarmtwin.envs`' Gymnasium env.

use std::path::PathBuf;

use crate::common::*;
use crate::episode::*;
use numpy::{PyArray1, PyArray3, PyReadonlyArray1};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

/// The confrontation phase as one environment (`train-policy`'s): one sub-swarm, from its fission until it
/// fuses again. `reset(seed)` flies the approach with the heuristic; `step(action)` adds `action · v_max` to
/// the sub-swarm's navigation.
#[pyclass(module = "swarmtwin._native")]
pub(crate) struct Confrontation {
    env: policy::Confrontation,
    episode: Episode,
}

#[pymethods]
impl Confrontation {
    #[new]
    #[pyo3(signature = (scenario, config=None, site=None, start_pool=0, dt_autopilot=None, act_while_fusing=false, risk_after_fusion_s=0.0))]
    fn new(
        scenario: &str,
        config: Option<&str>,
        site: Option<PathBuf>,
        start_pool: u64,
        dt_autopilot: Option<f64>,
        act_while_fusing: bool,
        risk_after_fusion_s: f64,
    ) -> PyResult<Self> {
        let (s, env) = confronting(
            scenario,
            config,
            start_pool,
            dt_autopilot,
            act_while_fusing,
            risk_after_fusion_s,
        )?;
        Ok(Self {
            env: policy::Confrontation::configured(
                s,
                obstacles(site)?,
                env,
                policy::confront::Starts::new(),
            ),
            episode: Episode::default(),
        })
    }

    /// Start an episode from the Rust seed `seed`; returns the observation (float32, `OBS_DIM`).
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyArray1<f32>>> {
        use policy::Env;
        let env = &mut self.env;
        let obs = py.detach(|| guard(|| env.reset(seed)))?;
        self.episode.reset();
        Ok(PyArray1::from_vec(py, obs))
    }

    /// One step: `(observation, reward, terminated, truncated, [(term, value), ...])`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: PyReadonlyArray1<'py, f32>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f32>>,
        f64,
        bool,
        bool,
        Vec<(&'static str, f64)>,
    )> {
        use policy::Env;
        self.episode.check_step()?;
        let a = action.as_slice().map_err(value_error)?.to_vec();
        check_actions(&a, 1, "action")?;
        let env = &mut self.env;
        let s = py.detach(|| guard(|| env.step(&a)))?;
        self.episode.done = s.terminated || s.truncated;
        Ok((
            PyArray1::from_vec(py, s.obs),
            s.reward,
            s.terminated,
            s.truncated,
            s.terms,
        ))
    }

    /// The episode's metrics so far: fission, disengage and fusion times (s), the path since fission, the
    /// closest approach of any disturbance to the parent, collisions.
    fn episode_metrics(&self) -> Vec<(&'static str, f64)> {
        self.env.episode_metrics()
    }

    /// The agent's sub-swarm id.
    #[getter]
    fn agent(&self) -> usize {
        self.env.agent
    }

    /// The world from above as RGB (`height x width x 3`, uint8).
    fn top_view<'py>(
        &self,
        py: Python<'py>,
        width: u32,
        height: u32,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        top_view(py, self.env.world(), width, height)
    }

    /// Position (scene ENU) and heading (rad, from +x toward +y) of every UAV of the agent's sub-swarm.
    fn agent_poses(&self) -> PyResult<Vec<([f64; 3], f64)>> {
        let w = self
            .env
            .world()
            .ok_or_else(|| PyRuntimeError::new_err("call reset() first"))?;
        Ok(w.uavs
            .iter()
            .filter(|u| u.group == self.env.agent)
            .map(|u| (u.s.position(), u.s.psi))
            .collect())
    }
}
