//! `swarmtwin._native`: the Python package's extension module. Thin: every class and function here calls the
//! library functions the CLI calls (`swarmtwin::simulate`, `swarmtwin::validate`, `swarmtwin::render::Scene`,
//! `policy::Confrontation` / `policy::VecConfrontation`, `swarm::agents::SwarmAgents`, `site::Site`) and only
//! converts arguments and results (numpy in and out, JSON text for configs and reports). The Gymnasium and
//! PettingZoo wrappers are Python (`python/swarmtwin/`).
//!
//! Errors: bad input raises `ValueError` with the library's message (the CLI's text); calling out of order raises
//! `RuntimeError` saying what to call; a panic becomes `RuntimeError` with its message. Long jobs (`simulate`,
//! `validate`) run with the GIL released and return promptly on Ctrl-C (`KeyboardInterrupt`).

use std::panic::AssertUnwindSafe;
use std::path::PathBuf;
use std::sync::Arc;

use clap::Parser;
use numpy::ndarray::Array2;
use numpy::{
    PyArray1, PyArray2, PyArray3, PyArray4, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use site::Obstacles;

mod detector;
mod quadrotor;

pub(crate) fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// An anyhow error with its causes, as the CLI prints them (one line, causes after `: `).
fn job_error(e: anyhow::Error) -> PyErr {
    PyValueError::new_err(format!("{e:#}"))
}

fn panic_message(p: Box<dyn std::any::Any + Send>) -> String {
    p.downcast_ref::<String>()
        .cloned()
        .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_else(|| "a panic without a message".into())
}

/// A panic's payload as `RuntimeError` with its message.
fn panic_error(p: Box<dyn std::any::Any + Send>) -> PyErr {
    PyRuntimeError::new_err(format!("swarmtwin: {}", panic_message(p)))
}

/// Run `f`, turning a panic into `RuntimeError` with its message.
fn guard<T>(f: impl FnOnce() -> T) -> PyResult<T> {
    std::panic::catch_unwind(AssertUnwindSafe(f)).map_err(panic_error)
}

/// Run a long job with the GIL released on a worker thread while this (the caller's) thread checks for signals
/// every 50 ms; on Ctrl-C the library's interrupt flag stops the job between steps and the signal's exception
/// (`KeyboardInterrupt`) is raised.
fn interruptible<T: Send>(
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
fn overrides(config: Option<&str>) -> PyResult<toml::Table> {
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

fn scenario(name: &str, config: Option<&str>) -> PyResult<Box<dyn swarm::Scenario>> {
    let s = swarm::load(name, None).map_err(value_error)?;
    swarm::with_overrides(s, overrides(config)?).map_err(value_error)
}

/// The obstacles of a site folder as `swarmtwin simulate --site` takes them (the ground plane without one).
fn obstacles(site: Option<PathBuf>) -> PyResult<Arc<dyn Obstacles>> {
    Ok(swarmtwin::simulate::site_for_sim(site.as_ref())
        .map_err(job_error)?
        .obstacles)
}

/// A scenario with a confrontation and the environment settings of `train-policy`'s `[env]` table
/// (`policy::env::EnvConfig`), both checked there (the training step against the scenario's swarm step).
fn confronting(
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
fn check_actions(a: &[f32], rows: usize, what: &str) -> PyResult<()> {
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

/// Where an environment is in its episode: `step()` is allowed between `reset()` and the episode's end.
#[derive(Default)]
struct Episode {
    started: bool,
    done: bool,
}

impl Episode {
    fn check_step(&self) -> PyResult<()> {
        if !self.started {
            return Err(PyRuntimeError::new_err(
                "step() before reset(): call reset() first",
            ));
        }
        if self.done {
            return Err(PyRuntimeError::new_err(
                "step() after the episode ended (terminated or truncated): call reset() to start the next one",
            ));
        }
        Ok(())
    }

    fn reset(&mut self) {
        *self = Self {
            started: true,
            done: false,
        };
    }
}

/// The confrontation phase as one environment (`train-policy`'s): one sub-swarm, from its fission until it
/// fuses again. `reset(seed)` flies the approach with the heuristic; `step(action)` adds `action · v_max` to
/// the sub-swarm's navigation.
#[pyclass(module = "swarmtwin._native")]
struct Confrontation {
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

fn top_view<'py>(
    py: Python<'py>,
    w: Option<&swarm::World>,
    width: u32,
    height: u32,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let w =
        w.ok_or_else(|| PyRuntimeError::new_err("render() before reset(): call reset() first"))?;
    if width < 16 || height < 16 {
        return Err(value_error(format!(
            "top view size {width}x{height}: give at least 16x16"
        )));
    }
    let rgb = swarm::plots::top_view_rgb(w, width, height);
    PyArray1::from_vec(py, rgb).reshape([height as usize, width as usize, 3])
}

/// `num_envs` confrontation environments stepped as one batch in Rust threads (`policy::VecConfrontation`),
/// Gymnasium's next-step autoreset.
#[pyclass(module = "swarmtwin._native")]
struct VecConfrontation {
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

/// The whole swarm as agents (`swarm::agents::SwarmAgents`): every UAV's observation, reward and a velocity
/// residual as its action.
#[pyclass(module = "swarmtwin._native")]
struct Swarm {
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

/// A reconstructed site (`SITE_DIR/site.toml`, from `swarmtwin mesh`): queries on its collision mesh and
/// heightfield, and renders of its splats.
#[pyclass(module = "swarmtwin._native")]
struct Site {
    dir: PathBuf,
    geometry: Arc<dyn Obstacles>,
    scene: Option<swarmtwin::render::Scene>,
    show_collision_mesh: bool,
    renderer: splat_render::RendererKind,
}

fn points<'py>(a: &PyReadonlyArray2<'py, f64>, cols: usize, what: &str) -> PyResult<Vec<f64>> {
    if a.shape().len() != 2 || a.shape()[1] != cols {
        return Err(value_error(format!(
            "{what}: expected shape (N, {cols}), got {:?}",
            a.shape()
        )));
    }
    let v = a.as_slice().map_err(value_error)?.to_vec();
    if let Some(k) = v.iter().position(|x| !x.is_finite()) {
        return Err(value_error(format!(
            "{what}: value at flat index {k} is not finite"
        )));
    }
    Ok(v)
}

/// `f` of every row of an `(N, cols)` array, as an `(N,)` array.
fn per_row<'py, T: numpy::Element>(
    py: Python<'py>,
    a: &PyReadonlyArray2<'py, f64>,
    cols: usize,
    what: &str,
    f: impl Fn(&[f64]) -> T,
) -> PyResult<Bound<'py, PyArray1<T>>> {
    let p = points(a, cols, what)?;
    Ok(PyArray1::from_vec(
        py,
        p.chunks_exact(cols).map(f).collect(),
    ))
}

fn v3(c: &[f64]) -> glam::Vec3 {
    glam::Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32)
}

#[pymethods]
impl Site {
    #[new]
    #[pyo3(signature = (path, show_collision_mesh=false, renderer="auto"))]
    fn new(path: PathBuf, show_collision_mesh: bool, renderer: &str) -> PyResult<Self> {
        let renderer = renderer.parse().map_err(value_error)?;
        let s = site::Site::open(&path).map_err(value_error)?;
        Ok(Self {
            geometry: s.geometry(),
            dir: path,
            scene: None,
            show_collision_mesh,
            renderer,
        })
    }

    #[getter]
    fn path(&self) -> PathBuf {
        self.dir.clone()
    }

    /// Distance along each unit direction to the first hit, up to `max_distance` (inf where nothing is hit).
    fn ray_cast<'py>(
        &self,
        py: Python<'py>,
        origins: PyReadonlyArray2<'py, f64>,
        directions: PyReadonlyArray2<'py, f64>,
        max_distance: f64,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let o = points(&origins, 3, "origins")?;
        let d = points(&directions, 3, "directions")?;
        if o.len() != d.len() {
            return Err(value_error(
                "origins and directions must have the same number of rows",
            ));
        }
        if max_distance.is_nan() || max_distance <= 0.0 {
            return Err(value_error("max_distance must be positive"));
        }
        let g = &self.geometry;
        let out: Vec<f64> = py.detach(|| {
            o.chunks_exact(3)
                .zip(d.chunks_exact(3))
                .map(|(o, d)| {
                    let dir = v3(d).normalize_or_zero();
                    g.ray_cast(v3(o), dir, max_distance as f32)
                        .map_or(f64::INFINITY, |t| t as f64)
                })
                .collect()
        });
        Ok(PyArray1::from_vec(py, out))
    }

    /// Height of the top surface (terrain, roofs, canopy) under each `(x, y)`.
    fn ground_z<'py>(
        &self,
        py: Python<'py>,
        xy: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        per_row(py, &xy, 2, "xy", |c| {
            self.geometry.ground_z(c[0] as f32, c[1] as f32) as f64
        })
    }

    /// Height of each point above `ground_z`.
    fn height_above_ground<'py>(
        &self,
        py: Python<'py>,
        points_: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        per_row(py, &points_, 3, "points", |c| {
            self.geometry.height_above_ground(v3(c)) as f64
        })
    }

    /// Whether nothing blocks the straight line between each `a` and `b`.
    fn line_of_sight<'py>(
        &self,
        py: Python<'py>,
        a: PyReadonlyArray2<'py, f64>,
        b: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let a = points(&a, 3, "a")?;
        let b = points(&b, 3, "b")?;
        if a.len() != b.len() {
            return Err(value_error("a and b must have the same number of rows"));
        }
        let g = &self.geometry;
        let out: Vec<bool> = py.detach(|| {
            a.chunks_exact(3)
                .zip(b.chunks_exact(3))
                .map(|(a, b)| g.line_of_sight(v3(a), v3(b)))
                .collect()
        });
        Ok(PyArray1::from_vec(py, out))
    }

    /// Render cameras given as `CAMERAS.json` text (on the path `renderer` chose at construction): `(rgb uint8 [N,H,W,3], depth float32
    /// [N,H,W])`, depth the expected camera-z (0 where nothing was hit), every camera the same size.
    #[pyo3(signature = (cameras_json, background=(0.0, 0.0, 0.0), near=0.01, batch=20))]
    #[allow(clippy::type_complexity)]
    fn render<'py>(
        &mut self,
        py: Python<'py>,
        cameras_json: &str,
        background: (f32, f32, f32),
        near: f32,
        batch: usize,
    ) -> PyResult<(Bound<'py, PyArray4<u8>>, Bound<'py, PyArray3<f32>>)> {
        let cams = splat_render::cameras::parse_cameras_json(
            cameras_json,
            std::path::Path::new("<cameras argument>"),
        )
        .map_err(value_error)?;
        let (w, h) = (cams[0].camera.width, cams[0].camera.height);
        if let Some(c) = cams
            .iter()
            .find(|c| (c.camera.width, c.camera.height) != (w, h))
        {
            return Err(value_error(format!(
                "camera {} is {}x{} but the first is {w}x{h}: render cameras of one size per call",
                c.name, c.camera.width, c.camera.height
            )));
        }
        let settings = splat_render::RenderSettings {
            near,
            background: glam::Vec3::new(background.0, background.1, background.2),
            ..Default::default()
        };
        let (dir, show, renderer) = (self.dir.clone(), self.show_collision_mesh, self.renderer);
        let scene = &mut self.scene;
        let cameras: Vec<splat_render::Camera> = cams.iter().map(|c| c.camera).collect();
        let frames = py
            .detach(|| -> anyhow::Result<Vec<splat_render::Frame>> {
                if scene.is_none() {
                    *scene = Some(swarmtwin::render::Scene::of_site(&dir, show, renderer)?);
                }
                scene
                    .as_mut()
                    .expect("opened above")
                    .render(&cameras, &settings, batch)
            })
            .map_err(job_error)?;
        let n = frames.len();
        let mut rgb = Vec::with_capacity(n * (w * h * 3) as usize);
        let mut depth = Vec::with_capacity(n * (w * h) as usize);
        for f in &frames {
            rgb.extend(f.rgb8());
            depth.extend_from_slice(&f.depth);
        }
        let (n, h, w) = (n, h as usize, w as usize);
        Ok((
            PyArray1::from_vec(py, rgb).reshape([n, h, w, 3])?,
            PyArray1::from_vec(py, depth).reshape([n, h, w])?,
        ))
    }
}

/// A trained confrontation policy (`swarmtwin train-policy`), acting deterministically as `simulate --policy`
/// and `eval-policy` fly it: the observation normalised with its training statistics, the actor's mean, clipped.
#[pyclass(module = "swarmtwin._native")]
struct Policy {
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

/// The trajectories of a run as columns: `(t, kind, id, group, position [M,3], velocity [M,3])`.
type Columns<'py> = (
    Bound<'py, PyArray1<f64>>,
    Vec<&'static str>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
);

fn columns<'py>(py: Python<'py>, rows: &[swarm::run::TrajectoryRow]) -> PyResult<Columns<'py>> {
    let m = rows.len();
    let p: Vec<f64> = rows.iter().flat_map(|r| r.p).collect();
    let v: Vec<f64> = rows.iter().flat_map(|r| r.v).collect();
    Ok((
        PyArray1::from_vec(py, rows.iter().map(|r| r.t).collect()),
        rows.iter().map(|r| r.kind).collect(),
        PyArray1::from_vec(py, rows.iter().map(|r| r.id as i64).collect()),
        PyArray1::from_vec(py, rows.iter().map(|r| r.group as i64).collect()),
        PyArray2::from_owned_array(py, Array2::from_shape_vec((m, 3), p).map_err(value_error)?),
        PyArray2::from_owned_array(py, Array2::from_shape_vec((m, 3), v).map_err(value_error)?),
    ))
}

/// `swarmtwin simulate`: fly `scenario` and return `(metrics.json text, trajectory columns)`; with `output`,
/// write the run folder as the CLI does.
#[pyfunction]
#[pyo3(signature = (scenario, seed=None, config=None, site=None, perception=None, conditions=None,
    channel=None, camera_size=None, perception_hz=None, policy=None, output=None, plots=false,
    record_frames=false, trajectories=true, renderer="auto", detector=None))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    scenario: String,
    seed: Option<u64>,
    config: Option<&str>,
    site: Option<PathBuf>,
    perception: Option<&str>,
    conditions: Option<String>,
    channel: Option<&str>,
    camera_size: Option<String>,
    perception_hz: Option<f64>,
    policy: Option<PathBuf>,
    output: Option<PathBuf>,
    plots: bool,
    record_frames: bool,
    trajectories: bool,
    renderer: &str,
    detector: Option<Bound<'py, PyAny>>,
) -> PyResult<(String, Columns<'py>)> {
    let renderer = renderer.parse().map_err(value_error)?;
    // A string names a built-in detector; a callable is the detector.
    let mut detector_name: Option<String> = None;
    let mut custom: Option<swarmtwin::simulate::DetectorFactory> = None;
    let raised: detector::Raised = Default::default();
    if let Some(d) = detector {
        if let Ok(s) = d.extract::<String>() {
            detector_name = Some(s);
        } else if d.is_callable() {
            let name = d
                .getattr("__name__")
                .or_else(|_| d.get_type().getattr("__name__"))
                .and_then(|n| n.extract::<String>())
                .unwrap_or_else(|_| "callable".into());
            let f: Py<PyAny> = d.unbind();
            let raised = raised.clone();
            custom = Some(Arc::new(move || {
                Box::new(detector::PyDetector {
                    f: Python::attach(|py| f.clone_ref(py)),
                    name: name.clone(),
                    raised: raised.clone(),
                }) as Box<dyn perception::Detector>
            }));
        } else {
            return Err(value_error(format!(
                "detector must be a name (\"change\", \"egomotion\", \"onnx:PATH\") or a callable f(rgb, depth, cameras) -> boxes, not {}",
                d.get_type().name()?
            )));
        }
    }
    use clap::ValueEnum;
    use swarmtwin::simulate::{Args, ChannelArg, PerceptionMode};
    let perception = perception
        .map(|p| {
            PerceptionMode::from_str(p, true).map_err(|_| {
                value_error(format!(
                    "perception {p:?}: use \"ground-truth\" or \"camera\""
                ))
            })
        })
        .transpose()?;
    let channel = channel
        .map(|c| {
            ChannelArg::from_str(c, true)
                .map_err(|_| value_error(format!("channel {c:?}: use \"paper\" or \"realistic\"")))
        })
        .transpose()?;
    // Camera perception writes its detections beside the run: a temporary folder when no output is asked for.
    let scratch = match &output {
        Some(_) => None,
        None => Some(tempfile::tempdir().map_err(value_error)?),
    };
    let out_dir = output
        .clone()
        .unwrap_or_else(|| scratch.as_ref().expect("made above").path().to_path_buf());
    let args = Args {
        seed,
        perception,
        conditions,
        channel,
        camera_size,
        perception_hz,
        policy,
        record_frames,
        renderer,
        detector: detector_name,
        custom_detector: custom,
        no_plots: !plots,
        overrides: overrides(config)?,
        ..Args::defaults(&scenario, site, out_dir)
    };
    let job = interruptible(py, move || {
        let s = swarmtwin::simulate::simulate(&args, || false)?;
        let metrics = if output.is_some() {
            swarmtwin::simulate::write(&args, &s)?
        } else {
            swarm::output::summary_json(s.scenario.as_ref(), &s.result)
        };
        // Sweeps ask for the metrics alone.
        Ok((
            metrics,
            if trajectories {
                s.result.trajectories
            } else {
                Vec::new()
            },
        ))
    });
    // A Python detector's own exception, raised as itself with the tick noted on it.
    let taken = raised.lock().unwrap_or_else(|p| p.into_inner()).take();
    if let Some((e, note)) = taken {
        let _ = e.value(py).call_method1("add_note", (note,));
        return Err(e);
    }
    let (metrics, rows) = job?;
    Ok((
        serde_json::to_string(&metrics).map_err(value_error)?,
        columns(py, &rows)?,
    ))
}

/// The bytes of a fixed-weight ONNX detector in the YOLOv8 layout
/// (`perception::detector::onnx_model::colour_model`): per `stride` cell, how closely its best pixel matches
/// `colour`. A model with known outputs, to check the `onnx:` path end to end.
#[pyfunction]
#[pyo3(signature = (width, height, stride=4, colour=(0.12, 0.12, 0.14), tolerance=0.1, box_px=8.0))]
fn colour_detector_onnx<'py>(
    py: Python<'py>,
    width: u32,
    height: u32,
    stride: u32,
    colour: (f32, f32, f32),
    tolerance: f32,
    box_px: f32,
) -> PyResult<Bound<'py, pyo3::types::PyBytes>> {
    if stride == 0 || !width.is_multiple_of(stride) || !height.is_multiple_of(stride) {
        return Err(value_error(format!(
            "{width}x{height} is not a multiple of the stride {stride}"
        )));
    }
    if !(tolerance > 0.0 && box_px > 0.0) {
        return Err(value_error("tolerance and box_px must be > 0"));
    }
    let bytes = perception::detector::onnx_model::colour_model(
        width,
        height,
        stride,
        [colour.0, colour.1, colour.2],
        tolerance,
        box_px,
    );
    Ok(pyo3::types::PyBytes::new(py, &bytes))
}

#[derive(Parser)]
#[command(name = "swarmtwin.validate", no_binary_name = true)]
struct ValidateCli {
    #[command(flatten)]
    args: swarmtwin::validate::Args,
}

/// `swarmtwin validate` with the CLI's arguments (`["IMAGES", "-o", "OUT", ...]`); returns `report.json` text.
#[pyfunction]
#[pyo3(signature = (argv, verbose=0))]
fn validate(py: Python<'_>, argv: Vec<String>, verbose: u8) -> PyResult<String> {
    let cli = ValidateCli::try_parse_from(argv).map_err(|e| value_error(e.render()))?;
    let report = interruptible(py, move || swarmtwin::validate::run(cli.args, verbose))?.report;
    serde_json::to_string(&report).map_err(value_error)
}

/// The seed of episode `episode` of environment `env` in a run seeded `seed` (`train-policy`'s).
#[pyfunction]
fn episode_seed(seed: u64, env: usize, episode: u64) -> u64 {
    policy::env::episode_seed(seed, env, episode)
}

/// The private runtime folder Mesa needs when `XDG_RUNTIME_DIR` is unset or invalid (the CLI's), else None; the
/// package puts it into `os.environ` on import, before any GPU context exists.
#[pyfunction]
fn private_runtime_dir() -> Option<PathBuf> {
    swarmtwin::private_runtime_dir()
}

/// The built-in scenarios.
#[pyfunction]
fn builtin_scenarios() -> Vec<&'static str> {
    swarm::BUILTIN.to_vec()
}

/// The resolved config of a scenario (with overrides) as JSON text.
#[pyfunction]
#[pyo3(signature = (scenario, config=None))]
fn scenario_config(scenario: &str, config: Option<&str>) -> PyResult<String> {
    let s = self::scenario(scenario, config)?;
    serde_json::to_string(s.config()).map_err(value_error)
}

/// The config fields of a scenario as dotted paths (`fission.n_sub`, ...), sorted: what sweeps may vary.
#[pyfunction]
fn config_fields(scenario: &str) -> PyResult<Vec<String>> {
    fn walk(prefix: &str, t: &toml::Table, out: &mut Vec<String>) {
        for (k, v) in t {
            let path = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match v {
                toml::Value::Table(inner) => walk(&path, inner, out),
                _ => out.push(path),
            }
        }
    }
    let s = self::scenario(scenario, None)?;
    let t = toml::Table::try_from(s.config()).map_err(value_error)?;
    let mut out = Vec::new();
    walk("", &t, &mut out);
    out.sort();
    Ok(out)
}

/// The numeric metrics a run of `scenario` writes (`metrics.json`), sorted.
#[pyfunction]
fn metric_names(scenario: &str) -> PyResult<Vec<String>> {
    Ok(swarm::output::metric_names(
        self::scenario(scenario, None)?.as_ref(),
    ))
}

/// The acceptance checks of `scenario` (its `[expect]` over the built-in's) with `expect` (a JSON table) over
/// them, evaluated over `runs` (JSON list of `[seed, metrics]`): the verdict as JSON text (`verdict` crate).
#[pyfunction]
#[pyo3(signature = (scenario, runs, expect=None, name="runs"))]
fn evaluate_checks(
    scenario: &str,
    runs: &str,
    expect: Option<&str>,
    name: &str,
) -> PyResult<String> {
    let mut table = swarm::expectations(scenario).map_err(value_error)?;
    if let Some(e) = expect {
        swarm::merge_expectations(&mut table, overrides(Some(e))?);
    }
    let known = swarm::output::metric_names(self::scenario(scenario, None)?.as_ref());
    let checks = verdict::Checks::parse(&table, &known).map_err(value_error)?;
    let seeds: Vec<(u64, serde_json::Value)> = serde_json::from_str(runs).map_err(value_error)?;
    let v = verdict::Verdict::evaluate(
        &checks,
        &[verdict::RunGroup {
            name: name.to_string(),
            seeds,
        }],
    );
    serde_json::to_string(&v).map_err(value_error)
}

/// A metric's spread over runs (`swarm::stats::Spread`: n, mean, std, ci95, median, min, max, values) as JSON.
#[pyfunction]
fn spread(values: Vec<f64>) -> PyResult<String> {
    serde_json::to_string(&swarm::stats::Spread::of(values)).map_err(value_error)
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Confrontation>()?;
    m.add_class::<VecConfrontation>()?;
    m.add_class::<Swarm>()?;
    m.add_class::<Site>()?;
    m.add_class::<Policy>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(colour_detector_onnx, m)?)?;
    m.add_function(wrap_pyfunction!(validate, m)?)?;
    m.add_function(wrap_pyfunction!(episode_seed, m)?)?;
    m.add_function(wrap_pyfunction!(builtin_scenarios, m)?)?;
    m.add_function(wrap_pyfunction!(private_runtime_dir, m)?)?;
    m.add_function(wrap_pyfunction!(scenario_config, m)?)?;
    m.add_function(wrap_pyfunction!(config_fields, m)?)?;
    m.add_function(wrap_pyfunction!(metric_names, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate_checks, m)?)?;
    m.add_function(wrap_pyfunction!(spread, m)?)?;
    m.add_function(wrap_pyfunction!(quadrotor::quadrotor_preset, m)?)?;
    m.add_function(wrap_pyfunction!(quadrotor::quadrotor_open_loop, m)?)?;
    m.add_function(wrap_pyfunction!(quadrotor::quadrotor_closed_loop, m)?)?;
    m.add("OBS_DIM", swarm::OBS_DIM)?;
    m.add("UAV_OBS_DIM", swarm::agents::UAV_OBS_DIM)?;
    m.add("REWARD_TERMS", ["sinr", "energy", "comm", "risk", "cost"])?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
