//! The quadrotor fleet behind a world's UAVs: built from the UAVs' start, commanded with the swarm controller's
//! desired velocities, read back as the kinematic state the rest of the simulator uses.

use glam::DVec3;
use quadrotor::{Fleet, Setpoint, YawMode};
use rand_chacha::ChaCha8Rng;

use crate::autopilot::AirState;
use crate::config::SimConfig;
use crate::vehicle::VehicleModel;

/// The quadrotor fleet of a world (`None` for the autopilot model): one vehicle per UAV in id order, in the air at
/// the UAVs' start, each with its gust stream from `streams`.
pub fn fleet(
    cfg: &SimConfig,
    starts: &[AirState],
    streams: impl Fn(usize) -> ChaCha8Rng,
) -> Option<Fleet> {
    let v = &cfg.vehicle;
    if v.model != VehicleModel::Quadrotor {
        return None;
    }
    let mut f = Fleet::new(v.quad_params(), v.quad_gains(), v.wind.clone());
    for (id, s) in starts.iter().enumerate() {
        let i = f.push(DVec3::new(s.x, s.y, s.h), s.psi, true, streams(id));
        let vel = DVec3::from_array(s.velocity());
        f.v[i] = vel;
        f.setpoints[i] = Setpoint::Velocity {
            v: vel,
            yaw: YawMode::FaceVelocity,
        };
    }
    Some(f)
}
/// The setpoint for a desired velocity `vd`, commanded as the autopilot is (§4): the horizontal velocity limited
/// to `autopilot.v_max`, and an altitude-hold command `h_c = h + clip(vd_z, −sink_max, climb_max) · T_h` with
/// `T_h = dt_swarm` (AirSim's `moveByVelocityZ`); the vehicle faces its direction of flight.
pub fn setpoint(cfg: &SimConfig, h: f64, vd: [f64; 3]) -> Setpoint {
    let a = &cfg.autopilot;
    let speed = vd[0].hypot(vd[1]);
    let k = if speed > a.v_max {
        a.v_max / speed
    } else {
        1.0
    };
    Setpoint::VelocityZ {
        vx: vd[0] * k,
        vy: vd[1] * k,
        z: h + vd[2].clamp(-a.sink_max, a.climb_max) * cfg.time.dt_swarm,
        yaw: YawMode::FaceVelocity,
    }
}

/// The reference point after one autopilot step from `before` to `after` (ENU): its position, its velocity and
/// the mean acceleration over the step, for the cascade to track.
pub fn track(before: &AirState, after: &AirState, dt: f64) -> Setpoint {
    let (v0, v1) = (
        DVec3::from_array(before.velocity()),
        DVec3::from_array(after.velocity()),
    );
    Setpoint::Track {
        p: DVec3::from_array(after.position()),
        v: v1,
        a: (v1 - v0) / dt,
        yaw: YawMode::FaceVelocity,
    }
}

/// The kinematic view of vehicle `i` the rest of the simulator reads: position, horizontal speed, the heading of
/// the velocity (the body's yaw while hovering), climb rate.
pub fn air_state(f: &Fleet, i: usize) -> AirState {
    let (p, v) = (f.p[i], f.v[i]);
    let speed = v.x.hypot(v.y);
    let psi = if speed > 1e-6 {
        v.y.atan2(v.x)
    } else {
        let x = f.q[i] * DVec3::X;
        x.y.atan2(x.x)
    };
    AirState {
        x: p.x,
        y: p.y,
        h: p.z,
        v: speed,
        psi,
        hdot: v.z,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::VehicleModel;

    fn quad_cfg() -> SimConfig {
        let mut c = SimConfig::default();
        c.vehicle.model = VehicleModel::Quadrotor;
        c
    }

    #[test]
    fn the_autopilot_model_has_no_fleet() {
        let s = AirState {
            x: 0.0,
            y: 0.0,
            h: 10.0,
            v: 0.0,
            psi: 0.0,
            hdot: 0.0,
        };
        assert!(
            fleet(&SimConfig::default(), &[s], |id| crate::rng::stream(
                0, 7, id
            ))
            .is_none()
        );
    }

    #[test]
    fn a_fleet_starts_where_the_uavs_do_and_reads_back_their_kinematics() {
        let starts = [
            AirState {
                x: 1.0,
                y: 2.0,
                h: 10.0,
                v: 0.5,
                psi: 0.3,
                hdot: 0.0,
            },
            AirState {
                x: -1.0,
                y: 0.0,
                h: 12.0,
                v: 0.0,
                psi: -1.0,
                hdot: 0.0,
            },
        ];
        let f = fleet(&quad_cfg(), &starts, |id| crate::rng::stream(0, 7, id)).unwrap();
        for (i, s) in starts.iter().enumerate() {
            let back = air_state(&f, i);
            assert!((back.x - s.x).abs() < 1e-12 && (back.h - s.h).abs() < 1e-12);
            assert!((back.v - s.v).abs() < 1e-12);
            // Moving: the heading of the velocity; hovering: the body's yaw.
            assert!((back.psi - s.psi).abs() < 1e-9, "{back:?}");
        }
    }

    #[test]
    fn setpoints_keep_the_autopilots_limits() {
        let c = quad_cfg();
        let Setpoint::VelocityZ { vx, vy, z, .. } = setpoint(&c, 10.0, [3.0, 4.0, 5.0]) else {
            panic!()
        };
        assert!((vx.hypot(vy) - c.autopilot.v_max).abs() < 1e-12);
        assert!((z - (10.0 + c.autopilot.climb_max * c.time.dt_swarm)).abs() < 1e-12);
        let Setpoint::VelocityZ { z, .. } = setpoint(&c, 10.0, [0.0, 0.0, -5.0]) else {
            panic!()
        };
        assert!((z - (10.0 - c.autopilot.sink_max * c.time.dt_swarm)).abs() < 1e-12);
        // A tracked reference point: its acceleration is the velocity change over the step.
        let a = AirState {
            x: 0.0,
            y: 0.0,
            h: 10.0,
            v: 0.5,
            psi: 0.0,
            hdot: 0.0,
        };
        let b = AirState { v: 0.6, ..a };
        let Setpoint::Track { a: acc, .. } = track(&a, &b, 0.01) else {
            panic!()
        };
        assert!((acc.x - 10.0).abs() < 1e-9 && acc.y.abs() < 1e-12);
    }
}
