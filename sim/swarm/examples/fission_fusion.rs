//! Run the paper's main scenario in an open world and print what happened.
//!
//!     cargo run --release -p swarm --example fission_fusion -- 7     # seed 7

use std::sync::Arc;

fn main() -> Result<(), swarm::SimError> {
    let seed = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let scenario = swarm::load("fission_fusion", Some(seed))?;
    let run = swarm::run_scenario(
        scenario.as_ref(),
        Arc::new(site::GroundPlane::default()),
        None,
        |_, _, _| {},
    );
    for e in &run.world.events {
        println!(
            "t = {:>5.1} s  {:<9} group {} members {:?}",
            e.t, e.kind, e.group, e.members
        );
    }
    let s = &run.summary;
    println!(
        "closest threat to the parent centroid {:.2} (protected radius {}), collisions {}, final polarization {:.3}",
        s.min_parent_distance_m, s.protected_radius_m, s.collisions, s.final_polarization
    );
    Ok(())
}
