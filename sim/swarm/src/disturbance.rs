//! Homing disturbances (§5): unknown dynamic threats that home on the nearest UAV inside their perception radius
//! (so a sub-swarm can lure them), otherwise on the swarm.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::autopilot::{AirState, Autopilot, Command};
use crate::config::{AutopilotConfig, DisturbanceConfig, DisturbanceKinematics, Fallback};
use crate::controller::{V3, add, norm, scale, sub, unit};

#[derive(Debug, Clone)]
pub struct Disturbance {
    pub id: usize,
    pub state: AirState,
    pub rng: ChaCha8Rng,
    /// Index of the threat group (sub-swarm) that confronts it, if any.
    pub group: Option<usize>,
    /// Closest approach to the parent centroid so far.
    pub min_parent_distance: f64,
    /// Whether a sub-swarm was ever assigned to it.
    pub ever_assigned: bool,
    pub target: V3,
    /// How long it has been held within R_c of a sub-swarm's centroid, in a row (s).
    pub held_s: f64,
    /// When it was neutralised (`disturbance.neutralise_after_s`): from then on it is out of the fight.
    pub neutralised_at: Option<f64>,
    /// For the decision metrics only (the swarm never reads them): when it first came within R_c of the parent
    /// centroid, and when, from then on, a confirmed track first stood for it.
    pub rc_entered_at: Option<f64>,
    pub tracked_at: Option<f64>,
}

impl Disturbance {
    pub fn position(&self) -> V3 {
        self.state.position()
    }

    /// Still in the fight (not neutralised): it flies, jams, is seen and sensed.
    pub fn active(&self) -> bool {
        self.neutralised_at.is_none()
    }
}

/// Moves disturbances one swarm step. `nearest_uav(p)` returns the nearest UAV inside R_p.
#[derive(Debug, Clone)]
pub struct DisturbanceModel {
    pub cfg: DisturbanceConfig,
    autopilot: Autopilot,
    fw_cfg: AutopilotConfig,
    dt: f64,
    substeps: usize,
}

impl DisturbanceModel {
    pub fn new(
        cfg: &DisturbanceConfig,
        ap: &AutopilotConfig,
        dt_autopilot: f64,
        substeps: usize,
    ) -> Self {
        let fw_cfg = AutopilotConfig {
            v_min: cfg.fw_v_min,
            v_max: cfg.fw_v_max,
            n_max: cfg.fw_n_max,
            ..ap.clone()
        };
        Self {
            cfg: cfg.clone(),
            autopilot: Autopilot::new(&fw_cfg, dt_autopilot),
            fw_cfg,
            dt: dt_autopilot,
            substeps,
        }
    }

    /// Choose the homing target: nearest UAV within R_p, else the fallback.
    pub fn target(&self, d: &Disturbance, nearest_uav: Option<V3>, parent_centroid: V3) -> V3 {
        match nearest_uav {
            Some(p) => p,
            None => match self.cfg.fallback {
                Fallback::ParentCentroid => parent_centroid,
                Fallback::LastHeading => {
                    let p = d.position();
                    let h = [d.state.psi.cos(), d.state.psi.sin(), 0.0];
                    add(p, scale(h, 100.0))
                }
            },
        }
    }

    pub fn step(&self, d: &mut Disturbance, target: V3) {
        d.target = target;
        match self.cfg.kinematics {
            DisturbanceKinematics::Holonomic => {
                let eta: V3 = std::array::from_fn(|_| {
                    if self.cfg.noise > 0.0 {
                        d.rng.random_range(-self.cfg.noise..=self.cfg.noise)
                    } else {
                        0.0
                    }
                });
                for _ in 0..self.substeps {
                    let p = d.position();
                    let to = sub(target, p);
                    let dist = norm(to);
                    // Do not overshoot the target within one sub-step.
                    let speed = self.cfg.speed.min(dist / self.dt);
                    let vel = add(scale(unit(to), speed), eta);
                    d.state.x += vel[0] * self.dt;
                    d.state.y += vel[1] * self.dt;
                    d.state.h += vel[2] * self.dt;
                    d.state.v = (vel[0] * vel[0] + vel[1] * vel[1]).sqrt();
                    if d.state.v > 1e-9 {
                        d.state.psi = vel[1].atan2(vel[0]);
                    }
                    d.state.hdot = vel[2];
                }
            }
            DisturbanceKinematics::FixedWing => {
                let p = d.position();
                let to = sub(target, p);
                let cmd = crate::autopilot::command_from_velocity(
                    &self.fw_cfg,
                    &d.state,
                    [to[0], to[1], to[2]],
                    self.substeps as f64 * self.dt,
                );
                let cmd = Command {
                    v_c: self.fw_cfg.v_max,
                    ..cmd
                };
                self.autopilot.run(&mut d.state, &cmd, self.substeps);
            }
        }
    }
}
