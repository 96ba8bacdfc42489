//! The rigid-body quadrotor from Python (`swarmtwin.quadrotor`): its presets, and one vehicle flown open loop
//! (rotor speeds) or closed loop (trajectory points through the cascaded controller). Thin over
//! `quadrotor::rollout`.

use glam::{DQuat, DVec3};
use pyo3::prelude::*;
use quadrotor::{BodyState, Gains, Preset, QuadParams, Setpoint, YawMode};

use crate::common::value_error;

fn preset(name: &str) -> PyResult<Preset> {
    serde_json::from_value(serde_json::Value::String(name.to_string())).map_err(|_| {
        value_error(format!(
            "unknown quadrotor preset {name:?}: use \"airsim_generic\" or \"crazyflie\""
        ))
    })
}

/// A preset's physical parameters and controller gains, as JSON `{"params": ..., "gains": ...}`.
#[pyfunction]
pub fn quadrotor_preset(name: &str) -> PyResult<String> {
    let p = preset(name)?;
    serde_json::to_string(&serde_json::json!({"params": p.params(), "gains": p.gains()}))
        .map_err(value_error)
}

/// The state tuple Python passes and gets back: (position, velocity, quaternion xyzw, body rates, rotor speeds).
type StateTuple = ([f64; 3], [f64; 3], [f64; 4], [f64; 3], [f64; 4]);

fn state(t: &StateTuple) -> BodyState {
    BodyState {
        p: DVec3::from_array(t.0),
        v: DVec3::from_array(t.1),
        q: DQuat::from_array(t.2).normalize(),
        w: DVec3::from_array(t.3),
        rotors: t.4,
    }
}

fn tuple(s: &BodyState) -> StateTuple {
    (
        s.p.to_array(),
        s.v.to_array(),
        s.q.to_array(),
        s.w.to_array(),
        s.rotors,
    )
}

/// A trajectory point: position, velocity and acceleration feed-forwards (ENU), yaw (rad).
type Point = ([f64; 3], [f64; 3], [f64; 3], f64);

fn params(json: &str) -> PyResult<QuadParams> {
    serde_json::from_str(json).map_err(|e| value_error(format!("quadrotor params: {e}")))
}

/// Open loop: each rotor-speed command (rad/s) held `dt_cmd` seconds; the states after each period.
#[pyfunction]
#[pyo3(signature = (params_json, initial, commands, dt_cmd, dt_physics = 0.001))]
pub fn quadrotor_open_loop(
    params_json: &str,
    initial: StateTuple,
    commands: Vec<[f64; 4]>,
    dt_cmd: f64,
    dt_physics: f64,
) -> PyResult<Vec<StateTuple>> {
    let p = params(params_json)?;
    let out = quadrotor::rollout::open_loop(&p, state(&initial), &commands, dt_cmd, dt_physics)
        .map_err(value_error)?;
    Ok(out.iter().map(tuple).collect())
}

/// Closed loop: trajectory points (position, velocity and acceleration feed-forwards, yaw; ENU, rad) each held `dt_cmd` seconds,
/// flown by the cascaded controller with `gains_json`; the states after each period.
#[pyfunction]
#[pyo3(signature = (params_json, gains_json, initial, points, dt_cmd, dt_physics = 0.001))]
pub fn quadrotor_closed_loop(
    params_json: &str,
    gains_json: &str,
    initial: StateTuple,
    points: Vec<Point>,
    dt_cmd: f64,
    dt_physics: f64,
) -> PyResult<Vec<StateTuple>> {
    let p = params(params_json)?;
    let g: Gains = serde_json::from_str(gains_json)
        .map_err(|e| value_error(format!("quadrotor gains: {e}")))?;
    let sps: Vec<Setpoint> = points
        .iter()
        .map(|(p, v, a, yaw)| Setpoint::Track {
            p: DVec3::from_array(*p),
            v: DVec3::from_array(*v),
            a: DVec3::from_array(*a),
            yaw: YawMode::Angle(*yaw),
        })
        .collect();
    let out = quadrotor::rollout::closed_loop(&p, &g, state(&initial), &sps, dt_cmd, dt_physics)
        .map_err(value_error)?;
    Ok(out.iter().map(tuple).collect())
}
