//! What one UAV heard in a step: handed from the communicate stage to control, and kept by the world
//! (`World::links`) for the observations of the multi-agent environment. A leaf module, so that `world` and
//! `step` both use it without importing each other.

use crate::channel::Jamming;

/// What one UAV heard this step.
#[derive(Debug, Clone, Default)]
pub struct UavLinks {
    /// UAV ids of the neighbours it hears, nearest first.
    pub heard: Vec<u32>,
    /// Its nearest group member, heard or not.
    pub nearest: Option<u32>,
    /// The jamming it suffers.
    pub jamming: Jamming,
}
