//! The camera-perception scenario on a tiny synthetic site: the paper's fission–fusion case flown with the threat
//! picture built only from detections in the UAVs' rendered frames. It must still split, confront and fuse.

use std::sync::Arc;

use perception::{CameraSensor, SensorOptions};
use swarm::threats::ThreatSource;

/// One flight with the sensor seeded `seed`: (threats in the picture at the end, fission time, fusion time).
fn fly(seed: u64) -> (usize, f64, Option<f64>) {
    let r = flight(seed, None);
    let s = &r.summary;
    let cam = r.world.camera.as_ref().expect("camera perception");
    let fission = s.fission_time_s.expect("fission from camera tracks");
    eprintln!(
        "camera perception, sensor seed {seed}: fission {fission} s, fusion {:?} s, {} sightings ({} over links), {} tracks, {} threats, {} UAV collisions",
        s.fusion_time_s,
        cam.detections,
        cam.delivered,
        r.world.picture.tracker.tracks.len(),
        r.world.threats.len(),
        s.uav_collisions
    );
    (r.world.threats.len(), fission, s.fusion_time_s)
}

/// The flight itself, its detector degraded by `degrade` when given.
fn flight(seed: u64, degrade: Option<swarm::perception::Degrade>) -> swarm::RunResult {
    let mut scenario = swarm::load("fission_fusion", Some(0)).expect("built-in");
    let mut cfg = scenario.config().clone();
    if let Some(d) = degrade {
        cfg.perception.detection.degrade = d;
    }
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
    r
}

#[test]
fn fission_and_fusion_with_camera_perception() {
    // A flight is chaotic in its sensor noise (a last-bit difference in one frame changes the noise drawn for
    // every later one, and with it which blobs pass), so the claim is over eight sensor seeds: measured
    // 2026-12-18 (sensor and sighting noise from streams of their own), tracks 3-10 and fusion on 4 of 8.
    let flights: Vec<_> = (0..8).map(fly).collect();
    for (seed, &(threats, fission, _)) in flights.iter().enumerate() {
        // Friends are told apart over the links: no threat explosion from the swarm's own 20 UAVs (3 disturbances).
        assert!(threats <= 12, "seed {seed}: {threats} threats");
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

#[test]
fn the_negative_control_flips_the_verdict() {
    // The same flights with the detector degraded at the negative control's stated setting (half the aircraft
    // missed, two false alarms per frame) fail the scenario's checks, where the plain detector's pass. Measured
    // 2026-12-24: plain passes every check on 3 of 8 sensor seeds (fusing on all 8), degraded on none.
    let scenario = swarm::load("fission_fusion", Some(0)).expect("built-in");
    let table = swarm::expectations("fission_fusion").expect("built-in checks");
    let known = swarm::output::metric_names(scenario.as_ref());
    let checks = verdict::Checks::parse(&table, &known).expect("the scenario's checks");
    let passes = |r: &swarm::RunResult| {
        let m = swarm::output::summary_json(scenario.as_ref(), r);
        verdict::Verdict::evaluate(
            &checks,
            &[verdict::RunGroup {
                name: "camera".into(),
                seeds: vec![(0, m)],
            }],
        )
        .passed
    };
    let seeds = 0..8u64;
    let plain = seeds.clone().filter(|&s| passes(&flight(s, None))).count();
    let control = swarm::perception::Degrade::negative_control();
    let degraded = seeds
        .filter(|&s| passes(&flight(s, Some(control.clone()))))
        .count();
    eprintln!("verdict PASS on {plain} of 8 seeds plain, {degraded} of 8 degraded");
    assert!(
        degraded <= 1 && plain >= degraded + 2,
        "plain {plain}/8, degraded {degraded}/8"
    );
}
