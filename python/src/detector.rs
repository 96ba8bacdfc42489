//! A Python callable as camera perception's detector: `f(rgb, depth, cameras) -> boxes`, called once per
//! perception tick with every UAV's frame (the GIL held only for the call). `rgb` is uint8 `[N, H, W, 3]`, `depth`
//! float32 `[N, H, W]` (distance along each pixel's ray in metres, 0 for the sky), `cameras` a list of N dicts
//! (`uav`, `t`, `width`, `height`, `fx`, `fy`, `cx`, `cy`, `rotation` (camera-from-world, OpenCV axes),
//! `translation`, `centre` (scene ENU)). It returns N box lists, each box `[x0, y0, x1, y1]` in pixels, optionally
//! followed by a score and a class; boxes become detections exactly as an `onnx:` model's do.

use std::sync::{Arc, Mutex};

use numpy::PyArray1;
use numpy::PyArrayMethods;
use perception::detector::boxes::blobs_of_boxes;
use perception::detector::{Blob, Detector, DetectorError, FrameInput, PixelBox};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::common::value_error;

/// Where a callable's exception waits for the caller of `simulate` (raised as itself, the tick noted on it).
pub type Raised = Arc<Mutex<Option<(PyErr, String)>>>;

pub struct PyDetector {
    pub f: Py<PyAny>,
    pub name: String,
    pub raised: Raised,
}

fn camera_dict<'py>(py: Python<'py>, f: &FrameInput<'_>) -> PyResult<Bound<'py, PyDict>> {
    let c = f.camera;
    let d = PyDict::new(py);
    d.set_item("uav", f.uav)?;
    d.set_item("t", f.t)?;
    d.set_item("width", c.width)?;
    d.set_item("height", c.height)?;
    d.set_item("fx", c.fx)?;
    d.set_item("fy", c.fy)?;
    d.set_item("cx", c.cx)?;
    d.set_item("cy", c.cy)?;
    let r = c.rot_cw.transpose().to_cols_array_2d(); // rows of camera-from-world
    d.set_item("rotation", r.to_vec())?;
    d.set_item("translation", c.t_cw.to_array().to_vec())?;
    d.set_item("centre", c.centre().to_array().to_vec())?;
    Ok(d)
}

/// One returned box row as a [`PixelBox`], or why it is not one.
fn pixel_box(row: &[f64]) -> Result<PixelBox, String> {
    if !(4..=6).contains(&row.len()) {
        return Err(format!(
            "a box has {} values; give [x0, y0, x1, y1] with an optional score and class",
            row.len()
        ));
    }
    let class = row.get(5).copied().unwrap_or(0.0);
    if !(class >= 0.0 && class.fract() == 0.0) {
        return Err(format!(
            "a box's class {class} is not a non-negative integer"
        ));
    }
    let b = PixelBox {
        x0: row[0] as f32,
        y0: row[1] as f32,
        x1: row[2] as f32,
        y1: row[3] as f32,
        score: row.get(4).copied().unwrap_or(1.0) as f32,
        class: class as usize,
    };
    match b.problem() {
        Some(p) => Err(p),
        None => Ok(b),
    }
}

impl PyDetector {
    fn call(
        &self,
        frames: &[FrameInput<'_>],
    ) -> Result<Vec<Vec<PixelBox>>, (Option<PyErr>, String)> {
        let n = frames.len();
        let Some(first) = frames.first() else {
            return Ok(Vec::new());
        };
        let (w, h) = (first.camera.width as usize, first.camera.height as usize);
        // The arrays' contents outside the GIL.
        let mut rgb = Vec::with_capacity(n * w * h * 3);
        let mut depth = Vec::with_capacity(n * w * h);
        for f in frames {
            rgb.extend(f.rgb.iter().flat_map(|p| {
                p.to_array()
                    .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
            }));
            depth.extend_from_slice(f.distance);
        }
        Python::attach(|py| {
            let fail = |e: PyErr| (Some(e), String::new());
            let rgb = PyArray1::from_vec(py, rgb)
                .reshape([n, h, w, 3])
                .map_err(fail)?;
            let depth = PyArray1::from_vec(py, depth)
                .reshape([n, h, w])
                .map_err(fail)?;
            let cams: Vec<Bound<'_, PyDict>> = frames
                .iter()
                .map(|f| camera_dict(py, f))
                .collect::<PyResult<_>>()
                .map_err(fail)?;
            let out = self.f.bind(py).call1((rgb, depth, cams)).map_err(fail)?;
            let lists: Vec<Vec<Vec<f64>>> = out.extract().map_err(|e: PyErr| {
                (
                    None,
                    format!(
                        "returned {} (not a list of box lists: {e}); return one list of [x0, y0, x1, y1(, score, class)] per camera",
                        out.get_type().name().map_or("?".into(), |n| n.to_string())
                    ),
                )
            })?;
            if lists.len() != n {
                return Err((
                    None,
                    format!(
                        "returned {} box lists for {n} cameras (one per camera)",
                        lists.len()
                    ),
                ));
            }
            lists
                .iter()
                .enumerate()
                .map(|(i, rows)| {
                    rows.iter()
                        .map(|r| pixel_box(r).map_err(|e| (None, format!("camera {i}: {e}"))))
                        .collect()
                })
                .collect()
        })
    }
}

impl Detector for PyDetector {
    fn name(&self) -> String {
        format!("python:{}", self.name)
    }

    fn detect(&mut self, frames: &[FrameInput<'_>]) -> Result<Vec<Vec<Blob>>, DetectorError> {
        let t = frames.first().map_or(0.0, |f| f.t);
        let boxes = self.call(frames).map_err(|(err, message)| {
            let message = match err {
                Some(e) => {
                    let text = e.to_string();
                    let note = format!("raised by the detector {} at t = {t} s", self.name());
                    *self.raised.lock().unwrap_or_else(|p| p.into_inner()) = Some((e, note));
                    format!("raised {text}")
                }
                None => message,
            };
            DetectorError::Failed {
                detector: self.name(),
                t,
                message,
            }
        })?;
        Ok(blobs_of_boxes(frames, boxes))
    }
}

/// The bytes of a fixed-weight ONNX detector in the YOLOv8 layout
/// (`perception::detector::onnx_model::colour_model`): per `stride` cell, how closely its best pixel matches
/// `colour`. A model with known outputs, to check the `onnx:` path end to end.
#[pyfunction]
#[pyo3(signature = (width, height, stride=4, colour=(0.12, 0.12, 0.14), tolerance=0.1, box_px=8.0))]
pub(crate) fn colour_detector_onnx<'py>(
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
