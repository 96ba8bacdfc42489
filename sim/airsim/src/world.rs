//! The simulated world behind the server: vehicles flying swarmtwin's autopilot model (multirotor parameters,
//! configurable) or the rigid-body quadrotor (`quadrotor` crate), disturbances, the site's obstacles, and the sim
//! clock (paused, stepped, `ClockSpeed`).
//!
//! Everything here is in the scene frame (ENU, bodies FLU); `ned.rs` converts at the API boundary. One physics tick
//! advances every vehicle by `dt` seconds of sim time:
//! - autopilot model: its setpoint becomes a desired velocity, the autopilot command follows from it
//!   ([`swarm::autopilot::command_from_velocity`]) and the autopilot steps;
//! - quadrotor: its setpoint goes to the cascaded controller at its level (positions and velocities at the top,
//!   angles, rates and throttle in the middle, motor PWMs at the rotors) and the rigid body flies `dt /
//!   vehicle.dt_physics` RK4 steps, with ground contact;
//!
//! then collisions with the site (capsule sweep) and between vehicles are recorded.

use std::collections::BTreeMap;
use std::sync::Arc;

use glam::DVec3;
use site::Obstacles;
use swarm::autopilot::{AirState, Autopilot, command_from_velocity};
use swarm::config::AutopilotConfig;

use crate::settings::{CameraSetting, Settings};

/// What the vehicle's autopilot is asked to do between tasks and during them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Setpoint {
    /// Hold a position (ENU) and a heading.
    Hold { position: DVec3, heading: f64 },
    /// Fly this ENU velocity.
    Velocity(DVec3),
    /// Fly this horizontal velocity at a fixed height (ENU z).
    VelocityZ { vxy: [f64; 2], z: f64 },
    /// Resting on the ground (motors idle).
    Idle,
    /// A command below the velocity level (angles, rates, throttle, motor PWMs), in the scene frame: only the
    /// quadrotor flies it.
    Low(quadrotor::Setpoint),
}

#[derive(Debug, Clone)]
pub struct VehicleCollision {
    pub time_ns: u64,
    pub position_enu: DVec3,
    pub normal_enu: DVec3,
    pub object_name: String,
    pub object_id: i64,
}

#[derive(Debug, Clone)]
pub struct Vehicle {
    pub name: String,
    /// Spawn point: scene ENU, and global NED as the settings gave it.
    pub spawn_enu: DVec3,
    pub spawn_ned: DVec3,
    pub spawn_yaw_ned_deg: f64,
    pub state: AirState,
    pub accel: DVec3,
    pub api_control: bool,
    pub armed: bool,
    /// 0 landed, 1 flying (AirSim's LandedState).
    pub landed_state: u8,
    pub setpoint: Setpoint,
    /// Bumped by every new motion task: a running task that sees another number was preempted.
    pub task: u64,
    /// The last collision since `simGetCollisionInfo` (read-and-reset).
    pub collision: Option<VehicleCollision>,
    pub cameras: BTreeMap<String, CameraSetting>,
    /// Flown by the fission-fusion swarm logic (settings `"Autonomous": true`); scripts observe it.
    pub autonomous: bool,
}

impl Vehicle {
    pub fn position(&self) -> DVec3 {
        DVec3::new(self.state.x, self.state.y, self.state.h)
    }

    pub fn velocity(&self) -> DVec3 {
        DVec3::from_array(self.state.velocity())
    }
}

/// A disturbance (adversarial UAV): visible to getters and images, not controllable through the API. It homes on
/// the nearest vehicle at `speed`, stopping `standoff` metres short.
#[derive(Debug, Clone)]
pub struct Disturbance {
    pub name: String,
    pub position: DVec3,
    pub velocity: DVec3,
    pub speed: f64,
    pub standoff: f64,
    /// False once the swarm's autonomy neutralised it (`disturbance.neutralise_after_s`): it is neither drawn nor
    /// hit, and its pose stays where it was neutralised.
    pub active: bool,
}

/// A vehicle as the settings spawn it: name, global NED point, yaw (degrees), cameras, autonomous.
type Spawn = (String, DVec3, f64, BTreeMap<String, CameraSetting>, bool);

/// The swarm logic flying the autonomous vehicles: a `swarm::World` of the `scenario` (default fission_fusion)
/// whose UAVs are those vehicles and whose disturbances are the settings' disturbances. It steps every `dt_swarm`
/// of sim time; the server's vehicles and disturbances mirror its state.
pub struct Autonomy {
    pub swarm: swarm::World,
    pub vehicles: Vec<String>,
    pub next_t: f64,
}

/// Server-side model parameters (all configurable).
#[derive(Debug, Clone)]
pub struct WorldConfig {
    /// Physics step (s of sim time).
    pub dt: f64,
    /// The autopilot with multirotor limits: the swarm's model, faster and more agile than Table 1's paper units.
    pub autopilot: AutopilotConfig,
    /// Position-hold gain (1/s) turning a position error into a desired velocity.
    pub hold_gain: f64,
    /// Vehicle body radius for collisions (m).
    pub radius: f64,
    /// The vehicle model: `model = "autopilot"` (default) or `"quadrotor"` with its preset, parameters, gains, wind
    /// and physics step (which must divide `dt`).
    pub vehicle: swarm::vehicle::VehicleConfig,
}

/// The rigid bodies of a world whose vehicles are quadrotors (empty; vehicles join as they are added).
fn quadrotor_fleet(cfg: &WorldConfig) -> Option<quadrotor::Fleet> {
    let v = &cfg.vehicle;
    (v.model == swarm::vehicle::VehicleModel::Quadrotor)
        .then(|| quadrotor::Fleet::new(v.quad_params(), v.quad_gains(), v.wind.clone()))
}

impl WorldConfig {
    /// The vehicle model's fields in range, and its physics step dividing the tick.
    pub fn validate(&self) -> Result<(), String> {
        self.vehicle
            .validate(self.dt, self.dt)
            .map_err(|e| e.to_string())
    }
}

impl Default for WorldConfig {
    fn default() -> Self {
        Self {
            dt: 0.005,
            autopilot: AutopilotConfig {
                v_max: 12.0,
                climb_max: 4.0,
                sink_max: 4.0,
                n_max: 2.0,
                params: [0.5, 0.4, 0.3, 0.6],
                ..AutopilotConfig::default()
            },
            hold_gain: 1.0,
            radius: 0.3,
            vehicle: swarm::vehicle::VehicleConfig::default(),
        }
    }
}

pub struct World {
    pub cfg: WorldConfig,
    autopilot: Autopilot,
    pub vehicles: Vec<Vehicle>,
    /// The rigid bodies, one per vehicle in the same order, with `vehicle.model = "quadrotor"`.
    pub fleet: Option<quadrotor::Fleet>,
    pub disturbances: Vec<Disturbance>,
    pub obstacles: Arc<dyn Obstacles>,
    /// PlayerStart in the scene.
    pub origin_enu: DVec3,
    pub origin_geopoint: (f64, f64, f64),
    /// Sim time (s) since the start, and the wall-clock ns at the start (AirSim timestamps count from it).
    pub t: f64,
    pub epoch_ns: u64,
    pub paused: bool,
    /// `simContinueForTime`: run until this sim time, then pause.
    pub run_until: Option<f64>,
    pub clock_speed: f64,
    pub autonomy: Option<Autonomy>,
    /// The swarm scenario the autonomous vehicles fly.
    pub scenario: String,
    spawn: Vec<Spawn>,
    spawn_disturbances: Vec<Disturbance>,
}

impl World {
    /// The world of `settings`: its vehicles and its disturbances, both spawned in global NED from PlayerStart
    /// (the scene origin at ground height).
    pub fn new(settings: &Settings, cfg: WorldConfig, obstacles: Arc<dyn Obstacles>) -> Self {
        let origin_enu = DVec3::new(0.0, 0.0, obstacles.ground_z(0.0, 0.0) as f64);
        let epoch_ns = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        let fleet = quadrotor_fleet(&cfg);
        let mut w = Self {
            autopilot: Autopilot::new(&cfg.autopilot, cfg.dt),
            cfg,
            vehicles: Vec::new(),
            fleet,
            disturbances: Vec::new(),
            obstacles,
            origin_enu,
            origin_geopoint: settings.origin_geopoint,
            t: 0.0,
            epoch_ns,
            paused: false,
            run_until: None,
            clock_speed: settings.clock_speed,
            spawn: settings
                .vehicles
                .iter()
                .map(|v| {
                    (
                        v.name.clone(),
                        DVec3::from_array(v.spawn),
                        v.yaw_deg,
                        v.cameras.clone(),
                        v.autonomous,
                    )
                })
                .collect(),
            spawn_disturbances: Vec::new(),
            autonomy: None,
            scenario: "fission_fusion".into(),
        };
        let frame = w.frame();
        w.spawn_disturbances = settings
            .disturbances
            .iter()
            .map(|(name, ned, speed, standoff)| Disturbance {
                name: name.clone(),
                position: frame.enu(DVec3::from_array(*ned)),
                velocity: DVec3::ZERO,
                speed: *speed,
                standoff: *standoff,
                active: true,
            })
            .collect();
        w.reset();
        w
    }

    /// The rotor index behind each of AirSim's rotor slots (front-right, rear-left, front-left, rear-right: the
    /// order of `moveByMotorPWMs` and `getRotorStates`), by each hub's quadrant in the body (FLU: y is left).
    pub fn rotor_slots(&self) -> Option<[usize; 4]> {
        let f = self.fleet.as_ref()?;
        let r = f.params.rotor_positions;
        let find = |front: bool, left: bool| {
            (0..4)
                .find(|&k| (r[k][0] > 0.0) == front && (r[k][1] > 0.0) == left)
                .unwrap_or(0)
        };
        Some([
            find(true, false),
            find(false, true),
            find(true, true),
            find(false, false),
        ])
    }

    /// Vehicle `i`'s rotors in AirSim's slot order: speed (rad/s), thrust (N), reaction torque (N·m, NED sense).
    pub fn rotor_states(&self, i: usize) -> Option<Vec<(f64, f64, f64)>> {
        let f = self.fleet.as_ref()?;
        let p = &f.params;
        Some(
            self.rotor_slots()?
                .iter()
                .map(|&k| {
                    let om = f.rotors[i][k];
                    let torque_up = p.rotor_directions[k] * p.k_m * om * om;
                    (om, p.k_eta * om * om, -torque_up)
                })
                .collect(),
        )
    }

    /// Whether the vehicles are rigid-body quadrotors.
    pub fn is_quadrotor(&self) -> bool {
        self.fleet.is_some()
    }

    pub fn frame(&self) -> crate::ned::NedFrame {
        crate::ned::NedFrame {
            origin_enu: self.origin_enu,
        }
    }

    /// The swarm world over the autonomous vehicles (None when there are none, or the scenario fails).
    fn build_autonomy(&self) -> Option<Autonomy> {
        let names: Vec<String> = self
            .vehicles
            .iter()
            .filter(|v| v.autonomous)
            .map(|v| v.name.clone())
            .collect();
        if names.is_empty() {
            return None;
        }
        let scenario = match swarm::builtin(&self.scenario, None) {
            Ok(s) => s,
            Err(e) => {
                tracing::warn!("autonomous vehicles stay put: {e}");
                return None;
            }
        };
        let mut cfg = scenario.config().scaled();
        cfg.vehicle = self.cfg.vehicle.clone();
        cfg.world.n_uavs = names.len();
        cfg.disturbance.count = self.disturbances.len();
        cfg.fission.n_sub = cfg.fission.n_sub.min((names.len() / 3).max(1));
        let positions: Vec<[f64; 3]> = names
            .iter()
            .filter_map(|n| self.vehicle(n))
            .map(|i| self.vehicles[i].position().to_array())
            .collect();
        let psi0 = self.vehicles[self.vehicle(&names[0])?].state.psi;
        let threats = self
            .disturbances
            .iter()
            .map(|d| d.position.to_array())
            .collect();
        let swarm = swarm::World::new(
            cfg.clone(),
            positions,
            psi0,
            0.0,
            threats,
            self.obstacles.clone(),
            scenario.heuristic_policy(),
        );
        Some(Autonomy {
            swarm,
            vehicles: names,
            next_t: self.t + cfg.time.dt_swarm,
        })
    }

    /// One swarm step when it is due; the vehicles and disturbances then take the swarm's state.
    fn step_autonomy(&mut self) {
        let Some(a) = self.autonomy.as_mut() else {
            return;
        };
        if self.t + 1e-9 < a.next_t {
            return;
        }
        a.swarm.step();
        a.next_t += a.swarm.cfg.time.dt_swarm;
        for (k, name) in a.vehicles.iter().enumerate() {
            let Some(i) = self.vehicles.iter().position(|v| &v.name == name) else {
                continue;
            };
            if let Some(u) = a.swarm.uavs.get(k) {
                let v = &mut self.vehicles[i];
                v.state = u.s;
                v.landed_state = 1;
                // The swarm's rigid body is the vehicle's: it holds there until the next swarm step.
                if let (Some(f), Some(sf)) = (self.fleet.as_mut(), a.swarm.fleet.as_ref()) {
                    f.set_state(i, &sf.state(k));
                    f.setpoints[i] = quadrotor::Setpoint::Position {
                        p: sf.p[k],
                        yaw: quadrotor::YawMode::Rate(0.0),
                    };
                }
            }
        }
        for (d, sd) in self.disturbances.iter_mut().zip(&a.swarm.disturbances) {
            d.position = DVec3::from_array(sd.position());
            d.velocity = DVec3::from_array(sd.state.velocity());
            d.active = sd.active();
            if !d.active {
                d.velocity = DVec3::ZERO;
            }
        }
    }

    /// Everything back to its start state (vehicles added later are removed; API control and arming cleared).
    pub fn reset(&mut self) {
        let spawn = self.spawn.clone();
        self.vehicles.clear();
        self.fleet = quadrotor_fleet(&self.cfg);
        for (name, ned, yaw, cams, autonomous) in spawn {
            self.add_vehicle(&name, ned, yaw, cams);
            if autonomous && let Some(v) = self.vehicles.last_mut() {
                v.autonomous = true;
            }
        }
        self.disturbances = self.spawn_disturbances.clone();
        self.t = 0.0;
        self.run_until = None;
        self.autonomy = self.build_autonomy();
    }

    /// Add a vehicle at a global NED spawn point; it rests on the ground below when the point is underground.
    pub fn add_vehicle(
        &mut self,
        name: &str,
        spawn_ned: DVec3,
        yaw_deg: f64,
        cams: BTreeMap<String, CameraSetting>,
    ) {
        let mut p = self.frame().enu(spawn_ned);
        let ground = self.obstacles.ground_z(p.x as f32, p.y as f32) as f64;
        p.z = p.z.max(ground);
        let psi = crate::ned::yaw_ned_to_enu(yaw_deg.to_radians());
        let state = AirState {
            x: p.x,
            y: p.y,
            h: p.z,
            v: 0.0,
            psi,
            hdot: 0.0,
        };
        self.vehicles.push(Vehicle {
            name: name.to_string(),
            spawn_enu: p,
            spawn_ned,
            spawn_yaw_ned_deg: yaw_deg,
            state,
            accel: DVec3::ZERO,
            api_control: false,
            armed: false,
            landed_state: 0,
            setpoint: Setpoint::Idle,
            task: 0,
            collision: None,
            cameras: cams,
            autonomous: false,
        });
        let id = self.vehicles.len() - 1;
        if let Some(f) = self.fleet.as_mut() {
            // Resting on the ground (or where it was placed), motors stopped; its own gust stream.
            f.push(p, psi, false, swarm::rng::stream(0x4152, 8, id));
            f.ground[id] = ground;
        }
    }

    /// Place vehicle `i` at `p` (ENU) with heading `psi`, at rest (`simSetVehiclePose`).
    pub fn teleport(&mut self, i: usize, p: DVec3, psi: f64) {
        let v = &mut self.vehicles[i];
        (v.state.x, v.state.y, v.state.h) = (p.x, p.y, p.z);
        v.state.psi = psi;
        v.state.v = 0.0;
        v.state.hdot = 0.0;
        if let Some(f) = self.fleet.as_mut() {
            let om = if v.landed_state == 1 {
                f.params.hover_rotor_speed()
            } else {
                0.0
            };
            f.set_state(i, &quadrotor::BodyState::at_rest(p, psi, om));
        }
    }

    pub fn vehicle(&self, name: &str) -> Option<usize> {
        self.vehicles.iter().position(|v| v.name == name)
    }

    pub fn time_ns(&self) -> u64 {
        self.epoch_ns + (self.t * 1e9) as u64
    }

    /// The desired velocity for a setpoint (the autopilot model).
    fn desired(&self, v: &Vehicle) -> Option<(DVec3, Option<f64>)> {
        let p = v.position();
        let k = self.cfg.hold_gain;
        match v.setpoint {
            Setpoint::Idle | Setpoint::Low(_) => None,
            Setpoint::Hold { position, heading } => Some(((position - p) * k, Some(heading))),
            Setpoint::Velocity(vel) => Some((vel, None)),
            Setpoint::VelocityZ { vxy, z } => {
                Some((DVec3::new(vxy[0], vxy[1], (z - p.z) * k), None))
            }
        }
    }

    /// The quadrotor's setpoint for vehicle `v`'s: the same meaning at the cascade's level.
    fn quad_setpoint(&self, v: &Vehicle) -> quadrotor::Setpoint {
        use quadrotor::{Setpoint as Q, YawMode};
        match v.setpoint {
            Setpoint::Idle => Q::Idle,
            Setpoint::Hold { position, heading } => Q::Position {
                p: position,
                yaw: YawMode::Angle(heading),
            },
            Setpoint::Velocity(vel) => Q::Velocity {
                v: vel,
                yaw: YawMode::FaceVelocity,
            },
            Setpoint::VelocityZ { vxy, z } => Q::VelocityZ {
                vx: vxy[0],
                vy: vxy[1],
                z,
                yaw: YawMode::FaceVelocity,
            },
            Setpoint::Low(q) => q,
        }
    }

    /// One physics tick of the rigid bodies: every vehicle's setpoint to its controller, `dt / dt_physics` steps.
    fn step_quadrotors(&mut self) {
        let sps: Vec<quadrotor::Setpoint> = self
            .vehicles
            .iter()
            .map(|v| self.quad_setpoint(v))
            .collect();
        let grounds: Vec<f64> = self
            .vehicles
            .iter()
            .map(|v| {
                let p = v.position();
                self.obstacles.ground_z(p.x as f32, p.y as f32) as f64
            })
            .collect();
        let dt_physics = self.cfg.vehicle.dt_physics;
        let n = (self.cfg.dt / dt_physics).round().max(1.0) as usize;
        let Some(f) = self.fleet.as_mut() else {
            return;
        };
        for (i, sp) in sps.into_iter().enumerate() {
            // Autonomous vehicles hold where the swarm put them (set at each swarm step).
            if !self.vehicles[i].autonomous {
                f.setpoints[i] = sp;
            }
            f.ground[i] = grounds[i];
        }
        f.step(dt_physics, n);
        for (i, v) in self.vehicles.iter_mut().enumerate() {
            v.state = swarm::flight::air_state(f, i);
            v.accel = f.accel[i];
        }
    }

    /// One physics tick of `dt` sim seconds.
    pub fn step(&mut self) {
        let dt = self.cfg.dt;
        let t_ns = self.time_ns();
        let before: Vec<DVec3> = self.vehicles.iter().map(Vehicle::position).collect();
        if self.is_quadrotor() {
            self.step_quadrotors();
        }
        for i in (0..self.vehicles.len()).filter(|_| self.fleet.is_none()) {
            let Some((vd, heading)) = self.desired(&self.vehicles[i]) else {
                continue;
            };
            let v = &mut self.vehicles[i];
            let old_vel = v.velocity();
            let mut cmd = command_from_velocity(&self.cfg.autopilot, &v.state, vd.to_array(), 0.5);
            // Hovering with a heading: turn on the spot to it.
            if let Some(h) = heading
                && (vd.x * vd.x + vd.y * vd.y).sqrt() < 0.3
            {
                cmd.psi_c = v.state.psi + swarm::autopilot::wrap_pi(h - v.state.psi);
            }
            self.autopilot.step(&mut v.state, &cmd);
            v.accel = (v.velocity() - old_vel) / dt;
        }
        let swarm_flies_disturbances = self.autonomy.is_some();
        for d in self
            .disturbances
            .iter_mut()
            .filter(|_| !swarm_flies_disturbances)
        {
            let nearest = self
                .vehicles
                .iter()
                .map(|v| v.position())
                .min_by(|a, b| a.distance(d.position).total_cmp(&b.distance(d.position)));
            d.velocity = match nearest {
                Some(p) if p.distance(d.position) > d.standoff => {
                    (p - d.position).normalize() * d.speed
                }
                _ => DVec3::ZERO,
            };
            d.position += d.velocity * dt;
        }
        // Collisions: the site (a capsule sweep of the body over the tick), other vehicles, disturbances.
        let r = self.cfg.radius;
        for (i, &a) in before.iter().enumerate() {
            let b = self.vehicles[i].position();
            let f = |v: DVec3| v.as_vec3();
            let ground = self.obstacles.ground_z(b.x as f32, b.y as f32) as f64;
            let resting = self.vehicles[i].landed_state == 0;
            let v = &mut self.vehicles[i];
            if b.z < ground {
                // The ground holds the vehicle up.
                v.state.h = ground;
                v.state.hdot = v.state.hdot.max(0.0);
            }
            // Touching the ground below (taking off, landing) is not a collision; anything else the body sweeps is.
            let airborne = a.z.min(b.z) > ground + 2.0 * r;
            if !resting && airborne && self.obstacles.sweep_hits(f(a), f(b), r as f32) {
                v.collision = Some(VehicleCollision {
                    time_ns: t_ns,
                    position_enu: b,
                    normal_enu: (b - a).normalize_or_zero() * -1.0,
                    object_name: "site".into(),
                    object_id: 0,
                });
            }
        }
        let n = self.vehicles.len();
        for i in 0..n {
            for j in 0..n {
                if i != j
                    && self.vehicles[i]
                        .position()
                        .distance(self.vehicles[j].position())
                        < 2.0 * r
                {
                    let (pi, pj) = (self.vehicles[i].position(), self.vehicles[j].position());
                    let other = self.vehicles[j].name.clone();
                    self.vehicles[i].collision = Some(VehicleCollision {
                        time_ns: t_ns,
                        position_enu: pi,
                        normal_enu: (pi - pj).normalize_or_zero(),
                        object_name: other,
                        object_id: j as i64 + 1,
                    });
                }
            }
        }
        for i in 0..n {
            let pi = self.vehicles[i].position();
            if let Some((k, d)) = self
                .disturbances
                .iter()
                .enumerate()
                .find(|(_, d)| d.active && d.position.distance(pi) < 2.0 * r)
            {
                self.vehicles[i].collision = Some(VehicleCollision {
                    time_ns: t_ns,
                    position_enu: pi,
                    normal_enu: (pi - d.position).normalize_or_zero(),
                    object_name: d.name.clone(),
                    object_id: 201 + k as i64,
                });
            }
        }
        self.t += dt;
        self.step_autonomy();
    }

    /// The geodetic position of a scene point (local tangent plane about the settings' origin).
    pub fn geodetic(&self, p_enu: DVec3) -> (f64, f64, f64) {
        let (lat0, lon0, alt0) = self.origin_geopoint;
        let d = p_enu - self.origin_enu;
        let r = 6_378_137.0;
        let lat = lat0 + (d.y / r).to_degrees();
        let lon = lon0 + (d.x / (r * lat0.to_radians().cos())).to_degrees();
        (lat, lon, alt0 + d.z)
    }
}
