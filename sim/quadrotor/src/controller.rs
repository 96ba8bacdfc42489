//! A cascaded flight controller in the manner of AirSim's simple_flight: position → velocity → attitude → body
//! rate, then a mixer onto the four rotors. Every gain and limit is a config value ([`Gains`]).
//!
//! - Position: a P loop giving a velocity, limited to `v_max_xy` / `v_max_z`.
//! - Velocity: a PI loop giving an acceleration; with gravity it is the thrust vector f = m (a + g e_z), tilted at
//!   most `max_tilt`. The collective thrust is f · b_z (b_z the body's z axis) and the desired attitude points b_z
//!   along f at the desired yaw.
//! - Attitude: the body-frame error quaternion q_e = q⁻¹ q_des gives a rate command 2 k_att q_e.xyz, limited to
//!   `rate_max`.
//! - Body rate: a PID loop giving an angular acceleration; the torque is I α + ω × I ω.
//! - Mixer: the inverse of the control allocation ([`crate::QuadParams::allocation`]), rotor thrusts clamped to
//!   their range, then rotor speeds √(f / k_eta).
//!
//! Every AirSim motion API enters at its own level: positions and velocities at the top, angles with a throttle or
//! a height in the middle, angle rates with a throttle at the rate loop, motor PWMs at the rotors.

use glam::{DMat3, DMat4, DQuat, DVec3, DVec4};
use serde::{Deserialize, Serialize};

use crate::G;
use crate::body::{Body, BodyState};

/// How the heading is commanded (angles counter-clockwise from east, ENU, radians).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum YawMode {
    /// Hold this heading.
    Angle(f64),
    /// Turn at this rate (rad/s, about world z).
    Rate(f64),
    /// Face the direction of flight (the commanded horizontal velocity); hold the heading below 0.1 m/s.
    FaceVelocity,
}

/// What a vehicle is asked to do. World quantities are ENU; body angles are FLU roll, pitch and ENU yaw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Setpoint {
    /// Motors stopped.
    Idle,
    Position {
        p: DVec3,
        yaw: YawMode,
    },
    /// A point of a trajectory: position, and its velocity and acceleration as feed-forwards.
    Track {
        p: DVec3,
        v: DVec3,
        a: DVec3,
        yaw: YawMode,
    },
    Velocity {
        v: DVec3,
        yaw: YawMode,
    },
    /// A horizontal velocity at a held height (world z).
    VelocityZ {
        vx: f64,
        vy: f64,
        z: f64,
        yaw: YawMode,
    },
    /// Roll and pitch (rad, FLU), the heading, and a throttle in [0, 1] of the maximum collective thrust.
    Attitude {
        roll: f64,
        pitch: f64,
        yaw: YawMode,
        throttle: f64,
    },
    /// Roll and pitch with the height held by the thrust.
    AttitudeZ {
        roll: f64,
        pitch: f64,
        yaw: YawMode,
        z: f64,
    },
    /// Body rates (rad/s, FLU) and a throttle in [0, 1].
    Rates {
        rates: DVec3,
        throttle: f64,
    },
    /// Body rates with the height held by the thrust.
    RatesZ {
        rates: DVec3,
        z: f64,
    },
    /// Motor signals in [0, 1], AirSim's PWMs: rotor thrust = signal × maximum thrust.
    Motors([f64; 4]),
}

impl Setpoint {
    fn kind(&self) -> u8 {
        match self {
            Self::Idle => 0,
            Self::Position { .. } => 1,
            Self::Velocity { .. } => 2,
            Self::VelocityZ { .. } => 3,
            Self::Attitude { .. } => 4,
            Self::AttitudeZ { .. } => 5,
            Self::Rates { .. } => 6,
            Self::RatesZ { .. } => 7,
            Self::Motors(_) => 8,
            Self::Track { .. } => 9,
        }
    }
}

/// Gains and limits of the cascade. Units: 1/s for P gains on a rate of the thing controlled, 1/s² for the
/// integral gains; angles in rad, rates in rad/s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct Gains {
    /// Position error (m) → velocity (m/s), per world axis.
    pub kp_pos: [f64; 3],
    /// Largest horizontal and vertical velocity the position loop asks for (m/s).
    pub v_max_xy: f64,
    /// Largest vertical velocity the position loop asks for (m/s).
    pub v_max_z: f64,
    /// Velocity error (m/s) → acceleration (m/s²), proportional and integral, per world axis.
    pub kp_vel: [f64; 3],
    /// Integral gain of the velocity loop (1/s² per m/s), per world axis.
    pub ki_vel: [f64; 3],
    /// Largest integral acceleration (m/s²) (anti-windup).
    pub i_vel_max: f64,
    /// Largest tilt of the thrust vector from vertical (rad).
    pub max_tilt: f64,
    /// Attitude error (rad) → body rate (rad/s), per body axis.
    pub kp_att: [f64; 3],
    /// Largest commanded body rate (rad/s), per body axis.
    pub rate_max: [f64; 3],
    /// Body-rate error (rad/s) → angular acceleration (rad/s²): proportional, integral, derivative.
    pub kp_rate: [f64; 3],
    /// Integral gain of the rate loop, per body axis.
    pub ki_rate: [f64; 3],
    /// Derivative gain of the rate loop, per body axis.
    pub kd_rate: [f64; 3],
}

impl Default for Gains {
    /// Tuned for the AirSim generic quad (rise ≈ 2 s, a few per cent of overshoot on a position step).
    fn default() -> Self {
        Self {
            kp_pos: [1.0, 1.0, 1.2],
            v_max_xy: 12.0,
            v_max_z: 4.0,
            kp_vel: [2.5, 2.5, 4.0],
            ki_vel: [0.4, 0.4, 1.0],
            i_vel_max: 2.0,
            max_tilt: 0.6,
            kp_att: [8.0, 8.0, 4.0],
            rate_max: [4.0, 4.0, 2.0],
            kp_rate: [30.0, 30.0, 12.0],
            ki_rate: [2.0, 2.0, 1.0],
            kd_rate: [0.0, 0.0, 0.0],
        }
    }
}

impl Gains {
    /// Softer inner loops for the Crazyflie's slower motors (τ_m 0.072 s).
    pub fn crazyflie() -> Self {
        Self {
            kp_att: [6.0, 6.0, 3.0],
            kp_rate: [14.0, 14.0, 6.0],
            ki_rate: [1.0, 1.0, 0.5],
            ..Self::default()
        }
    }

    pub fn validate(&self) -> Result<(), crate::ParamError> {
        let groups: [(&str, &[f64]); 7] = [
            ("kp_pos", &self.kp_pos),
            ("kp_vel", &self.kp_vel),
            ("ki_vel", &self.ki_vel),
            ("kp_att", &self.kp_att),
            ("kp_rate", &self.kp_rate),
            ("ki_rate", &self.ki_rate),
            ("kd_rate", &self.kd_rate),
        ];
        for (name, v) in groups {
            for (k, x) in v.iter().enumerate() {
                if !(x.is_finite() && *x >= 0.0) {
                    return Err(crate::ParamError::new(
                        &format!("vehicle.gains.{name}[{k}]"),
                        x,
                        "must be a finite gain >= 0",
                    ));
                }
            }
        }
        for (name, x) in [
            ("v_max_xy", self.v_max_xy),
            ("v_max_z", self.v_max_z),
            ("i_vel_max", self.i_vel_max),
        ] {
            if !(x.is_finite() && x > 0.0) {
                return Err(crate::ParamError::new(
                    &format!("vehicle.gains.{name}"),
                    x,
                    "must be > 0",
                ));
            }
        }
        if !(self.max_tilt > 0.0 && self.max_tilt < std::f64::consts::FRAC_PI_2) {
            return Err(crate::ParamError::new(
                "vehicle.gains.max_tilt",
                self.max_tilt,
                "must be in (0, pi/2) rad",
            ));
        }
        for (k, x) in self.rate_max.iter().enumerate() {
            if !(x.is_finite() && *x > 0.0) {
                return Err(crate::ParamError::new(
                    &format!("vehicle.gains.rate_max[{k}]"),
                    x,
                    "must be > 0",
                ));
            }
        }
        Ok(())
    }
}

/// The controller's memory for one vehicle: integrators and the last rate error.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControllerState {
    kind: u8,
    vel_i: DVec3,
    rate_i: DVec3,
    rate_e: DVec3,
}

/// One control step's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    /// Commanded rotor speeds (rad/s), in range.
    pub rotors: [f64; 4],
    /// The collective thrust the cascade asked for (N), at most the rotors' maximum: 1 − its ratio to the
    /// maximum is the thrust margin (0: saturated).
    pub thrust_demand: f64,
}

/// What the control law needs of the vehicle that does not change while it flies.
#[derive(Debug, Clone, Copy)]
pub struct Plant {
    pub body: Body,
    pub mixer: DMat4,
    pub max_rotor_thrust: f64,
}

impl Plant {
    pub fn new(p: &crate::QuadParams) -> Self {
        Self {
            body: Body::new(p),
            mixer: p.allocation().inverse(),
            max_rotor_thrust: p.max_rotor_thrust(),
        }
    }

    pub fn max_thrust(&self) -> f64 {
        4.0 * self.max_rotor_thrust
    }
}

fn yaw_of(q: DQuat) -> f64 {
    let x = q * DVec3::X;
    x.y.atan2(x.x)
}

/// The desired heading for a yaw mode, and the yaw-rate override for `Rate`.
fn heading(yaw: YawMode, q: DQuat, v_xy: DVec3) -> (f64, Option<f64>) {
    match yaw {
        YawMode::Angle(a) => (a, None),
        YawMode::Rate(r) => (yaw_of(q), Some(r)),
        YawMode::FaceVelocity => {
            if v_xy.x.hypot(v_xy.y) > 0.1 {
                (v_xy.y.atan2(v_xy.x), None)
            } else {
                (yaw_of(q), None)
            }
        }
    }
}

/// The attitude whose body z lies along `z` with heading `yaw`.
fn attitude_from_thrust(z: DVec3, yaw: f64) -> DQuat {
    let xc = DVec3::new(yaw.cos(), yaw.sin(), 0.0);
    let y = z.cross(xc).try_normalize().unwrap_or(DVec3::Y);
    let x = y.cross(z);
    DQuat::from_mat3(&DMat3::from_cols(x, y, z)).normalize()
}

/// Roll and pitch (FLU) at a heading, as a quaternion (ZYX Euler).
fn attitude_from_angles(roll: f64, pitch: f64, yaw: f64) -> DQuat {
    DQuat::from_euler(glam::EulerRot::ZYX, yaw, pitch, roll)
}

/// One control step of `dt` seconds for a vehicle in state `s`.
pub fn control(
    plant: &Plant,
    gains: &Gains,
    st: &mut ControllerState,
    s: &BodyState,
    sp: &Setpoint,
    dt: f64,
) -> ControlOutput {
    if st.kind != sp.kind() {
        *st = ControllerState {
            kind: sp.kind(),
            ..ControllerState::default()
        };
    }
    let m = plant.body.mass;
    let t_max = plant.max_thrust();
    let bz = s.q * DVec3::Z;
    let tilt_cos = bz.z.max(0.2);
    // The z loop shared by the height-holding modes: height error → climb rate → vertical acceleration.
    let z_hold = |z: f64, st: &mut ControllerState| {
        let vz = (gains.kp_pos[2] * (z - s.p.z)).clamp(-gains.v_max_z, gains.v_max_z);
        let e = vz - s.v.z;
        st.vel_i.z =
            (st.vel_i.z + gains.ki_vel[2] * e * dt).clamp(-gains.i_vel_max, gains.i_vel_max);
        m * (G + gains.kp_vel[2] * e + st.vel_i.z) / tilt_cos
    };
    // Level 1: a thrust and an attitude (or body rates) target.
    enum Inner {
        Att(DQuat, Option<f64>),
        Rates(DVec3),
        Motors([f64; 4]),
    }
    let (thrust, inner) = match *sp {
        Setpoint::Idle => {
            return ControlOutput {
                rotors: [0.0; 4],
                thrust_demand: 0.0,
            };
        }
        Setpoint::Motors(pwm) => (
            pwm.iter().map(|u| u.clamp(0.0, 1.0)).sum::<f64>() * plant.max_rotor_thrust,
            Inner::Motors(pwm),
        ),
        Setpoint::Position { .. }
        | Setpoint::Track { .. }
        | Setpoint::Velocity { .. }
        | Setpoint::VelocityZ { .. } => {
            let kp = DVec3::from_array(gains.kp_pos);
            let (v_ref, a_ff, yaw) = match *sp {
                Setpoint::Position { p, yaw } => {
                    (limit_velocity(kp * (p - s.p), gains), DVec3::ZERO, yaw)
                }
                Setpoint::Track { p, v, a, yaw } => {
                    (limit_velocity(v + kp * (p - s.p), gains), a, yaw)
                }
                Setpoint::Velocity { v, yaw } => (v, DVec3::ZERO, yaw),
                Setpoint::VelocityZ { vx, vy, z, yaw } => {
                    let vz = gains.kp_pos[2] * (z - s.p.z);
                    (
                        limit_velocity(DVec3::new(vx, vy, vz), gains),
                        DVec3::ZERO,
                        yaw,
                    )
                }
                _ => unreachable!(),
            };
            let e = v_ref - s.v;
            let ki = DVec3::from_array(gains.ki_vel);
            st.vel_i = (st.vel_i + ki * e * dt).clamp_length_max(gains.i_vel_max);
            let a = a_ff + DVec3::from_array(gains.kp_vel) * e + st.vel_i;
            let mut f = m * (a + DVec3::new(0.0, 0.0, G));
            // Tilt limit: keep some lift, and the horizontal part within tan(max_tilt) of it.
            f.z = f.z.max(0.1 * m * G);
            let h = f.x.hypot(f.y);
            let h_max = f.z * gains.max_tilt.tan();
            if h > h_max {
                f.x *= h_max / h;
                f.y *= h_max / h;
            }
            let (psi, rate) = heading(yaw, s.q, v_ref);
            let q_des = attitude_from_thrust(f.normalize(), psi);
            (f.dot(bz).max(0.0), Inner::Att(q_des, rate))
        }
        Setpoint::Attitude {
            roll,
            pitch,
            yaw,
            throttle,
        } => {
            let (psi, rate) = heading(yaw, s.q, DVec3::ZERO);
            (
                throttle.clamp(0.0, 1.0) * t_max,
                Inner::Att(attitude_from_angles(roll, pitch, psi), rate),
            )
        }
        Setpoint::AttitudeZ {
            roll,
            pitch,
            yaw,
            z,
        } => {
            let (psi, rate) = heading(yaw, s.q, DVec3::ZERO);
            (
                z_hold(z, st),
                Inner::Att(attitude_from_angles(roll, pitch, psi), rate),
            )
        }
        Setpoint::Rates { rates, throttle } => {
            (throttle.clamp(0.0, 1.0) * t_max, Inner::Rates(rates))
        }
        Setpoint::RatesZ { rates, z } => (z_hold(z, st), Inner::Rates(rates)),
    };
    // Level 2: attitude → body rates.
    let w_ref = match inner {
        Inner::Motors(pwm) => {
            let om = plant.body.speed_max;
            return ControlOutput {
                rotors: pwm.map(|u| om * u.clamp(0.0, 1.0).sqrt()),
                thrust_demand: thrust,
            };
        }
        Inner::Rates(r) => r,
        Inner::Att(q_des, rate) => {
            let mut w = attitude_rates(gains, s.q, q_des);
            if let Some(r) = rate {
                // A world yaw rate seen in the body: its component along body z.
                w.z = r * bz.z;
            }
            let lim = DVec3::from_array(gains.rate_max);
            w.clamp(-lim, lim)
        }
    };
    // Level 3: body rates → torque.
    let e = w_ref - s.w;
    st.rate_i = (st.rate_i + DVec3::from_array(gains.ki_rate) * e * dt).clamp_length_max(2.0);
    let de = if dt > 0.0 {
        (e - st.rate_e) / dt
    } else {
        DVec3::ZERO
    };
    st.rate_e = e;
    let alpha =
        DVec3::from_array(gains.kp_rate) * e + st.rate_i + DVec3::from_array(gains.kd_rate) * de;
    let b = &plant.body;
    let torque = b.inertia * alpha + s.w.cross(b.inertia * s.w);
    // Level 4: the mixer.
    ControlOutput {
        rotors: mix(plant, thrust, torque),
        thrust_demand: thrust.min(t_max),
    }
}

/// The body-rate command that turns attitude `q` toward `q_des`, tilt first (as PX4's attitude controller): the
/// reduced attitude that points the body z axis at the desired one with the current heading gives the roll and pitch
/// rates; the remaining rotation about body z gives the yaw rate. So a large heading error never tilts the body.
fn attitude_rates(gains: &Gains, q: DQuat, q_des: DQuat) -> DVec3 {
    let (z, z_des) = (q * DVec3::Z, q_des * DVec3::Z);
    let q_red = DQuat::from_rotation_arc(z, z_des) * q;
    let mut e = q.inverse() * q_red;
    if e.w < 0.0 {
        e = -e;
    }
    let mut yaw = q_red.inverse() * q_des;
    if yaw.w < 0.0 {
        yaw = -yaw;
    }
    let yaw_err = 2.0 * yaw.z.atan2(yaw.w);
    let k = gains.kp_att;
    DVec3::new(2.0 * k[0] * e.x, 2.0 * k[1] * e.y, k[2] * yaw_err)
}

fn limit_velocity(v: DVec3, g: &Gains) -> DVec3 {
    let h = v.x.hypot(v.y);
    let k = if h > g.v_max_xy { g.v_max_xy / h } else { 1.0 };
    DVec3::new(v.x * k, v.y * k, v.z.clamp(-g.v_max_z, g.v_max_z))
}

/// Collective thrust and body torques → rotor speeds. When a rotor would leave its range, the yaw torque is
/// scaled down first (roll and pitch keep the vehicle upright), then the rotors are clamped.
pub fn mix(plant: &Plant, thrust: f64, torque: DVec3) -> [f64; 4] {
    let f_max = plant.max_rotor_thrust;
    let base = plant.mixer * DVec4::new(thrust, torque.x, torque.y, 0.0);
    let yaw = plant.mixer * DVec4::new(0.0, 0.0, 0.0, torque.z);
    let mut s: f64 = 1.0;
    for i in 0..4 {
        let (b, y) = (base[i], yaw[i]);
        if y > 0.0 {
            s = s.min((f_max - b) / y);
        } else if y < 0.0 {
            s = s.min(b / -y);
        }
    }
    let f = base + yaw * s.clamp(0.0, 1.0);
    let k = plant.body.k_eta;
    f.to_array().map(|fi| (fi.clamp(0.0, f_max) / k).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::QuadParams;

    fn fly(sp: Setpoint, secs: f64, s: &mut BodyState) -> Vec<BodyState> {
        let p = QuadParams::airsim_generic();
        let plant = Plant::new(&p);
        let g = Gains::default();
        let mut st = ControllerState::default();
        let dt = 1e-3;
        let mut out = Vec::new();
        for _ in 0..(secs / dt) as usize {
            let c = control(&plant, &g, &mut st, s, &sp, dt);
            plant.body.step(s, &c.rotors, DVec3::ZERO, dt);
            out.push(*s);
        }
        out
    }

    #[test]
    fn a_position_step_settles_without_much_overshoot() {
        let p = QuadParams::airsim_generic();
        let mut s = BodyState::at_rest(DVec3::new(0.0, 0.0, 10.0), 0.0, p.hover_rotor_speed());
        let target = DVec3::new(1.0, 0.0, 10.0);
        let path = fly(
            Setpoint::Position {
                p: target,
                yaw: YawMode::Angle(0.0),
            },
            10.0,
            &mut s,
        );
        let peak = path.iter().map(|s| s.p.x).fold(f64::MIN, f64::max);
        assert!((s.p - target).length() < 0.02, "{:?}", s.p);
        assert!(peak < 1.15, "overshoot {peak}");
        assert!(path.iter().all(|s| (s.p.z - 10.0).abs() < 0.1));
    }

    #[test]
    fn velocity_and_yaw_are_tracked() {
        let p = QuadParams::airsim_generic();
        let mut s = BodyState::at_rest(DVec3::new(0.0, 0.0, 10.0), 0.0, p.hover_rotor_speed());
        fly(
            Setpoint::Velocity {
                v: DVec3::new(0.0, 2.0, 0.5),
                yaw: YawMode::FaceVelocity,
            },
            10.0,
            &mut s,
        );
        assert!(
            (s.v - DVec3::new(0.0, 2.0, 0.5)).length() < 0.05,
            "{:?}",
            s.v
        );
        let (_, _, yaw) = s.euler();
        assert!((yaw - std::f64::consts::FRAC_PI_2).abs() < 0.02, "{yaw}");
    }

    #[test]
    fn attitude_and_rate_commands_act_on_the_body() {
        let p = QuadParams::airsim_generic();
        let hover = p.mass * G / p.max_thrust();
        let mut s = BodyState::at_rest(DVec3::new(0.0, 0.0, 50.0), 0.0, p.hover_rotor_speed());
        fly(
            Setpoint::AttitudeZ {
                roll: 0.0,
                pitch: 0.2,
                yaw: YawMode::Angle(0.0),
                z: 50.0,
            },
            1.0,
            &mut s,
        );
        let (roll, pitch, _) = s.euler();
        assert!(
            (pitch - 0.2).abs() < 0.01 && roll.abs() < 0.01,
            "{roll} {pitch}"
        );
        // FLU: positive pitch tips the nose down, so the vehicle accelerates forward (+x at yaw 0).
        assert!(s.v.x > 0.5, "{:?}", s.v);
        let mut s = BodyState::at_rest(DVec3::new(0.0, 0.0, 50.0), 0.0, p.hover_rotor_speed());
        fly(
            Setpoint::Rates {
                rates: DVec3::new(0.0, 0.0, 1.0),
                throttle: hover,
            },
            1.0,
            &mut s,
        );
        assert!((s.w.z - 1.0).abs() < 0.05, "{:?}", s.w);
        // Motors at the hover signal hold the vehicle up.
        let mut s = BodyState::at_rest(DVec3::new(0.0, 0.0, 50.0), 0.0, p.hover_rotor_speed());
        fly(Setpoint::Motors([hover; 4]), 1.0, &mut s);
        assert!(s.v.length() < 1e-6, "{:?}", s.v);
    }
}
