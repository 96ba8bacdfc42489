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
    /// Neighbours whose link failed this step but whose news is recent ([`crate::news::Heard::predict`]): the
    /// expected position and velocity, and the position's standard deviation.
    pub stale: Vec<([f64; 3], [f64; 3], f64)>,
    /// With `avoidance` on: the UAVs outside the neighbourhood (other groups, or beyond the `k` nearest) within
    /// [`crate::avoidance::Avoider::reach`] whose link delivers this step. Only the avoidance keeps clear of them;
    /// the controller flocks with `heard` alone.
    pub others: Vec<u32>,
}
