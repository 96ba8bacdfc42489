//! AirSim's structs on the wire (`shared/design/airsim-rpc.md` §3–4): encoders that emit exactly the declared keys in
//! the declared order (`real_T` as f32, lat/lon as f64, timestamps as uint64 ns, image bytes as bin), and lenient
//! argument decoders (any int or float for a number, str or bin for a string, structs matched by key, missing keys
//! -> defaults, unknown keys ignored). Every value here is already in AirSim's NED frames.

use glam::{DQuat, DVec3};
use rmpv::Value;

use crate::wire::string_of;

fn map(entries: Vec<(&str, Value)>) -> Value {
    Value::Map(
        entries
            .into_iter()
            .map(|(k, v)| (Value::from(k), v))
            .collect(),
    )
}

fn f32v(x: f64) -> Value {
    Value::F32(x as f32)
}

pub fn vector3r(v: DVec3) -> Value {
    map(vec![
        ("x_val", f32v(v.x)),
        ("y_val", f32v(v.y)),
        ("z_val", f32v(v.z)),
    ])
}

pub fn quaternionr(q: DQuat) -> Value {
    map(vec![
        ("w_val", f32v(q.w)),
        ("x_val", f32v(q.x)),
        ("y_val", f32v(q.y)),
        ("z_val", f32v(q.z)),
    ])
}

pub fn pose(p: DVec3, q: DQuat) -> Value {
    map(vec![
        ("position", vector3r(p)),
        ("orientation", quaternionr(q)),
    ])
}

/// The pose AirSim reports for an unknown object.
pub fn nan_pose() -> Value {
    pose(
        DVec3::splat(f64::NAN),
        DQuat::from_xyzw(f64::NAN, f64::NAN, f64::NAN, f64::NAN),
    )
}

pub fn geo_point(lat: f64, lon: f64, alt: f64) -> Value {
    map(vec![
        ("latitude", Value::F64(lat)),
        ("longitude", Value::F64(lon)),
        ("altitude", f32v(alt)),
    ])
}

/// Kinematics in the vehicle's local NED frame (angular terms in the body frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    pub position: DVec3,
    pub orientation: DQuat,
    pub linear_velocity: DVec3,
    pub angular_velocity: DVec3,
    pub linear_acceleration: DVec3,
    pub angular_acceleration: DVec3,
}

pub fn kinematics(k: &Kinematics) -> Value {
    map(vec![
        ("position", vector3r(k.position)),
        ("orientation", quaternionr(k.orientation)),
        ("linear_velocity", vector3r(k.linear_velocity)),
        ("angular_velocity", vector3r(k.angular_velocity)),
        ("linear_acceleration", vector3r(k.linear_acceleration)),
        ("angular_acceleration", vector3r(k.angular_acceleration)),
    ])
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct Collision {
    pub has_collided: bool,
    pub penetration_depth: f64,
    pub time_stamp: u64,
    pub normal: DVec3,
    pub impact_point: DVec3,
    pub position: DVec3,
    pub object_name: String,
    pub object_id: i64,
}

pub fn collision_info(c: &Collision) -> Value {
    map(vec![
        ("has_collided", Value::Boolean(c.has_collided)),
        ("penetration_depth", f32v(c.penetration_depth)),
        ("time_stamp", Value::from(c.time_stamp)),
        ("normal", vector3r(c.normal)),
        ("impact_point", vector3r(c.impact_point)),
        ("position", vector3r(c.position)),
        ("object_name", Value::from(c.object_name.as_str())),
        ("object_id", Value::from(c.object_id)),
    ])
}

pub fn rc_data() -> Value {
    map(vec![
        ("timestamp", Value::from(0u64)),
        ("pitch", f32v(0.0)),
        ("roll", f32v(0.0)),
        ("throttle", f32v(0.0)),
        ("yaw", f32v(0.0)),
        ("left_z", f32v(0.0)),
        ("right_z", f32v(0.0)),
        ("switches", Value::from(0u32)),
        ("vendor_id", Value::from("")),
        ("is_initialized", Value::Boolean(false)),
        ("is_valid", Value::Boolean(false)),
    ])
}

/// One rotor of `getRotorStates`: speed (rad/s), thrust (N), and `torque_scaler`, the reaction torque (N·m, positive
/// clockwise seen from above as NED counts it).
pub fn rotor_states(timestamp: u64, rotors: &[(f64, f64, f64)]) -> Value {
    map(vec![
        ("timestamp", Value::from(timestamp)),
        (
            "rotors",
            Value::Array(
                rotors
                    .iter()
                    .map(|&(speed, thrust, torque)| {
                        map(vec![
                            ("speed", f32v(speed)),
                            ("thrust", f32v(thrust)),
                            ("torque_scaler", f32v(torque)),
                        ])
                    })
                    .collect(),
            ),
        ),
    ])
}

/// MultirotorState: exactly its six keys (an extra nested map breaks the Python clients, §3).
pub fn multirotor_state(
    collision: &Collision,
    k: &Kinematics,
    geo: (f64, f64, f64),
    timestamp: u64,
    landed_state: u8,
) -> Value {
    map(vec![
        ("collision", collision_info(collision)),
        ("kinematics_estimated", kinematics(k)),
        ("gps_location", geo_point(geo.0, geo.1, geo.2)),
        ("timestamp", Value::from(timestamp)),
        ("landed_state", Value::from(landed_state)),
        ("rc_data", rc_data()),
    ])
}

pub fn imu_data(t: u64, q: DQuat, w: DVec3, a: DVec3) -> Value {
    map(vec![
        ("time_stamp", Value::from(t)),
        ("orientation", quaternionr(q)),
        ("angular_velocity", vector3r(w)),
        ("linear_acceleration", vector3r(a)),
    ])
}

pub fn barometer_data(t: u64, altitude: f64) -> Value {
    // ISA pressure at the altitude (Pa); QNH standard (hPa).
    let pressure = 101_325.0 * (1.0 - 2.255_77e-5 * altitude).powf(5.255_88);
    map(vec![
        ("time_stamp", Value::from(t)),
        ("altitude", f32v(altitude)),
        ("pressure", f32v(pressure)),
        ("qnh", f32v(1013.25)),
    ])
}

pub fn magnetometer_data(t: u64, field_body: DVec3) -> Value {
    map(vec![
        ("time_stamp", Value::from(t)),
        ("magnetic_field_body", vector3r(field_body)),
        ("magnetic_field_covariance", Value::Array(vec![])),
    ])
}

pub fn gps_data(t: u64, geo: (f64, f64, f64), velocity: DVec3) -> Value {
    let gnss = map(vec![
        ("geo_point", geo_point(geo.0, geo.1, geo.2)),
        ("eph", f32v(0.1)),
        ("epv", f32v(0.1)),
        ("velocity", vector3r(velocity)),
        ("fix_type", Value::from(3)),
        ("time_utc", Value::from(t / 1000)),
    ]);
    map(vec![
        ("time_stamp", Value::from(t)),
        ("gnss", gnss),
        ("is_valid", Value::Boolean(true)),
    ])
}

/// ImageResponse (AirSim keys; `annotation_name` added for the Cosys dialect).
#[derive(Debug, Clone, PartialEq)]
pub struct ImageResponse {
    pub image_data_uint8: Vec<u8>,
    pub image_data_float: Vec<f32>,
    pub camera_position: DVec3,
    pub camera_name: String,
    pub camera_orientation: DQuat,
    pub time_stamp: u64,
    pub message: String,
    pub pixels_as_float: bool,
    pub compress: bool,
    pub width: u32,
    pub height: u32,
    pub image_type: i64,
}

pub fn image_response(r: &ImageResponse, cosys: bool) -> Value {
    let mut e = vec![
        (
            "image_data_uint8",
            Value::Binary(r.image_data_uint8.clone()),
        ),
        (
            "image_data_float",
            Value::Array(r.image_data_float.iter().map(|&f| Value::F32(f)).collect()),
        ),
        ("camera_position", vector3r(r.camera_position)),
        ("camera_name", Value::from(r.camera_name.as_str())),
        ("camera_orientation", quaternionr(r.camera_orientation)),
        ("time_stamp", Value::from(r.time_stamp)),
        ("message", Value::from(r.message.as_str())),
        ("pixels_as_float", Value::Boolean(r.pixels_as_float)),
        ("compress", Value::Boolean(r.compress)),
        ("width", Value::from(r.width)),
        ("height", Value::from(r.height)),
        ("image_type", Value::from(r.image_type)),
    ];
    if cosys {
        e.push(("annotation_name", Value::from("")));
    }
    map(e)
}

// ---- Argument decoding ------------------------------------------------------------------------------------------

/// A bad argument: says which and what was expected (becomes the `<what>` of rpclib's exception text).
pub type ArgResult<T> = Result<T, String>;

fn kind(v: &Value) -> &'static str {
    match v {
        Value::Nil => "nil",
        Value::Boolean(_) => "bool",
        Value::Integer(_) => "int",
        Value::F32(_) | Value::F64(_) => "float",
        Value::String(_) => "str",
        Value::Binary(_) => "bin",
        Value::Array(_) => "array",
        Value::Map(_) => "map",
        Value::Ext(..) => "ext",
    }
}

/// A number from any int or float.
pub fn number(v: &Value, what: &str) -> ArgResult<f64> {
    match v {
        Value::F32(f) => Ok(*f as f64),
        Value::F64(f) => Ok(*f),
        Value::Integer(i) => i
            .as_f64()
            .ok_or_else(|| format!("{what}: expected a number")),
        other => Err(format!("{what}: expected a number, got {}", kind(other))),
    }
}

pub fn integer(v: &Value, what: &str) -> ArgResult<i64> {
    v.as_i64()
        .ok_or_else(|| format!("{what}: expected an int, got {}", kind(v)))
}

/// A bool; ints 0/1 accepted too (lenient; rpclib itself rejects them).
pub fn boolean(v: &Value, what: &str) -> ArgResult<bool> {
    match v {
        Value::Boolean(b) => Ok(*b),
        Value::Integer(i) if i.as_u64() == Some(0) => Ok(false),
        Value::Integer(i) if i.as_u64() == Some(1) => Ok(true),
        other => Err(format!("{what}: expected a bool, got {}", kind(other))),
    }
}

pub fn string(v: &Value, what: &str) -> ArgResult<String> {
    string_of(v).ok_or_else(|| format!("{what}: expected a str, got {}", kind(v)))
}

/// The map's value under `key`, if the map has it.
pub fn field<'a>(v: &'a Value, key: &str) -> Option<&'a Value> {
    match v {
        Value::Map(m) => m
            .iter()
            .find(|(k, _)| string_of(k).as_deref() == Some(key))
            .map(|(_, v)| v),
        _ => None,
    }
}

fn struct_map<'a>(v: &'a Value, what: &str) -> ArgResult<&'a Value> {
    match v {
        Value::Map(_) => Ok(v),
        other => Err(format!("{what}: expected a map, got {}", kind(other))),
    }
}

fn num_field(v: &Value, key: &str, default: f64, what: &str) -> ArgResult<f64> {
    field(v, key).map_or(Ok(default), |x| number(x, &format!("{what}.{key}")))
}

/// An array argument, each element read by `item` (errors name the element: `path[2].x_val: ...`).
pub fn arg_array<T>(
    v: &Value,
    what: &str,
    item: impl Fn(&Value, &str) -> ArgResult<T>,
) -> ArgResult<Vec<T>> {
    let Value::Array(a) = v else {
        return Err(format!("{what}: expected an array, got {}", kind(v)));
    };
    a.iter()
        .enumerate()
        .map(|(k, x)| item(x, &format!("{what}[{k}]")))
        .collect()
}

pub fn arg_vector3r(v: &Value, what: &str) -> ArgResult<DVec3> {
    let m = struct_map(v, what)?;
    Ok(DVec3::new(
        num_field(m, "x_val", 0.0, what)?,
        num_field(m, "y_val", 0.0, what)?,
        num_field(m, "z_val", 0.0, what)?,
    ))
}

pub fn arg_quaternionr(v: &Value, what: &str) -> ArgResult<DQuat> {
    let m = struct_map(v, what)?;
    Ok(DQuat::from_xyzw(
        num_field(m, "x_val", 0.0, what)?,
        num_field(m, "y_val", 0.0, what)?,
        num_field(m, "z_val", 0.0, what)?,
        num_field(m, "w_val", 1.0, what)?,
    ))
}

pub fn arg_pose(v: &Value, what: &str) -> ArgResult<(DVec3, DQuat)> {
    let m = struct_map(v, what)?;
    let p = field(m, "position").map_or(Ok(DVec3::ZERO), |x| {
        arg_vector3r(x, &format!("{what}.position"))
    })?;
    let q = field(m, "orientation").map_or(Ok(DQuat::IDENTITY), |x| {
        arg_quaternionr(x, &format!("{what}.orientation"))
    })?;
    Ok((p, q))
}

/// YawMode: (is_rate, yaw_or_rate in degrees or deg/s).
pub fn arg_yaw_mode(v: &Value, what: &str) -> ArgResult<(bool, f64)> {
    let m = struct_map(v, what)?;
    let is_rate =
        field(m, "is_rate").map_or(Ok(true), |x| boolean(x, &format!("{what}.is_rate")))?;
    let yaw = num_field(m, "yaw_or_rate", 0.0, what)?;
    Ok((is_rate, yaw))
}

#[derive(Debug, Clone, PartialEq)]
pub struct ImageRequest {
    pub camera_name: String,
    pub image_type: i64,
    pub pixels_as_float: bool,
    pub compress: bool,
}

pub fn arg_image_request(v: &Value, what: &str) -> ArgResult<ImageRequest> {
    let m = struct_map(v, what)?;
    Ok(ImageRequest {
        camera_name: field(m, "camera_name").map_or(Ok(String::new()), |x| {
            string(x, &format!("{what}.camera_name"))
        })?,
        image_type: field(m, "image_type")
            .map_or(Ok(0), |x| integer(x, &format!("{what}.image_type")))?,
        pixels_as_float: field(m, "pixels_as_float").map_or(Ok(false), |x| {
            boolean(x, &format!("{what}.pixels_as_float"))
        })?,
        compress: field(m, "compress")
            .map_or(Ok(true), |x| boolean(x, &format!("{what}.compress")))?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::wire::encode as bytes;

    #[test]
    fn golden_bytes() {
        // Vector3r(1, 2, 3): a fixmap of 3 with f32 values.
        let mut want = vec![0x83];
        for (k, x) in [("x_val", 1.0f32), ("y_val", 2.0), ("z_val", 3.0)] {
            want.push(0xa5);
            want.extend(k.as_bytes());
            want.push(0xca);
            want.extend(x.to_be_bytes());
        }
        assert_eq!(bytes(&vector3r(DVec3::new(1.0, 2.0, 3.0))), want);
        // Quaternionr goes w, x, y, z on the way out.
        let q = bytes(&quaternionr(DQuat::IDENTITY));
        assert_eq!(&q[..7], &[0x84, 0xa5, b'w', b'_', b'v', b'a', b'l']);
        // GeoPoint: f64 lat/lon, f32 altitude.
        let g = bytes(&geo_point(47.641468, -122.140165, 122.0));
        assert_eq!(g[10], 0xcb);
        // The response carrying the state (zero collision/RC timestamps, a cf uint64 state timestamp) is 786 bytes
        // (design note): 4 bytes of envelope and 782 of state.
        let k = Kinematics {
            position: DVec3::ZERO,
            orientation: DQuat::IDENTITY,
            linear_velocity: DVec3::ZERO,
            angular_velocity: DVec3::ZERO,
            linear_acceleration: DVec3::ZERO,
            angular_acceleration: DVec3::ZERO,
        };
        let c = Collision {
            object_id: -1,
            ..Default::default()
        };
        let s = multirotor_state(
            &c,
            &k,
            (47.641468, -122.140165, 122.0),
            1_700_000_000_000_000_000,
            0,
        );
        assert_eq!(crate::wire::encode_response(5, Ok(s)).len(), 786);
    }

    #[test]
    fn lenient_arguments() {
        assert_eq!(number(&Value::from(5), "x"), Ok(5.0));
        assert_eq!(number(&Value::F64(3e38), "x"), Ok(3e38));
        assert!(
            number(&Value::from("5"), "vx")
                .unwrap_err()
                .contains("vx: expected a number, got str")
        );
        assert_eq!(boolean(&Value::from(1), "b"), Ok(true));
        assert_eq!(
            string(&Value::Binary(b"Drone1".to_vec()), "v"),
            Ok("Drone1".into())
        );
        // Structs by key, in any order, missing keys -> defaults, unknown keys ignored.
        let v = Value::Map(vec![
            (Value::from("z_val"), Value::from(-3)),
            (Value::from("extra"), Value::from(1)),
            (Value::from("x_val"), Value::F64(1.5)),
        ]);
        assert_eq!(arg_vector3r(&v, "p"), Ok(DVec3::new(1.5, 0.0, -3.0)));
        let y = Value::Map(vec![(Value::from("is_rate"), Value::Boolean(false))]);
        assert_eq!(arg_yaw_mode(&y, "yaw_mode"), Ok((false, 0.0)));
        let e = arg_yaw_mode(
            &Value::Map(vec![(Value::from("yaw_or_rate"), Value::from("x"))]),
            "yaw_mode",
        )
        .unwrap_err();
        assert_eq!(e, "yaw_mode.yaw_or_rate: expected a number, got str");
    }
}
