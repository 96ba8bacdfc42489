//! The swarm simulator (`shared/design/swarm-model.md`): UAVs with the autopilot model under a self-organised
//! swarm controller, homing disturbances, the fission–fusion confrontation algorithm, the radio channel in the
//! loop, metrics and plots. Runs in an open world (ground plane) or in a site (parry3d collision mesh).
//!
//! Frame: scene ENU (x east, y north, z up); lengths in the paper's units × `units.length_scale`.
//! Owns: simulation state and its outputs. Does not touch: rendering, reconstruction, the AirSim wire format.

pub mod agents;
pub mod autopilot;
pub mod avoidance;
pub mod bench;
pub mod channel;
pub mod config;
pub mod controller;
pub mod disturbance;
mod error;
pub mod fission;
pub mod flight;
pub mod grid;
pub mod guidance;
pub mod links;
pub mod metrics;
pub mod news;
pub mod output;
pub mod perception;
pub mod picture;
pub mod plots;
pub mod policy_hook;
pub mod rng;
pub mod run;
pub mod scenario;
pub mod scenarios;
pub mod stats;
pub mod step;
pub mod threats;
pub mod track_metrics;
pub mod tracking;
pub mod vec3;
pub mod vehicle;
pub mod world;

pub use config::SimConfig;
pub use error::SimError;
pub use guidance::{LureHeuristic, SubswarmGuidance};
pub use policy_hook::ConfrontPolicy;
pub use run::{RunResult, run_scenario, run_scenario_until, run_scenario_with_sensor};
pub use scenario::{OBS_DIM, RewardTerms, Scenario};
pub use scenarios::{BUILTIN, builtin, expectations, load, merge_expectations, with_overrides};
pub use world::World;
