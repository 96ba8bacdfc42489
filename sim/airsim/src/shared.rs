//! What every request handler shares: the world behind a mutex, the sim clock, the resolved settings, the
//! dialect, the image source; and the one lookup of a `vehicle_name` argument.

use std::sync::{Arc, Mutex};

use rmpv::Value;
use tokio::sync::watch;

use crate::types::{self as t, ArgResult};
use crate::world::World;

/// Which client family's version numbers the server reports (§5.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dialect {
    AirSim,
    Cosys,
}

pub struct Shared {
    pub world: Mutex<World>,
    /// Sim time after each tick; motion tasks wait on it.
    pub clock: watch::Sender<f64>,
    pub settings_json: String,
    pub dialect: Dialect,
    pub images: Option<Arc<dyn crate::images::ImageSource>>,
}

impl Shared {
    pub fn new(
        world: World,
        settings_json: String,
        dialect: Dialect,
        images: Option<Arc<dyn crate::images::ImageSource>>,
    ) -> Arc<Self> {
        let (clock, _) = watch::channel(world.t);
        Arc::new(Self {
            world: Mutex::new(world),
            clock,
            settings_json,
            dialect,
            images,
        })
    }

    /// The vehicles and disturbances of `settings` over flat ground, no images (tests, benches, fuzzing).
    pub fn open_world(settings: &crate::Settings) -> Arc<Self> {
        let world = World::new(
            settings,
            crate::WorldConfig::default(),
            Arc::new(site::GroundPlane::default()),
        );
        Self::new(world, "{}".into(), Dialect::AirSim, None)
    }

    pub fn world(&self) -> std::sync::MutexGuard<'_, World> {
        self.world.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Wait for the next physics tick (sim time moves on; nothing moves while paused).
    pub async fn tick(&self) {
        let mut rx = self.clock.subscribe();
        let _ = rx.changed().await;
    }
}

/// The vehicle a `vehicle_name` argument names: `""` is the default vehicle (the first, in name order); a
/// disturbance's name or an unknown one is an error in AirSim's words.
pub fn vehicle(w: &World, v: &Value) -> ArgResult<usize> {
    let name = t::string(v, "vehicle_name")?;
    if name.is_empty() {
        return if w.vehicles.is_empty() {
            Err("there is no vehicle; add one with simAddVehicle".into())
        } else {
            Ok(0)
        };
    }
    if w.disturbances.iter().any(|d| d.name == name) {
        return Err(format!(
            "'{name}' is a disturbance (an adversarial UAV): it is not controllable through the API"
        ));
    }
    w.vehicle(&name).ok_or_else(|| {
        format!(
            "Vehicle API for '{name}' is not available. This could either because this is simulation-only API or this vehicle does not exist"
        )
    })
}
