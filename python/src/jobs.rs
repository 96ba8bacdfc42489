//! The CLI's jobs from Python: `simulate` (with a Python detector) and `validate`, and Mesa's runtime folder.

use std::path::PathBuf;
use std::sync::Arc;

use crate::common::*;
use crate::detector;
use clap::Parser;
use numpy::ndarray::Array2;
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

/// The trajectories of a run as columns: `(t, kind, id, group, position [M,3], velocity [M,3])`.
pub(crate) type Columns<'py> = (
    Bound<'py, PyArray1<f64>>,
    Vec<&'static str>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
);

pub(crate) fn columns<'py>(
    py: Python<'py>,
    rows: &[swarm::run::TrajectoryRow],
) -> PyResult<Columns<'py>> {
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
pub(crate) fn simulate<'py>(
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

/// One run of a plan (`swarmtwin::simulate::fly_plan` on Ray): `args` is the run's arguments as the plan file's
/// JSON carries them; the run folder is written to `output` (in place of the one in `args`, which is the driver's).
/// Returns `metrics.json`'s text.
#[pyfunction]
pub(crate) fn fly(py: Python<'_>, args: &str, output: PathBuf) -> PyResult<String> {
    let mut a: swarmtwin::simulate::Args =
        serde_json::from_str(args).map_err(|e| value_error(format!("a run of the plan: {e}")))?;
    a.output = output;
    a.no_progress = true;
    let metrics = interruptible(py, move || swarmtwin::simulate::run(a))?;
    serde_json::to_string(&metrics).map_err(value_error)
}

#[derive(Parser)]
#[command(name = "swarmtwin.validate", no_binary_name = true)]
pub(crate) struct ValidateCli {
    #[command(flatten)]
    args: swarmtwin::validate::Args,
}

/// `swarmtwin validate` with the CLI's arguments (`["IMAGES", "-o", "OUT", ...]`); returns `report.json` text.
#[pyfunction]
#[pyo3(signature = (argv, verbose=0))]
pub(crate) fn validate(py: Python<'_>, argv: Vec<String>, verbose: u8) -> PyResult<String> {
    let cli = ValidateCli::try_parse_from(argv).map_err(|e| value_error(e.render()))?;
    let report = interruptible(py, move || swarmtwin::validate::run(cli.args, verbose))?.report;
    serde_json::to_string(&report).map_err(value_error)
}

/// The private runtime folder Mesa needs when `XDG_RUNTIME_DIR` is unset or invalid (the CLI's), else None; the
/// package puts it into `os.environ` on import, before any GPU context exists.
#[pyfunction]
pub(crate) fn private_runtime_dir() -> Option<PathBuf> {
    swarmtwin::private_runtime_dir()
}
