//! The method table (`shared/design/airsim-rpc.md` §5) and rpclib's error strings (§6). Every handler reads its
//! positional arguments leniently (`types.rs`), works in the scene frame through `ned.rs`, and answers with exactly
//! AirSim's structs. Motion calls run as tasks that answer when the motion ends (`true`), times out or is preempted
//! by a newer motion call on the same vehicle (`false`).

use std::sync::Arc;

use glam::{DQuat, DVec3};
use rmpv::Value;

use crate::ned;
use crate::shared::{Dialect, Shared, vehicle};
use crate::types::{self as t, ArgResult};
use crate::world::{Setpoint, World};

mod tasks;

use tasks::{begin, motion};

/// Allowed argument counts; the dual-arity Cosys methods accept both.
fn arity(method: &str) -> Option<&'static [usize]> {
    Some(match method {
        "ping"
        | "getServerVersion"
        | "getMinRequiredClientVersion"
        | "listVehicles"
        | "simIsPaused"
        | "reset"
        | "getSettingsString" => &[0],
        "isApiControlEnabled"
        | "getRotorStates"
        | "getMultirotorState"
        | "simGetGroundTruthKinematics"
        | "simGetVehiclePose"
        | "simGetCollisionInfo"
        | "simPause"
        | "simContinueForTime"
        | "simContinueForFrames"
        | "cancelLastTask"
        | "getHomeGeoPoint"
        | "simSetWind"
        | "hover" => &[1],
        "simGetObjectPose" => &[1, 2],
        "enableApiControl"
        | "armDisarm"
        | "takeoff"
        | "land"
        | "getImuData"
        | "getBarometerData"
        | "getMagnetometerData"
        | "getGpsData"
        | "getDistanceSensorData"
        | "getLidarData" => &[2],
        "simGetImages" => &[3, 2],
        "simSetVehiclePose" | "simSetTraceLine" | "rotateByYawRate" => &[3],
        "simGetImage" | "simAddVehicle" | "rotateToYaw" => &[4],
        "moveByVelocity"
        | "moveByVelocityZ"
        | "moveByVelocityBodyFrame"
        | "moveByVelocityZBodyFrame"
        | "moveToZ" => &[7],
        "moveOnPath" => &[8],
        "moveToPosition" => &[10],
        m if LOW_LEVEL.contains(&m) => &[6],
        _ => return None,
    })
}

/// The motion calls below the velocity level (six arguments each): only the rigid-body quadrotor flies them.
const LOW_LEVEL: [&str; 7] = [
    "moveByMotorPWMs",
    "moveByAngleRatesThrottle",
    "moveByAngleRatesZ",
    "moveByRollPitchYawThrottle",
    "moveByRollPitchYawZ",
    "moveByRollPitchYawrateThrottle",
    "moveByRollPitchYawrateZ",
];

/// The calls that run as motion tasks (and preempt each other per vehicle): these and [`LOW_LEVEL`].
const MOTION: [&str; 12] = [
    "takeoff",
    "land",
    "hover",
    "moveByVelocity",
    "moveByVelocityZ",
    "moveByVelocityBodyFrame",
    "moveByVelocityZBodyFrame",
    "moveToPosition",
    "moveOnPath",
    "moveToZ",
    "rotateToYaw",
    "rotateByYawRate",
];

/// Preemption follows arrival order: the server calls this for each request as it is read, before the request's
/// task starts, so that of two motion calls that arrive together the later one always wins. Returns the task number
/// reserved on the vehicle (motion calls only).
pub fn reserve(shared: &Shared, method: &str, params: &[Value]) -> Option<u64> {
    let motion = MOTION.contains(&method) || LOW_LEVEL.contains(&method);
    if !motion || !arity(method)?.contains(&params.len()) {
        return None;
    }
    let mut w = shared.world();
    let i = vehicle(&w, params.last()?).ok()?;
    Some(begin(&mut w, i))
}

/// Run one call; `Err` is the exact error string the client sees.
pub async fn call(shared: &Arc<Shared>, method: &str, params: &[Value]) -> Result<Value, String> {
    let reserved = reserve(shared, method, params);
    call_reserved(shared, method, params, reserved).await
}

/// [`call`] with the task number [`reserve`] gave this request when it arrived.
pub async fn call_reserved(
    shared: &Arc<Shared>,
    method: &str,
    params: &[Value],
    reserved: Option<u64>,
) -> Result<Value, String> {
    let n = params.len();
    let Some(allowed) = arity(method) else {
        return Err(format!(
            "rpclib: server could not find function '{method}' with argument count {n}."
        ));
    };
    if !allowed.contains(&n) {
        return Err(format!(
            "rpclib: Function '{method}' was called with an invalid number of arguments. Expected: {}, got: {n}",
            allowed[0]
        ));
    }
    handle(shared, method, params, reserved).await.map_err(|what| {
        format!(
            "rpclib: function '{method}' (called with {n} arg(s)) threw an exception. The exception contained this information: {what}."
        )
    })
}

/// Commands may not steer a vehicle the swarm logic flies.
fn controllable(w: &World, i: usize) -> ArgResult<()> {
    if w.vehicles[i].autonomous {
        return Err(format!(
            "'{}' is autonomous (flown by the {} swarm logic, \"Autonomous\": true in settings): scripts can observe it, not command it",
            w.vehicles[i].name, w.scenario
        ));
    }
    Ok(())
}

/// The vehicle's kinematics in its local NED frame; with the quadrotor, the rigid body's attitude and body rates
/// (the autopilot model is level, without rates).
fn kinematics(w: &World, i: usize) -> t::Kinematics {
    let v = &w.vehicles[i];
    let f = w.frame();
    let (q_enu, w_flu) = match &w.fleet {
        Some(fl) => (fl.q[i], fl.w[i]),
        None => (ned::level_attitude_enu(v.state.psi), DVec3::ZERO),
    };
    t::Kinematics {
        position: f.global_ned(v.position()) - v.spawn_ned,
        orientation: ned::attitude_enu_to_ned(q_enu),
        linear_velocity: ned::enu_to_ned(v.velocity()),
        angular_velocity: ned::rates_flu_to_frd(w_flu),
        linear_acceleration: ned::enu_to_ned(v.accel),
        angular_acceleration: DVec3::ZERO,
    }
}

/// The low-level calls need the rigid body: an error saying so on the autopilot model.
fn needs_quadrotor(w: &World, method: &str) -> ArgResult<()> {
    if w.is_quadrotor() {
        Ok(())
    } else {
        Err(format!(
            "{method}: the autopilot vehicle model has no attitude or rotors to command; start the server with \
             `swarmtwin serve --vehicle quadrotor`"
        ))
    }
}

fn collision(w: &World, i: usize) -> t::Collision {
    let v = &w.vehicles[i];
    let f = w.frame();
    let local = |p: DVec3| f.global_ned(p) - v.spawn_ned;
    match &v.collision {
        Some(c) => t::Collision {
            has_collided: true,
            penetration_depth: 0.0,
            time_stamp: c.time_ns,
            normal: ned::enu_to_ned(c.normal_enu),
            impact_point: local(c.position_enu),
            position: local(c.position_enu),
            object_name: c.object_name.clone(),
            object_id: c.object_id,
        },
        None => t::Collision {
            object_id: -1,
            ..Default::default()
        },
    }
}

async fn handle(
    shared: &Arc<Shared>,
    method: &str,
    p: &[Value],
    reserved: Option<u64>,
) -> ArgResult<Value> {
    let versions = match shared.dialect {
        Dialect::AirSim => 1,
        Dialect::Cosys => 4,
    };
    match method {
        "ping" => Ok(Value::Boolean(true)),
        "getServerVersion" | "getMinRequiredClientVersion" => Ok(Value::from(versions)),
        "getSettingsString" => Ok(Value::from(shared.settings_json.as_str())),
        "listVehicles" => {
            let w = shared.world();
            let mut names: Vec<String> = w.vehicles.iter().map(|v| v.name.clone()).collect();
            names.sort();
            Ok(Value::Array(names.into_iter().map(Value::from).collect()))
        }
        "enableApiControl" => {
            let on = t::boolean(&p[0], "is_enabled")?;
            let mut w = shared.world();
            let i = vehicle(&w, &p[1])?;
            controllable(&w, i)?;
            w.vehicles[i].api_control = on;
            Ok(Value::Nil)
        }
        "isApiControlEnabled" => {
            let w = shared.world();
            let i = vehicle(&w, &p[0])?;
            Ok(Value::Boolean(w.vehicles[i].api_control))
        }
        "armDisarm" => {
            let arm = t::boolean(&p[0], "arm")?;
            let mut w = shared.world();
            let i = vehicle(&w, &p[1])?;
            let v = &mut w.vehicles[i];
            if !v.api_control {
                return Ok(Value::Boolean(false));
            }
            v.armed = arm;
            Ok(Value::Boolean(true))
        }
        "getMultirotorState" => {
            let w = shared.world();
            let i = vehicle(&w, &p[0])?;
            let v = &w.vehicles[i];
            Ok(t::multirotor_state(
                &collision(&w, i),
                &kinematics(&w, i),
                w.geodetic(v.position()),
                w.time_ns(),
                v.landed_state,
            ))
        }
        "getRotorStates" => {
            let w = shared.world();
            let i = vehicle(&w, &p[0])?;
            needs_quadrotor(&w, method)?;
            let rotors = w.rotor_states(i).unwrap_or_default();
            Ok(t::rotor_states(w.time_ns(), &rotors))
        }
        "simGetGroundTruthKinematics" => {
            let w = shared.world();
            let i = vehicle(&w, &p[0])?;
            Ok(t::kinematics(&kinematics(&w, i)))
        }
        "simGetVehiclePose" => {
            let w = shared.world();
            let i = vehicle(&w, &p[0])?;
            let k = kinematics(&w, i);
            Ok(t::pose(k.position, k.orientation))
        }
        "simSetVehiclePose" => {
            let (pos, q) = t::arg_pose(&p[0], "pose")?;
            let _ignore_collision = t::boolean(&p[1], "ignore_collision")?;
            let mut w = shared.world();
            let i = vehicle(&w, &p[2])?;
            controllable(&w, i)?;
            let f = w.frame();
            let spawn = w.vehicles[i].spawn_ned;
            let here = w.vehicles[i].position();
            let to = if pos.is_finite() {
                f.enu(pos + spawn)
            } else {
                here
            };
            let psi = if q.is_finite() {
                ned::yaw_ned_to_enu(ned::yaw_of_ned(q))
            } else {
                w.vehicles[i].state.psi
            };
            w.teleport(i, to, psi);
            let v = &mut w.vehicles[i];
            v.setpoint = Setpoint::Hold {
                position: v.position(),
                heading: v.state.psi,
            };
            Ok(Value::Nil)
        }
        "simGetObjectPose" => {
            let name = t::string(&p[0], "object_name")?;
            let w = shared.world();
            let f = w.frame();
            if let Some(i) = w.vehicle(&name) {
                let v = &w.vehicles[i];
                return Ok(t::pose(
                    f.global_ned(v.position()),
                    ned::attitude_enu_to_ned(ned::level_attitude_enu(v.state.psi)),
                ));
            }
            if let Some(d) = w.disturbances.iter().find(|d| d.name == name) {
                let psi = d.velocity.y.atan2(d.velocity.x);
                return Ok(t::pose(
                    f.global_ned(d.position),
                    ned::attitude_enu_to_ned(ned::level_attitude_enu(psi)),
                ));
            }
            Ok(t::nan_pose())
        }
        "simGetCollisionInfo" => {
            let mut w = shared.world();
            let i = vehicle(&w, &p[0])?;
            let c = collision(&w, i);
            w.vehicles[i].collision = None;
            Ok(t::collision_info(&c))
        }
        "simAddVehicle" => {
            let name = t::string(&p[0], "vehicle_name")?;
            let kind = t::string(&p[1], "vehicle_type")?;
            let (pos, q) = t::arg_pose(&p[2], "pose")?;
            let _pawn = t::string(&p[3], "pawn_path")?;
            if !kind.eq_ignore_ascii_case("simpleflight") {
                return Err(format!(
                    "vehicle_type {kind:?}: only \"simpleflight\" multirotors can be added"
                ));
            }
            let mut w = shared.world();
            if name.is_empty()
                || w.vehicle(&name).is_some()
                || w.disturbances.iter().any(|d| d.name == name)
            {
                return Ok(Value::Boolean(false));
            }
            let cams = w
                .vehicles
                .first()
                .map(|v| v.cameras.clone())
                .unwrap_or_default();
            let pos = if pos.is_finite() { pos } else { DVec3::ZERO };
            let yaw = if q.is_finite() {
                ned::yaw_of_ned(q).to_degrees()
            } else {
                0.0
            };
            w.add_vehicle(&name, pos, yaw, cams);
            Ok(Value::Boolean(true))
        }
        "simPause" => {
            let on = t::boolean(&p[0], "is_paused")?;
            let mut w = shared.world();
            w.paused = on;
            w.run_until = None;
            Ok(Value::Nil)
        }
        "simIsPaused" => Ok(Value::Boolean(shared.world().paused)),
        "simContinueForTime" | "simContinueForFrames" => {
            let span = if method == "simContinueForTime" {
                t::number(&p[0], "seconds")?
            } else {
                t::integer(&p[0], "frames")? as f64 * shared.world().cfg.dt
            };
            if !(span >= 0.0 && span.is_finite()) {
                return Err(format!(
                    "{method}: the span must be a non-negative number, got {span}"
                ));
            }
            let until = {
                let mut w = shared.world();
                let until = w.t + span;
                w.run_until = Some(until);
                until
            };
            loop {
                {
                    let w = shared.world();
                    if w.run_until.is_none() || w.t >= until - 1e-9 {
                        return Ok(Value::Nil);
                    }
                }
                shared.tick().await;
            }
        }
        "reset" => {
            let mut w = shared.world();
            w.reset();
            Ok(Value::Nil)
        }
        "cancelLastTask" => {
            let mut w = shared.world();
            let i = vehicle(&w, &p[0])?;
            w.vehicles[i].task += 1;
            Ok(Value::Nil)
        }
        "getHomeGeoPoint" => {
            let w = shared.world();
            let i = vehicle(&w, &p[0])?;
            let g = w.geodetic(w.vehicles[i].spawn_enu);
            Ok(t::geo_point(g.0, g.1, g.2))
        }
        "simSetTraceLine" => {
            let w = shared.world();
            vehicle(&w, &p[2])?;
            Ok(Value::Nil)
        }
        "simSetWind" => {
            // NED m/s; the rigid-body quadrotor flies in it (the autopilot model has no drag to feel it).
            let wind = ned::ned_to_enu(t::arg_vector3r(&p[0], "wind")?);
            if let Some(f) = shared.world().fleet.as_mut() {
                f.wind.constant = wind.to_array();
            }
            Ok(Value::Nil)
        }
        "getImuData"
        | "getBarometerData"
        | "getMagnetometerData"
        | "getGpsData"
        | "getDistanceSensorData"
        | "getLidarData" => sensor(shared, method, p),
        "simGetImages" => crate::camera::get_images(shared, p).await,
        "simGetImage" => crate::camera::get_image(shared, p).await,
        _ => motion(shared, method, p, reserved).await,
    }
}

fn sensor(shared: &Arc<Shared>, method: &str, p: &[Value]) -> ArgResult<Value> {
    let _sensor = t::string(&p[0], "sensor_name")?;
    let w = shared.world();
    let i = vehicle(&w, &p[1])?;
    let v = &w.vehicles[i];
    let ts = w.time_ns();
    let k = kinematics(&w, i);
    Ok(match method {
        // The accelerometer reads specific force: acceleration minus gravity (NED: g is +z), in the body frame.
        "getImuData" => t::imu_data(
            ts,
            k.orientation,
            k.angular_velocity,
            k.orientation.conjugate() * (k.linear_acceleration - DVec3::new(0.0, 0.0, 9.80665)),
        ),
        "getBarometerData" => t::barometer_data(ts, w.geodetic(v.position()).2),
        // A fixed field (north, down-dipping), rotated into the body.
        "getMagnetometerData" => {
            t::magnetometer_data(ts, k.orientation.conjugate() * DVec3::new(0.22, 0.02, 0.43))
        }
        "getGpsData" => t::gps_data(ts, w.geodetic(v.position()), k.linear_velocity),
        "getDistanceSensorData" => {
            let down = w
                .obstacles
                .ray_cast(v.position().as_vec3(), -glam::Vec3::Z, 40.0)
                .map_or(40.0, |d| d as f64);
            Value::Map(vec![
                (Value::from("time_stamp"), Value::from(ts)),
                (Value::from("distance"), Value::F32(down as f32)),
                (Value::from("min_distance"), Value::F32(0.2)),
                (Value::from("max_distance"), Value::F32(40.0)),
                (
                    Value::from("relative_pose"),
                    t::pose(DVec3::ZERO, DQuat::IDENTITY),
                ),
            ])
        }
        _ => {
            return Err(
                "no lidar is simulated; use getDistanceSensorData or simGetImages depth".into(),
            );
        }
    })
}
