//! Collisions against a site mesh, and the length scale.

use std::sync::Arc;

use glam::Vec3;
use site::{Obstacles, SiteMesh};

/// A wall across the swarm's path (x = 8 plane, 40 m wide, 30 m tall).
fn wall() -> Arc<dyn Obstacles> {
    let v = vec![
        Vec3::new(8.0, -20.0, 0.0),
        Vec3::new(8.0, 60.0, 0.0),
        Vec3::new(8.0, 60.0, 30.0),
        Vec3::new(8.0, -20.0, 30.0),
    ];
    Arc::new(SiteMesh::from_triangles(v, vec![[0, 1, 2], [0, 2, 3]], "wall").unwrap())
}

#[test]
fn flying_into_a_wall_is_counted_as_site_collisions() {
    let mut cfg = swarm::load("fission_fusion", None)
        .unwrap()
        .config()
        .clone();
    cfg.time.duration = 30.0;
    cfg.disturbance.count = 0;
    let s = swarm::builtin("fission_fusion", Some(cfg)).unwrap();
    let r = swarm::run_scenario(s.as_ref(), wall(), None, |_, _, _| {});
    assert!(r.world.site_collisions >= 10, "{}", r.world.site_collisions);
    let open = swarm::run_scenario(
        s.as_ref(),
        Arc::new(site::GroundPlane::default()),
        None,
        |_, _, _| {},
    );
    assert_eq!(open.world.site_collisions, 0);
}

#[test]
fn realistic_channel_uses_line_of_sight_through_the_site() {
    let ch = radio::RealisticChannel {
        fading: false,
        los: radio::LosMode::Raycast,
        ..Default::default()
    };
    let w = wall();
    let (a, b) = (Vec3::new(0.0, 0.0, 10.0), Vec3::new(16.0, 0.0, 10.0));
    let los = w.line_of_sight(a, b);
    assert!(!los);
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1);
    let blocked = ch.rx_power_dbm([0.0, 0.0, 10.0], [16.0, 0.0, 10.0], Some(los), &mut rng);
    let clear = ch.rx_power_dbm([0.0, 0.0, 10.0], [16.0, 0.0, 10.0], Some(true), &mut rng);
    assert!(clear - blocked > 10.0, "{clear} vs {blocked}");
}

#[test]
fn length_scale_scales_lengths_and_speeds() {
    let mut cfg = swarm::load("fission_fusion", None)
        .unwrap()
        .config()
        .clone();
    cfg.units.length_scale = 10.0;
    let s = cfg.scaled();
    assert_eq!(s.autopilot.v_max, 8.6);
    assert_eq!(s.swarm.r_c, 100.0);
    assert!((s.swarm.lambda - 0.003).abs() < 1e-12);
    assert_eq!(s.disturbance.speed, 7.0);
}
