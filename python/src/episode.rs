//! What the environments share: where an environment is in its episode, and the top view of its world.

use crate::common::*;
use numpy::{PyArray1, PyArray3, PyArrayMethods};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

/// Where an environment is in its episode: `step()` is allowed between `reset()` and the episode's end.
#[derive(Default)]
pub(crate) struct Episode {
    pub(crate) started: bool,
    pub(crate) done: bool,
}

impl Episode {
    pub(crate) fn check_step(&self) -> PyResult<()> {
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

    pub(crate) fn reset(&mut self) {
        *self = Self {
            started: true,
            done: false,
        };
    }
}

pub(crate) fn top_view<'py>(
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
