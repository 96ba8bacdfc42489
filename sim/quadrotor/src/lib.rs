//! A rigid-body quadrotor as AirSim flies one: a 6-DoF body with four rotors (thrust and torque coefficients, a
//! first-order motor lag), body and rotor drag, gravity, ground contact and wind, under a cascaded
//! position → velocity → attitude → body-rate controller in the manner of AirSim's simple_flight.
//!
//! Frames and units, at every boundary of this crate:
//! - world: the scene frame, metric ENU (x east, y north, z up, metres); gravity is −z;
//! - body: FLU (x forward, y left, z up); rotors thrust along body +z;
//! - attitude: a unit quaternion rotating body vectors into the world ([`glam::DQuat`]);
//! - angular velocity: body axes, rad/s; rotor speeds in rad/s.
//!
//! The equations are those of RotorPy's `Multirotor` (which the tests check trajectories against), plus a linear body
//! drag: see [`body`]. One physics step is classical RK4 over the whole state, the rotor speeds included, with the
//! commanded rotor speeds held over the step; the quaternion is renormalised after it.

pub mod body;
pub mod controller;
pub mod error;
pub mod fleet;
pub mod params;
pub mod rollout;
pub mod wind;

pub use body::{BodyState, Wrench};
pub use controller::{ControlOutput, ControllerState, Gains, Setpoint, YawMode};
pub use error::ParamError;
pub use fleet::Fleet;
pub use params::{Preset, QuadParams};
pub use wind::{Gusts, WindConfig};

/// Standard gravity used by the body (m/s²), RotorPy's value.
pub const G: f64 = 9.81;
