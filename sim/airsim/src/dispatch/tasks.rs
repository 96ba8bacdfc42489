//! Motion calls as tasks (`shared/design/airsim-rpc.md` §5): each answers when its motion ends (`true`), times
//! out or is preempted by a newer motion call on the same vehicle (`false`); the low-level calls (velocities,
//! angles, rates, throttles) hold their command for their duration.

use super::*;

/// Start a motion task on vehicle `i`: it preempts the running one (which then answers false).
pub(super) fn begin(w: &mut World, i: usize) -> u64 {
    w.vehicles[i].task += 1;
    w.vehicles[i].task
}

/// Run a motion task until `step` says it is done (`Some(result)`), `timeout` sim seconds pass (false) or a newer
/// task preempts it (false). `step` sets the vehicle's setpoint; without API control setpoints are ignored but the
/// call still lasts as long.
async fn run_task(
    shared: &Arc<Shared>,
    i: usize,
    reserved: Option<u64>,
    timeout: f64,
    mut step: impl FnMut(&mut World, usize, f64) -> Option<bool> + Send,
) -> ArgResult<Value> {
    let (task, t0) = {
        let mut w = shared.world();
        let task = reserved.unwrap_or_else(|| begin(&mut w, i));
        (task, w.t)
    };
    loop {
        {
            let mut w = shared.world();
            if i >= w.vehicles.len() || w.vehicles[i].task != task {
                return Ok(Value::Boolean(false));
            }
            let elapsed = w.t - t0;
            if elapsed > timeout {
                return Ok(Value::Boolean(false));
            }
            let controlled = w.vehicles[i].api_control;
            let saved = w.vehicles[i].setpoint;
            let r = step(&mut w, i, elapsed);
            if !controlled {
                if w.vehicles[i].setpoint != saved {
                    tracing::warn!(
                        "{}: requestApiControl() must be called before using API control",
                        w.vehicles[i].name
                    );
                }
                w.vehicles[i].setpoint = saved;
            }
            if let Some(done) = r {
                return Ok(Value::Boolean(done));
            }
        }
        shared.tick().await;
    }
}

/// A low-level motion call's setpoint in the scene frame, and its duration. The wire carries AirSim's frames: roll
/// and pitch (and their rates) in FRD, yaw in NED, z in the vehicle's local NED; throttle and PWMs in [0, 1].
fn low_level(
    shared: &Arc<Shared>,
    method: &str,
    p: &[Value],
    i: usize,
) -> ArgResult<(quadrotor::Setpoint, f64)> {
    use quadrotor::{Setpoint as Q, YawMode};
    let w = shared.world();
    needs_quadrotor(&w, method)?;
    let n = |k: usize, what: &str| t::number(&p[k], what);
    let unit = |k: usize, what: &str| -> ArgResult<f64> {
        let x = n(k, what)?;
        if (0.0..=1.0).contains(&x) {
            Ok(x)
        } else {
            Err(format!("{what}: must be in [0, 1], got {x}"))
        }
    };
    let z_enu = |z: f64| {
        w.frame()
            .enu(DVec3::new(0.0, 0.0, z) + w.vehicles[i].spawn_ned)
            .z
    };
    let duration = n(4, "duration")?;
    let sp = match method {
        "moveByMotorPWMs" => {
            let pwm = [
                unit(0, "front_right_pwm")?,
                unit(1, "rear_left_pwm")?,
                unit(2, "front_left_pwm")?,
                unit(3, "rear_right_pwm")?,
            ];
            let slots = w.rotor_slots().unwrap_or([0, 1, 2, 3]);
            let mut by_rotor = [0.0; 4];
            for (slot, &k) in slots.iter().enumerate() {
                by_rotor[k] = pwm[slot];
            }
            Q::Motors(by_rotor)
        }
        "moveByAngleRatesThrottle" | "moveByAngleRatesZ" => {
            let rates = ned::rates_frd_to_flu(DVec3::new(
                n(0, "roll_rate")?,
                n(1, "pitch_rate")?,
                n(2, "yaw_rate")?,
            ));
            if method.ends_with('Z') {
                Q::RatesZ {
                    rates,
                    z: z_enu(n(3, "z")?),
                }
            } else {
                Q::Rates {
                    rates,
                    throttle: unit(3, "throttle")?,
                }
            }
        }
        _ => {
            let rate = method.contains("Yawrate");
            let (roll, pitch, third) = (
                n(0, "roll")?,
                n(1, "pitch")?,
                n(2, if rate { "yaw_rate" } else { "yaw" })?,
            );
            let (roll, pitch, yaw_enu) =
                ned::euler_ned_to_enu(roll, pitch, if rate { 0.0 } else { third });
            let yaw = if rate {
                // Clockwise in NED is negative about ENU z.
                YawMode::Rate(-third)
            } else {
                YawMode::Angle(yaw_enu)
            };
            if method.ends_with('Z') {
                Q::AttitudeZ {
                    roll,
                    pitch,
                    yaw,
                    z: z_enu(n(3, "z")?),
                }
            } else {
                Q::Attitude {
                    roll,
                    pitch,
                    yaw,
                    throttle: unit(3, "throttle")?,
                }
            }
        }
    };
    Ok((sp, duration))
}

/// Local NED target of vehicle `i` -> scene ENU.
fn local_to_enu(w: &World, i: usize, p: DVec3) -> DVec3 {
    w.frame().enu(p + w.vehicles[i].spawn_ned)
}

/// The velocity to fly toward `target` at `speed`, slowing over the last metres.
fn toward(from: DVec3, target: DVec3, speed: f64) -> DVec3 {
    let d = target - from;
    let dist = d.length();
    if dist < 1e-9 {
        return DVec3::ZERO;
    }
    d / dist * speed.min(dist * 1.5)
}

pub(super) async fn motion(
    shared: &Arc<Shared>,
    method: &str,
    p: &[Value],
    reserved: Option<u64>,
) -> ArgResult<Value> {
    let vehicle_arg = &p[p.len() - 1];
    let i = {
        let w = shared.world();
        let i = vehicle(&w, vehicle_arg)?;
        controllable(&w, i)?;
        i
    };
    match method {
        "takeoff" => {
            let timeout = t::number(&p[0], "timeout_sec")?;
            let target = {
                let w = shared.world();
                let v = &w.vehicles[i];
                if v.velocity().length() > 0.05 && v.landed_state == 1 {
                    return Err("the vehicle is moving; takeoff needs it at rest".into());
                }
                v.position() + DVec3::Z * 2.0
            };
            run_task(shared, i, reserved, timeout, move |w, i, _| {
                let v = &mut w.vehicles[i];
                let heading = v.state.psi;
                v.setpoint = Setpoint::Hold {
                    position: target,
                    heading,
                };
                if v.position().distance(target) < 0.15 {
                    v.landed_state = 1;
                    return Some(true);
                }
                if v.api_control {
                    v.landed_state = 1;
                }
                None
            })
            .await
        }
        "land" => {
            let timeout = t::number(&p[0], "timeout_sec")?;
            let mut slow = 0;
            run_task(shared, i, reserved, timeout, move |w, i, _| {
                let ground = {
                    let p = w.vehicles[i].position();
                    w.obstacles.ground_z(p.x as f32, p.y as f32) as f64
                };
                let v = &mut w.vehicles[i];
                v.setpoint = Setpoint::Velocity(DVec3::new(0.0, 0.0, -1.0));
                if v.state.h <= ground + 0.02 && v.state.hdot.abs() <= 0.05 {
                    slow += 1;
                } else {
                    slow = 0;
                }
                if slow > 10 {
                    v.setpoint = Setpoint::Idle;
                    v.state.v = 0.0;
                    v.landed_state = 0;
                    return Some(true);
                }
                None
            })
            .await
        }
        "hover" => {
            let mut w = shared.world();
            if reserved.is_none() {
                begin(&mut w, i);
            }
            let v = &mut w.vehicles[i];
            if v.api_control {
                v.setpoint = Setpoint::Hold {
                    position: v.position(),
                    heading: v.state.psi,
                };
            }
            Ok(Value::Boolean(true))
        }
        "moveByVelocity"
        | "moveByVelocityBodyFrame"
        | "moveByVelocityZ"
        | "moveByVelocityZBodyFrame" => {
            let a = t::number(&p[0], "vx")?;
            let b = t::number(&p[1], "vy")?;
            let c = t::number(&p[2], if method.contains('Z') { "z" } else { "vz" })?;
            let duration = t::number(&p[3], "duration")?;
            let drivetrain = t::integer(&p[4], "drivetrain")?;
            let (is_rate, yaw_or_rate) = t::arg_yaw_mode(&p[5], "yaw_mode")?;
            if duration <= 0.0 {
                return Ok(Value::Boolean(!method.contains('Z')));
            }
            // The rigid body honours the yaw mode (degrees; NED: clockwise from north, a rate clockwise seen from
            // above) and ForwardOnly (drivetrain 1: face the direction of flight); the autopilot model always does
            // the latter.
            let quad_yaw = shared.world().is_quadrotor().then(|| {
                use quadrotor::YawMode;
                if drivetrain == 1 {
                    YawMode::FaceVelocity
                } else if is_rate {
                    YawMode::Rate(-yaw_or_rate.to_radians())
                } else {
                    YawMode::Angle(ned::yaw_ned_to_enu(yaw_or_rate.to_radians()))
                }
            });
            let body = method.ends_with("BodyFrame");
            run_task(shared, i, reserved, f64::INFINITY, move |w, i, elapsed| {
                let spawn = w.vehicles[i].spawn_ned;
                let f = w.frame();
                let v = &mut w.vehicles[i];
                // Body frame: rotate (forward, right) by the yaw into (north, east).
                let (n, e) = if body {
                    let yaw = ned::yaw_enu_to_ned(v.state.psi);
                    (a * yaw.cos() - b * yaw.sin(), a * yaw.sin() + b * yaw.cos())
                } else {
                    (a, b)
                };
                let vel =
                    ned::ned_to_enu(DVec3::new(n, e, if method.contains('Z') { 0.0 } else { c }));
                let z = f.enu(DVec3::new(0.0, 0.0, c) + spawn).z;
                v.setpoint = match (quad_yaw, method.contains('Z')) {
                    (Some(yaw), true) => Setpoint::Low(quadrotor::Setpoint::VelocityZ {
                        vx: vel.x,
                        vy: vel.y,
                        z,
                        yaw,
                    }),
                    (Some(yaw), false) => {
                        Setpoint::Low(quadrotor::Setpoint::Velocity { v: vel, yaw })
                    }
                    (None, true) => Setpoint::VelocityZ {
                        vxy: [vel.x, vel.y],
                        z,
                    },
                    (None, false) => Setpoint::Velocity(vel),
                };
                if v.api_control {
                    v.landed_state = 1;
                }
                (elapsed >= duration).then_some(true)
            })
            .await
        }
        "moveToPosition" | "moveOnPath" | "moveToZ" => {
            let (path, speed, timeout, lookahead) = match method {
                "moveToPosition" => (
                    vec![DVec3::new(
                        t::number(&p[0], "x")?,
                        t::number(&p[1], "y")?,
                        t::number(&p[2], "z")?,
                    )],
                    t::number(&p[3], "velocity")?,
                    t::number(&p[4], "timeout_sec")?,
                    t::number(&p[7], "lookahead")?,
                ),
                "moveOnPath" => {
                    let path = t::arg_array(&p[0], "path", t::arg_vector3r)?;
                    (
                        path,
                        t::number(&p[1], "velocity")?,
                        t::number(&p[2], "timeout_sec")?,
                        t::number(&p[5], "lookahead")?,
                    )
                }
                _ => {
                    let z = t::number(&p[0], "z")?;
                    let here = {
                        let w = shared.world();
                        w.frame().global_ned(w.vehicles[i].position()) - w.vehicles[i].spawn_ned
                    };
                    (
                        vec![DVec3::new(here.x, here.y, z)],
                        t::number(&p[1], "velocity")?,
                        t::number(&p[2], "timeout_sec")?,
                        t::number(&p[4], "lookahead")?,
                    )
                }
            };
            if lookahead == 0.0 {
                return Err("lookahead: 0 is not allowed (use -1 for automatic)".into());
            }
            if speed.is_nan() || speed <= 0.0 {
                return Err(format!("velocity: must be positive, got {speed}"));
            }
            if path.is_empty() {
                return Ok(Value::Boolean(true));
            }
            let targets: Vec<DVec3> = {
                let w = shared.world();
                path.iter().map(|&q| local_to_enu(&w, i, q)).collect()
            };
            let mut k = 0;
            run_task(shared, i, reserved, timeout, move |w, i, _| {
                let v = &mut w.vehicles[i];
                let here = v.position();
                // Carrot following: the next waypoint once within 1 m of the current one; arrival within 0.5 m.
                while k + 1 < targets.len() && here.distance(targets[k]) < 1.0 {
                    k += 1;
                }
                let goal = targets[k];
                if k + 1 == targets.len() && here.distance(goal) < 0.5 {
                    v.setpoint = Setpoint::Hold {
                        position: goal,
                        heading: v.state.psi,
                    };
                    return Some(true);
                }
                v.setpoint = Setpoint::Velocity(toward(here, goal, speed));
                if v.api_control {
                    v.landed_state = 1;
                }
                None
            })
            .await
        }
        m if LOW_LEVEL.contains(&m) => {
            let (sp, duration) = low_level(shared, method, p, i)?;
            run_task(shared, i, reserved, f64::INFINITY, move |w, i, elapsed| {
                let v = &mut w.vehicles[i];
                v.setpoint = Setpoint::Low(sp);
                if v.api_control {
                    v.landed_state = 1;
                }
                (elapsed >= duration).then_some(true)
            })
            .await
        }
        "rotateToYaw" => {
            let target = ned::yaw_ned_to_enu(t::number(&p[0], "yaw")?.to_radians());
            let timeout = t::number(&p[1], "timeout_sec")?;
            let margin = t::number(&p[2], "margin")?.to_radians().max(1e-3);
            let hold = shared.world().vehicles[i].position();
            run_task(shared, i, reserved, timeout, move |w, i, _| {
                let v = &mut w.vehicles[i];
                v.setpoint = Setpoint::Hold {
                    position: hold,
                    heading: target,
                };
                (swarm::autopilot::wrap_pi(v.state.psi - target).abs() <= margin).then_some(true)
            })
            .await
        }
        "rotateByYawRate" => {
            // Clockwise in NED is clockwise seen from above: negative in ENU.
            let rate = -t::number(&p[0], "yaw_rate")?.to_radians();
            let duration = t::number(&p[1], "duration")?;
            let hold = shared.world().vehicles[i].position();
            run_task(shared, i, reserved, f64::INFINITY, move |w, i, elapsed| {
                let dt = w.cfg.dt;
                let v = &mut w.vehicles[i];
                v.setpoint = Setpoint::Hold {
                    position: hold,
                    heading: v.state.psi + rate * dt,
                };
                (elapsed >= duration).then_some(true)
            })
            .await
        }
        other => Err(format!("{other} is not implemented")),
    }
}
