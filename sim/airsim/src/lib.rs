//! An AirSim-compatible msgpack-rpc server (`shared/design/airsim-rpc.md`): stock AirSim Python scripts (the
//! `airsim` 1.8.1 and `cosysairsim` 3.5.0 clients) fly vehicles that use swarmtwin's autopilot model, in a
//! reconstructed site (collisions, images) or an open world.
//!
//! * [`wire`]: framing (streaming, size-limited) and the request/response messages.
//! * [`types`]: AirSim's structs, encoded with exactly their keys; lenient argument decoding.
//! * [`ned`]: the only ENU <-> NED conversion.
//! * [`settings`]: the `settings.json` file.
//! * [`world`]: vehicles, disturbances, the sim clock.
//! * [`dispatch`]: the method table and rpclib's error strings; motion tasks with preemption.
//! * [`camera`], [`images`], [`render`]: `simGetImages` through the splat renderer.
//! * [`shared`]: the state every handler shares, and the lookup of a vehicle argument.
//! * [`server`]: tokio listener, connections, the clock task.

pub mod camera;
pub mod client;
pub mod dispatch;
pub mod images;
pub mod ned;
pub mod render;
pub mod server;
pub mod settings;
pub mod shared;
pub mod types;
pub mod wire;
pub mod world;

pub use server::Server;
pub use settings::Settings;
pub use shared::{Dialect, Shared};
pub use world::{Disturbance, World, WorldConfig};
