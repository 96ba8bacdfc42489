//! Many vehicles as a structure of arrays, stepped in parallel: each vehicle's controller and RK4 physics run
//! `n` fixed physics steps per call, with its setpoint, wind and ground height held over the call. Results do not
//! depend on the thread count (each vehicle is independent; gusts draw from per-vehicle streams).

use glam::{DQuat, DVec3};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::body::BodyState;
use crate::controller::{ControllerState, Gains, Plant, Setpoint, control};
use crate::params::QuadParams;
use crate::wind::{Gusts, WindConfig};

/// Vehicles of one type.
#[derive(Debug, Clone)]
pub struct Fleet {
    pub params: QuadParams,
    pub gains: Gains,
    pub wind: WindConfig,
    plant: Plant,
    pub p: Vec<DVec3>,
    pub v: Vec<DVec3>,
    pub q: Vec<DQuat>,
    pub w: Vec<DVec3>,
    pub rotors: Vec<[f64; 4]>,
    /// Commanded rotor speeds at the last physics step (rad/s).
    pub rotor_cmd: Vec<[f64; 4]>,
    pub setpoints: Vec<Setpoint>,
    pub ctrl: Vec<ControllerState>,
    pub gusts: Vec<Gusts>,
    /// Ground height under each vehicle (world z, m), set by the caller before a step.
    pub ground: Vec<f64>,
    /// Whether each vehicle rested on the ground at the end of the last step.
    pub resting: Vec<bool>,
    /// The smallest thrust margin each vehicle has flown with, 1 − demanded / maximum collective thrust (negative:
    /// it asked for more than its rotors give).
    pub min_margin: Vec<f64>,
    /// Linear acceleration over the last step (world, m/s²).
    pub accel: Vec<DVec3>,
    /// Path length flown (m), summed over physics steps.
    pub path: Vec<f64>,
}

impl Fleet {
    /// An empty fleet; the parameters must have been validated.
    pub fn new(params: QuadParams, gains: Gains, wind: WindConfig) -> Self {
        let plant = Plant::new(&params);
        Self {
            params,
            gains,
            wind,
            plant,
            p: Vec::new(),
            v: Vec::new(),
            q: Vec::new(),
            w: Vec::new(),
            rotors: Vec::new(),
            rotor_cmd: Vec::new(),
            setpoints: Vec::new(),
            ctrl: Vec::new(),
            gusts: Vec::new(),
            ground: Vec::new(),
            resting: Vec::new(),
            min_margin: Vec::new(),
            accel: Vec::new(),
            path: Vec::new(),
        }
    }

    pub fn len(&self) -> usize {
        self.p.len()
    }

    pub fn is_empty(&self) -> bool {
        self.p.is_empty()
    }

    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// Add a vehicle at `p` with heading `yaw`; `flying`: rotors at hover speed holding its position, else at rest.
    pub fn push(&mut self, p: DVec3, yaw: f64, flying: bool, rng: ChaCha8Rng) -> usize {
        let om = if flying {
            self.params.hover_rotor_speed()
        } else {
            0.0
        };
        let s = BodyState::at_rest(p, yaw, om);
        self.p.push(s.p);
        self.v.push(s.v);
        self.q.push(s.q);
        self.w.push(s.w);
        self.rotors.push(s.rotors);
        self.rotor_cmd.push(s.rotors);
        self.setpoints.push(if flying {
            Setpoint::Position {
                p,
                yaw: crate::YawMode::Angle(yaw),
            }
        } else {
            Setpoint::Idle
        });
        self.ctrl.push(ControllerState::default());
        self.gusts.push(Gusts::new(rng));
        self.ground.push(f64::NEG_INFINITY);
        self.resting.push(!flying);
        self.min_margin.push(1.0);
        self.accel.push(DVec3::ZERO);
        self.path.push(0.0);
        self.len() - 1
    }

    pub fn state(&self, i: usize) -> BodyState {
        BodyState {
            p: self.p[i],
            v: self.v[i],
            q: self.q[i],
            w: self.w[i],
            rotors: self.rotors[i],
        }
    }

    pub fn set_state(&mut self, i: usize, s: &BodyState) {
        self.p[i] = s.p;
        self.v[i] = s.v;
        self.q[i] = s.q;
        self.w[i] = s.w;
        self.rotors[i] = s.rotors;
    }

    /// Fly every vehicle `n` physics steps of `dt` seconds (the call's span is `n dt`).
    pub fn step(&mut self, dt: f64, n: usize) {
        let (plant, gains, wind) = (&self.plant, &self.gains, &self.wind);
        let t_max = plant.max_thrust();
        (
            self.p.par_iter_mut(),
            self.v.par_iter_mut(),
            self.q.par_iter_mut(),
            self.w.par_iter_mut(),
            self.rotors.par_iter_mut(),
            self.rotor_cmd.par_iter_mut(),
            self.ctrl.par_iter_mut(),
            self.gusts.par_iter_mut(),
            self.resting.par_iter_mut(),
            self.min_margin.par_iter_mut(),
            self.accel.par_iter_mut(),
            (
                self.path.par_iter_mut(),
                self.setpoints.par_iter(),
                self.ground.par_iter(),
            ),
        )
            .into_par_iter()
            .for_each(
                |(
                    p,
                    v,
                    q,
                    w,
                    rotors,
                    cmd,
                    st,
                    gust,
                    resting,
                    margin,
                    accel,
                    (path, sp, ground),
                )| {
                    let air = gust.advance(wind, dt * n as f64);
                    let mut s = BodyState {
                        p: *p,
                        v: *v,
                        q: *q,
                        w: *w,
                        rotors: *rotors,
                    };
                    let v0 = s.v;
                    let idle = matches!(sp, Setpoint::Idle);
                    for _ in 0..n {
                        let c = control(plant, gains, st, &s, sp, dt);
                        if !(idle && *resting) {
                            *margin = margin.min(1.0 - c.thrust_demand / t_max);
                        }
                        *cmd = c.rotors;
                        let before = s.p;
                        plant.body.step(&mut s, &c.rotors, air, dt);
                        *resting = plant.body.ground_contact(&mut s, *ground);
                        *path += (s.p - before).length();
                    }
                    *accel = (s.v - v0) / (dt * n as f64);
                    *p = s.p;
                    *v = s.v;
                    *q = s.q;
                    *w = s.w;
                    *rotors = s.rotors;
                },
            );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn a_fleet_takes_off_flies_and_lands() {
        let mut f = Fleet::new(
            QuadParams::airsim_generic(),
            Gains::default(),
            WindConfig::default(),
        );
        for k in 0..3 {
            f.push(
                DVec3::new(k as f64 * 2.0, 0.0, 0.0),
                0.0,
                false,
                ChaCha8Rng::seed_from_u64(k),
            );
        }
        f.ground.fill(0.0);
        f.step(1e-3, 500);
        assert!(f.resting.iter().all(|r| *r), "idle on the ground");
        for i in 0..3 {
            f.setpoints[i] = Setpoint::Position {
                p: f.p[i] + DVec3::new(0.0, 0.0, 5.0),
                yaw: crate::YawMode::Angle(0.0),
            };
        }
        f.step(1e-3, 8000);
        for i in 0..3 {
            assert!((f.p[i].z - 5.0).abs() < 0.05, "{:?}", f.p[i]);
            assert!(!f.resting[i]);
        }
        // The climb from the ground asks for all the thrust there is.
        assert!(f.min_margin.iter().all(|m| *m == 0.0), "{:?}", f.min_margin);
        for i in 0..3 {
            f.setpoints[i] = Setpoint::Velocity {
                v: DVec3::new(0.0, 0.0, -1.0),
                yaw: crate::YawMode::Angle(0.0),
            };
        }
        f.step(1e-3, 8000);
        assert!(f.p.iter().all(|p| p.z == 0.0), "{:?}", f.p);
        assert!(f.v.iter().all(|v| v.length() < 1e-9), "{:?}", f.v);
    }

    #[test]
    fn constant_wind_is_rejected_by_the_velocity_loop() {
        let wind = WindConfig {
            constant: [4.0, 0.0, 0.0],
            gust_sigma: 0.5,
            ..WindConfig::default()
        };
        let mut f = Fleet::new(QuadParams::airsim_generic(), Gains::default(), wind);
        f.push(
            DVec3::new(0.0, 0.0, 20.0),
            0.0,
            true,
            ChaCha8Rng::seed_from_u64(1),
        );
        for _ in 0..20 {
            f.step(1e-3, 500);
        }
        assert!(
            (f.p[0] - DVec3::new(0.0, 0.0, 20.0)).length() < 0.5,
            "{:?}",
            f.p[0]
        );
        let (_, pitch, _) = f.state(0).euler();
        assert!(
            pitch < -0.002,
            "leans into the wind (nose up, FLU pitch < 0): {pitch}"
        );
    }
}
