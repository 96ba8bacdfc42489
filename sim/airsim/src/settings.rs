//! AirSim's `settings.json` for multi-vehicle swarms (`shared/design/airsim-rpc.md` §9): the keys we act on, the
//! rest accepted and ignored. Positions are global NED metres from PlayerStart, angles in degrees.

use std::collections::BTreeMap;

use serde_json::Value;

#[derive(Debug, thiserror::Error)]
pub enum SettingsError {
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
}

#[derive(Debug, Clone, PartialEq)]
pub struct CameraSetting {
    pub width: u32,
    pub height: u32,
    pub fov_deg: f64,
    /// Mount position in the body frame (FRD metres) and attitude (degrees).
    pub position: [f64; 3],
    pub pitch_deg: f64,
    pub roll_deg: f64,
    pub yaw_deg: f64,
}

impl Default for CameraSetting {
    fn default() -> Self {
        Self {
            width: 256,
            height: 144,
            fov_deg: 90.0,
            position: [0.25, 0.0, 0.0],
            pitch_deg: 0.0,
            roll_deg: 0.0,
            yaw_deg: 0.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct VehicleSetting {
    pub name: String,
    pub vehicle_type: String,
    /// Spawn point, global NED (m).
    pub spawn: [f64; 3],
    pub yaw_deg: f64,
    pub is_fpv: bool,
    /// Our extension: the fission-fusion swarm logic flies it server-side (scripts observe).
    pub autonomous: bool,
    pub cameras: BTreeMap<String, CameraSetting>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    pub clock_speed: f64,
    pub origin_geopoint: (f64, f64, f64),
    pub port: Option<u16>,
    pub vehicles: Vec<VehicleSetting>,
    /// Our extension, `"Disturbances": {"Intruder1": {"X", "Y", "Z", "Speed", "Standoff"}}`: adversarial UAVs
    /// (global NED spawn, m/s, m) that home on the nearest vehicle and are not controllable through the API.
    pub disturbances: Vec<(String, [f64; 3], f64, f64)>,
    /// The resolved settings as JSON (`getSettingsString`).
    pub resolved: Value,
}

/// The five AirSim camera names and their numeric aliases.
pub const CAMERA_NAMES: [&str; 5] = [
    "front_center",
    "front_right",
    "front_left",
    "bottom_center",
    "back_center",
];

fn default_cameras(defaults: &CameraSetting) -> BTreeMap<String, CameraSetting> {
    let mut m = BTreeMap::new();
    for (name, pitch, yaw, pos) in [
        ("front_center", 0.0, 0.0, [0.25, 0.0, 0.0]),
        ("front_right", 0.0, 0.0, [0.25, 0.1, 0.0]),
        ("front_left", 0.0, 0.0, [0.25, -0.1, 0.0]),
        ("bottom_center", -90.0, 0.0, [0.0, 0.0, 0.1]),
        ("back_center", 0.0, 180.0, [-0.25, 0.0, 0.0]),
    ] {
        m.insert(
            name.to_string(),
            CameraSetting {
                pitch_deg: pitch,
                yaw_deg: yaw,
                position: pos,
                ..defaults.clone()
            },
        );
    }
    m
}

fn num(v: &Value, key: &str) -> Option<f64> {
    v.get(key).and_then(Value::as_f64).filter(|x| x.is_finite())
}

fn capture(v: &Value, base: &CameraSetting) -> CameraSetting {
    let mut c = base.clone();
    if let Some(list) = v.get("CaptureSettings").and_then(Value::as_array) {
        // The Scene (ImageType 0) entry, else the first, sets the size.
        let pick = list
            .iter()
            .find(|e| e.get("ImageType").and_then(Value::as_i64) == Some(0))
            .or_else(|| list.first());
        if let Some(e) = pick {
            if let Some(w) = num(e, "Width") {
                c.width = w as u32;
            }
            if let Some(h) = num(e, "Height") {
                c.height = h as u32;
            }
            if let Some(f) = num(e, "FOV_Degrees") {
                c.fov_deg = f;
            }
        }
    }
    for (k, i) in [("X", 0), ("Y", 1), ("Z", 2)] {
        if let Some(x) = num(v, k) {
            c.position[i] = x;
        }
    }
    if let Some(x) = num(v, "Pitch") {
        c.pitch_deg = x;
    }
    if let Some(x) = num(v, "Roll") {
        c.roll_deg = x;
    }
    if let Some(x) = num(v, "Yaw") {
        c.yaw_deg = x;
    }
    c
}

impl Settings {
    /// The default: one SimpleFlight vehicle "SimpleFlight" at PlayerStart.
    pub fn default_single() -> Self {
        Self::parse("{\"SettingsVersion\": 1.2}", "<default>").expect("valid default")
    }

    pub fn parse(text: &str, path: &str) -> Result<Self, SettingsError> {
        let bad = |message: String| SettingsError::Invalid {
            path: path.to_string(),
            message,
        };
        let v: Value =
            serde_json::from_str(text).map_err(|e| bad(format!("not valid JSON: {e}")))?;
        if !v.is_object() {
            return Err(bad("the settings must be a JSON object".into()));
        }
        if v.get("SettingsVersion")
            .or_else(|| v.get("SettingdVersion"))
            .is_none()
        {
            return Err(bad(
                "`SettingsVersion` is required (1.2 for AirSim, 2.0 for Cosys-AirSim)".into(),
            ));
        }
        if let Some(mode) = v.get("SimMode").and_then(Value::as_str)
            && !mode.is_empty()
            && !mode.eq_ignore_ascii_case("Multirotor")
        {
            return Err(bad(format!(
                "SimMode {mode:?} is not supported: swarmtwin simulates multirotors (\"Multirotor\")"
            )));
        }
        let clock_speed = num(&v, "ClockSpeed").unwrap_or(1.0);
        if clock_speed <= 0.0 {
            return Err(bad(format!("ClockSpeed {clock_speed} must be positive")));
        }
        let origin = v.get("OriginGeopoint");
        let origin_geopoint = (
            origin.and_then(|o| num(o, "Latitude")).unwrap_or(47.641468),
            origin
                .and_then(|o| num(o, "Longitude"))
                .unwrap_or(-122.140165),
            origin.and_then(|o| num(o, "Altitude")).unwrap_or(122.0),
        );
        let port = num(&v, "ApiServerPort").map(|p| p as u16);
        let cam_defaults = v
            .get("CameraDefaults")
            .map_or_else(CameraSetting::default, |c| {
                capture(c, &CameraSetting::default())
            });
        let mut vehicles = Vec::new();
        match v.get("Vehicles") {
            None => vehicles.push(VehicleSetting {
                name: "SimpleFlight".into(),
                vehicle_type: "SimpleFlight".into(),
                spawn: [0.0; 3],
                yaw_deg: 0.0,
                is_fpv: false,
                autonomous: false,
                cameras: default_cameras(&cam_defaults),
            }),
            Some(Value::Object(m)) => {
                // A BTreeMap order: lexicographic, as AirSim's std::map.
                let sorted: BTreeMap<&String, &Value> = m.iter().collect();
                for (name, vs) in sorted {
                    let vt = vs
                        .get("VehicleType")
                        .and_then(Value::as_str)
                        .ok_or_else(|| {
                            bad(format!(
                                "Vehicles.{name}: `VehicleType` is required (\"SimpleFlight\")"
                            ))
                        })?;
                    let known = ["simpleflight", "px4multirotor", "arducopter"];
                    if !known.contains(&vt.to_ascii_lowercase().as_str()) {
                        return Err(bad(format!(
                            "Vehicles.{name}: VehicleType {vt:?} is not a multirotor; use \"SimpleFlight\""
                        )));
                    }
                    if !vt.eq_ignore_ascii_case("simpleflight") {
                        tracing::warn!("vehicle {name}: {vt} flies swarmtwin's autopilot model");
                    }
                    let mut cameras = default_cameras(&cam_defaults);
                    if let Some(Value::Object(cs)) = vs.get("Cameras") {
                        for (cn, c) in cs {
                            let base = cameras
                                .get(cn)
                                .cloned()
                                .unwrap_or_else(|| cam_defaults.clone());
                            cameras.insert(cn.clone(), capture(c, &base));
                        }
                    }
                    vehicles.push(VehicleSetting {
                        name: name.clone(),
                        vehicle_type: vt.to_string(),
                        spawn: [
                            num(vs, "X").unwrap_or(0.0),
                            num(vs, "Y").unwrap_or(0.0),
                            num(vs, "Z").unwrap_or(0.0),
                        ],
                        yaw_deg: num(vs, "Yaw").unwrap_or(0.0),
                        is_fpv: vs
                            .get("IsFpvVehicle")
                            .and_then(Value::as_bool)
                            .unwrap_or(false),
                        autonomous: vs
                            .get("Autonomous")
                            .and_then(Value::as_bool)
                            .unwrap_or(false),
                        cameras,
                    });
                }
            }
            Some(_) => {
                return Err(bad(
                    "`Vehicles` must be an object of name -> settings".into()
                ));
            }
        }
        let mut disturbances = Vec::new();
        if let Some(Value::Object(m)) = v.get("Disturbances") {
            for (name, d) in m.iter().collect::<BTreeMap<_, _>>() {
                if vehicles.iter().any(|v| &v.name == name) {
                    return Err(bad(format!("Disturbances.{name}: a vehicle has that name")));
                }
                disturbances.push((
                    name.clone(),
                    [
                        num(d, "X").unwrap_or(0.0),
                        num(d, "Y").unwrap_or(0.0),
                        num(d, "Z").unwrap_or(-10.0),
                    ],
                    num(d, "Speed").unwrap_or(2.0),
                    num(d, "Standoff").unwrap_or(3.0),
                ));
            }
        }
        if vehicles.is_empty() {
            return Err(bad("`Vehicles` is empty: name at least one vehicle".into()));
        }
        Ok(Self {
            clock_speed,
            origin_geopoint,
            port,
            vehicles,
            disturbances,
            resolved: v,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_swarm_file() {
        let s = Settings::parse(
            r#"{"SettingsVersion": 1.2, "SimMode": "Multirotor", "ClockSpeed": 2,
                "Vehicles": {"Drone2": {"VehicleType": "SimpleFlight", "X": 8, "Y": 0, "Z": -2},
                             "Drone1": {"VehicleType": "simpleflight", "X": 4, "Y": 0, "Z": -2, "Yaw": 90,
                                        "Cameras": {"front_center": {"CaptureSettings": [{"ImageType": 0, "Width": 320, "Height": 240}]}}}}}"#,
            "s.json",
        )
        .unwrap();
        assert_eq!(s.clock_speed, 2.0);
        assert_eq!(s.vehicles[0].name, "Drone1");
        assert_eq!(s.vehicles[0].spawn, [4.0, 0.0, -2.0]);
        assert_eq!(s.vehicles[0].cameras["front_center"].width, 320);
        assert_eq!(s.vehicles[1].cameras["front_center"].width, 256);
        assert_eq!(s.vehicles[0].cameras.len(), 5);
    }

    #[test]
    fn errors_name_the_file_and_field() {
        for (text, needle) in [
            ("{", "not valid JSON"),
            ("{}", "SettingsVersion"),
            (
                r#"{"SettingsVersion": 1.2, "SimMode": "Car"}"#,
                "not supported",
            ),
            (
                r#"{"SettingsVersion": 1.2, "Vehicles": {"A": {}}}"#,
                "Vehicles.A",
            ),
            (
                r#"{"SettingsVersion": 1.2, "Vehicles": {"A": {"VehicleType": "PhysXCar"}}}"#,
                "not a multirotor",
            ),
            (r#"{"SettingsVersion": 1.2, "ClockSpeed": 0}"#, "ClockSpeed"),
        ] {
            let e = Settings::parse(text, "x.json").unwrap_err().to_string();
            assert!(e.contains("x.json") && e.contains(needle), "{e}");
        }
    }
}
