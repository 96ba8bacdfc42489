//! Seeded random streams: every random draw of a run comes from one of these.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A per-entity RNG stream: same seed, kind and id -> same stream, whatever the thread count. `kind` names what
/// draws from it (0 scenario set-up, 1 UAVs, 2 disturbances, 3 sensing, 7 vehicle gusts, 8 the AirSim world, 9
/// benches), `id` the entity.
pub fn stream(seed: u64, kind: u64, id: usize) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(kind << 40 | id as u64);
    r
}
