//! Which model flies the UAVs: the paper's autopilot (kinematic: speed, heading and altitude holds; the default,
//! which the paper's figures use) or a 6-DoF rigid-body quadrotor (the `quadrotor` crate: four lagged rotors,
//! drag, wind, a cascaded controller), as AirSim flies its multirotors (§4.2).
//!
//! With the quadrotor, the swarm controller's desired velocity (scene ENU; metres per second on a metric site,
//! where `units.length_scale` maps the paper's units) becomes a velocity setpoint, limited as the autopilot limits
//! it (`autopilot.v_max`, `climb_max`, `sink_max`), the vehicle facing its direction of flight; the rigid body then
//! flies `time.dt_swarm / vehicle.dt_physics` physics steps of RK4 ([`crate::flight`]).

use quadrotor::{Gains, ParamError, Preset, QuadParams, WindConfig};
use serde::{Deserialize, Serialize};

use crate::error::SimError;

#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum VehicleModel {
    /// The paper's autopilot model (Mach/heading/altitude holds), stepped every `time.dt_autopilot`.
    #[default]
    Autopilot,
    /// The 6-DoF rigid-body quadrotor under its cascaded controller, stepped every `vehicle.dt_physics`.
    Quadrotor,
}

/// How the swarm controller's desired velocity reaches the quadrotor's cascade.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Guidance {
    /// The paper's autopilot (§2: speed, heading and altitude holds, Table 1's time constants and limits) shapes
    /// each desired velocity into a reference trajectory, started from the vehicle's own state every swarm step;
    /// the cascade tracks its position, velocity and acceleration every `time.dt_autopilot`. The swarm then flies
    /// the paper's vehicle response, and the rigid body adds what the autopilot model cannot show: lag, overshoot,
    /// wind, the thrust it takes.
    #[default]
    Autopilot,
    /// The desired velocity goes to the cascade as it is, with an altitude hold (AirSim's `moveByVelocityZ`):
    /// horizontal speed limited to `autopilot.v_max`, `h_c = h + clip(v_z, −sink_max, climb_max) · dt_swarm`.
    /// The vehicle turns at once where the autopilot model turns at its heading time constant.
    Velocity,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleConfig {
    /// `autopilot` (default) or `quadrotor`.
    pub model: VehicleModel,
    /// The quadrotor's parameters and gains: `airsim_generic` (AirSim's generic quad, default) or `crazyflie`.
    pub preset: Preset,
    /// How the swarm's desired velocities reach the quadrotor's controller: `autopilot` (default) or `velocity`.
    pub guidance: Guidance,
    /// The quadrotor's physics step (s); must divide `time.dt_swarm`. 1 ms as AirSim's default physics tick
    /// is ~3 ms and the fastest motor time constant (AirSim's) is 5 ms.
    pub dt_physics: f64,
    /// The rigid body's parameters, replacing the preset's when given (every field then, in SI units).
    pub params: Option<QuadParams>,
    /// The controller's gains, replacing the preset's when given.
    pub gains: Option<Gains>,
    /// Wind the quadrotors fly in: a constant plus seeded gusts.
    pub wind: WindConfig,
}

impl Default for VehicleConfig {
    fn default() -> Self {
        Self {
            model: VehicleModel::Autopilot,
            preset: Preset::AirsimGeneric,
            guidance: Guidance::Autopilot,
            dt_physics: 0.001,
            params: None,
            gains: None,
            wind: WindConfig::default(),
        }
    }
}

impl From<ParamError> for SimError {
    fn from(e: ParamError) -> Self {
        match e {
            ParamError::Invalid { field, value, fix } => SimError::OutOfRange {
                field,
                value,
                allowed: fix,
            },
        }
    }
}

impl VehicleConfig {
    pub fn quad_params(&self) -> QuadParams {
        self.params.clone().unwrap_or_else(|| self.preset.params())
    }

    pub fn quad_gains(&self) -> Gains {
        self.gains.clone().unwrap_or_else(|| self.preset.gains())
    }

    /// The quadrotor's fields, when it flies (the autopilot model ignores them).
    /// `dt_step`: the step the physics runs in, `time.dt_autopilot` with the autopilot's guidance, else
    /// `time.dt_swarm`.
    pub fn validate(&self, dt_swarm: f64, dt_autopilot: f64) -> Result<(), SimError> {
        if self.model != VehicleModel::Quadrotor {
            return Ok(());
        }
        self.quad_params().validate()?;
        self.quad_gains().validate()?;
        self.wind.validate()?;
        let dt_step = match self.guidance {
            Guidance::Autopilot => dt_autopilot,
            Guidance::Velocity => dt_swarm,
        };
        quadrotor::rollout::substeps(dt_step, self.dt_physics, "vehicle.dt_physics")?;
        Ok(())
    }
}
