//! The camera-perception scenario on a tiny synthetic site: the paper's fission–fusion case flown with the threat
//! picture built only from detections in the UAVs' rendered frames. It must still split, confront and fuse.

use std::sync::Arc;

use perception::{CameraSensor, SensorOptions};
use swarm::threats::ThreatSource;

/// One flight with the sensor seeded `seed`: (tracks at the end, fission time, fusion time).
fn fly(seed: u64) -> (usize, f64, Option<f64>) {
    let mut scenario = swarm::load("fission_fusion", Some(0)).expect("built-in");
    let mut cfg = scenario.config().clone();
    cfg.perception.mode = ThreatSource::Camera;
    // Small frames, a coarse ground and a 0.25 Hz tick keep the test short.
    cfg.perception.camera.width = 128;
    cfg.perception.camera.height = 72;
    cfg.perception.rate_hz = 0.25;
    scenario = scenario.with_config(cfg.clone());
    let ground: Arc<dyn site::Obstacles> = Arc::new(site::GroundPlane::default());
    let sensor = CameraSensor::new(
        &perception::synthetic::ground(70.0, 3.0, 2),
        SensorOptions {
            perception: cfg.scaled().perception,
            seed,
            obstacles: ground.clone(),
            record: None,
            renderer: splat_render::RendererKind::Auto,
            detector: None,
        },
    )
    .expect("upload");
    let r = swarm::run_scenario_with_sensor(
        scenario.as_ref(),
        ground,
        None,
        Some(Box::new(sensor)),
        |_, _, _| {},
    );
    let cam = r.world.camera.as_ref().expect("camera perception");
    assert!(cam.error.is_none(), "{:?}", cam.error);
    assert!(cam.detections > 0, "the cameras saw the threats");
    assert_eq!(r.extra["perception"]["mode"], "camera");
    let s = &r.summary;
    let fission = s.fission_time_s.expect("fission from camera tracks");
    eprintln!(
        "camera perception, sensor seed {seed}: fission {fission} s, fusion {:?} s, {} detections ({} over links), {} tracks, {} UAV collisions",
        s.fusion_time_s,
        cam.detections,
        cam.delivered,
        cam.tracker.tracks.len(),
        s.uav_collisions
    );
    (cam.tracker.tracks.len(), fission, s.fusion_time_s)
}

#[test]
fn fission_and_fusion_with_camera_perception() {
    // A flight is chaotic in its sensor noise (a last-bit difference in one frame changes the noise drawn for
    // every later one, and with it which blobs pass), so the claim is over eight sensor seeds: measured
    // 2026-12-18 (sensor and sighting noise from streams of their own), tracks 3-10 and fusion on 4 of 8.
    let flights: Vec<_> = (0..8).map(fly).collect();
    for (seed, &(tracks, fission, _)) in flights.iter().enumerate() {
        // Friends are told apart over the links: no track explosion from the swarm's own 20 UAVs (3 disturbances).
        assert!(tracks <= 12, "seed {seed}: {tracks} tracks");
        assert!(
            fission > 10.0,
            "seed {seed}: not before the threats could be seen: {fission}"
        );
    }
    let fused = flights.iter().filter(|f| f.2.is_some()).count();
    assert!(
        fused >= 3,
        "the sub-swarm came back on {fused} of 8 seeds: {flights:?}"
    );
}
