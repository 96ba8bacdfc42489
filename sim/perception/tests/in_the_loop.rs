//! The camera-perception scenario on a tiny synthetic site: the paper's fission–fusion case flown with the threat
//! picture built only from detections in the UAVs' rendered frames. It must still split, confront and fuse.

use std::sync::Arc;

use perception::{CameraSensor, SensorOptions};
use swarm::threats::ThreatSource;

#[test]
fn fission_and_fusion_with_camera_perception() {
    let mut scenario = swarm::load("fission_fusion", Some(0)).expect("built-in");
    let mut cfg = scenario.config().clone();
    cfg.perception.mode = ThreatSource::Camera;
    // Small frames, a coarse ground and a 0.25 Hz tick keep the test short on a CPU adapter.
    cfg.perception.camera.width = 128;
    cfg.perception.camera.height = 72;
    cfg.perception.rate_hz = 0.25;
    scenario = scenario.with_config(cfg.clone());
    let ground: Arc<dyn site::Obstacles> = Arc::new(site::GroundPlane::default());
    let sensor = CameraSensor::new(
        &perception::synthetic::ground(70.0, 3.0, 2),
        SensorOptions {
            perception: cfg.scaled().perception,
            seed: 0,
            obstacles: ground.clone(),
            record: None,
            renderer: splat_render::RendererKind::Auto,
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
    // Friends are told apart over the links: no track explosion from the swarm's own UAVs (3 disturbances).
    assert!(
        cam.tracker.tracks.len() <= 6,
        "{} tracks",
        cam.tracker.tracks.len()
    );
    let s = &r.summary;
    let fission = s.fission_time_s.expect("fission from camera tracks");
    assert!(
        fission > 10.0,
        "not before the threats could be seen: {fission}"
    );
    assert!(
        s.fusion_time_s.is_some(),
        "the sub-swarm came back: {:?}",
        r.world.events
    );
    assert_eq!(r.extra["perception"]["mode"], "camera");
    eprintln!(
        "camera perception: fission {fission} s, fusion {:?} s, {} detections ({} over links), {} tracks, {} UAV collisions",
        s.fusion_time_s,
        cam.detections,
        cam.delivered,
        cam.tracker.tracks.len(),
        s.uav_collisions
    );
}
