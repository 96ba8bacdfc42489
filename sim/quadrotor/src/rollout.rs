//! One vehicle flown through a sequence of commands, each held for `dt_cmd` seconds of fixed `dt_physics` steps:
//! what the peer tests against RotorPy, the closed-loop benchmarks and the Python bindings call.

use glam::DVec3;

use crate::body::{Body, BodyState};
use crate::controller::{ControllerState, Gains, Plant, Setpoint, control};
use crate::error::ParamError;
use crate::params::QuadParams;

/// The number of physics steps in one command period, or an error when `dt_physics` does not divide `dt_cmd`.
pub fn substeps(dt_cmd: f64, dt_physics: f64, field: &str) -> Result<usize, ParamError> {
    if !(dt_physics.is_finite() && dt_physics > 0.0) {
        return Err(ParamError::new(
            field,
            dt_physics,
            "must be a physics step > 0 (s)",
        ));
    }
    let n = (dt_cmd / dt_physics).round();
    if n < 1.0 || (n * dt_physics - dt_cmd).abs() > 1e-9 * dt_cmd.max(1.0) {
        return Err(ParamError::new(
            field,
            dt_physics,
            &format!(
                "must divide the step it runs in ({dt_cmd} s) a whole number of times, e.g. 0.001"
            ),
        ));
    }
    Ok(n as usize)
}

/// Open loop: commanded rotor speeds (rad/s) per period; returns the state after each period.
pub fn open_loop(
    params: &QuadParams,
    initial: BodyState,
    commands: &[[f64; 4]],
    dt_cmd: f64,
    dt_physics: f64,
) -> Result<Vec<BodyState>, ParamError> {
    params.validate()?;
    let n = substeps(dt_cmd, dt_physics, "dt_physics")?;
    let body = Body::new(params);
    let mut s = initial;
    Ok(commands
        .iter()
        .map(|c| {
            for _ in 0..n {
                body.step(&mut s, c, DVec3::ZERO, dt_physics);
            }
            s
        })
        .collect())
}

/// Closed loop: one setpoint per period through the cascaded controller; returns the state after each period.
pub fn closed_loop(
    params: &QuadParams,
    gains: &Gains,
    initial: BodyState,
    setpoints: &[Setpoint],
    dt_cmd: f64,
    dt_physics: f64,
) -> Result<Vec<BodyState>, ParamError> {
    params.validate()?;
    gains.validate()?;
    let n = substeps(dt_cmd, dt_physics, "dt_physics")?;
    let plant = Plant::new(params);
    let mut st = ControllerState::default();
    let mut s = initial;
    Ok(setpoints
        .iter()
        .map(|sp| {
            for _ in 0..n {
                let c = control(&plant, gains, &mut st, &s, sp, dt_physics);
                plant.body.step(&mut s, &c.rotors, DVec3::ZERO, dt_physics);
            }
            s
        })
        .collect())
}

/// Step-response figures of one axis: rise time (10 → 90 %), overshoot (fraction of the step), settling time (last
/// entry into ±2 % of the step), from samples `x` every `dt` seconds going from `x0` to `x1`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StepResponse {
    pub rise_time_s: f64,
    pub overshoot: f64,
    pub settling_time_s: f64,
}

pub fn step_response(x: &[f64], dt: f64, x0: f64, x1: f64) -> StepResponse {
    let span = x1 - x0;
    let frac = |v: f64| (v - x0) / span;
    let t10 = x.iter().position(|v| frac(*v) >= 0.1);
    let t90 = x.iter().position(|v| frac(*v) >= 0.9);
    let rise = match (t10, t90) {
        (Some(a), Some(b)) => (b - a) as f64 * dt,
        _ => f64::INFINITY,
    };
    let overshoot = x.iter().map(|v| frac(*v) - 1.0).fold(0.0, f64::max);
    let last_out = x.iter().rposition(|v| (frac(*v) - 1.0).abs() > 0.02);
    let settling = match last_out {
        Some(k) if k + 1 == x.len() => f64::INFINITY,
        Some(k) => (k + 1) as f64 * dt,
        None => 0.0,
    };
    StepResponse {
        rise_time_s: rise,
        overshoot,
        settling_time_s: settling,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::YawMode;

    #[test]
    fn a_physics_step_must_divide_the_period() {
        assert_eq!(substeps(0.01, 0.001, "f").unwrap(), 10);
        let e = substeps(0.01, 0.003, "vehicle.dt_physics").unwrap_err();
        assert_eq!(e.field(), "vehicle.dt_physics");
        assert!(e.to_string().contains("divide"), "{e}");
        assert!(substeps(0.01, 0.0, "f").is_err());
    }

    #[test]
    fn the_closed_loop_step_response_is_measured() {
        let p = QuadParams::airsim_generic();
        let s0 = BodyState::at_rest(DVec3::new(0.0, 0.0, 10.0), 0.0, p.hover_rotor_speed());
        let sp = Setpoint::Position {
            p: DVec3::new(1.0, 0.0, 10.0),
            yaw: YawMode::Angle(0.0),
        };
        let path = closed_loop(&p, &Gains::default(), s0, &vec![sp; 1000], 0.01, 0.001).unwrap();
        let x: Vec<f64> = path.iter().map(|s| s.p.x).collect();
        let r = step_response(&x, 0.01, 0.0, 1.0);
        assert!(r.rise_time_s > 0.5 && r.rise_time_s < 4.0, "{r:?}");
        assert!(r.overshoot < 0.15, "{r:?}");
        assert!(r.settling_time_s < 8.0, "{r:?}");
    }
}
