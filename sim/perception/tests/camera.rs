//! Camera perception on a synthetic site (a textured ground plane) with known positions: bearing and range of a
//! detection, friend-or-foe with and without links, and fog shortening the detection range. Runs on any wgpu
//! adapter (lavapipe in CI).

use std::sync::Arc;

use perception::{CameraSensor, SensorOptions};
use swarm::perception::{
    Body, Conditions, Detection, Friend, PerceptionConfig, Sensor, SensorInput,
};

fn sensor(conditions: &str) -> CameraSensor {
    sensor_on(conditions, splat_render::RendererKind::Auto)
}

fn sensor_on(conditions: &str, renderer: splat_render::RendererKind) -> CameraSensor {
    let perception = PerceptionConfig {
        conditions: Conditions::preset(conditions).expect("preset"),
        ..Default::default()
    };
    CameraSensor::new(
        &perception::synthetic::ground(80.0, 1.0, 1),
        SensorOptions {
            perception,
            seed: 3,
            obstacles: Arc::new(site::GroundPlane::default()),
            record: std::env::var_os("PERCEPTION_RECORD").map(std::path::PathBuf::from),
            renderer,
            detector: None,
        },
    )
    .expect("upload")
}

fn quad(p: [f64; 3]) -> Body {
    Body {
        position: p,
        heading: 0.0,
        fixed_wing: false,
    }
}

/// One UAV at (0, 0, 10) looking east; `others` are friendly UAVs, `threats` disturbances. Its foe sightings (those
/// it told friend come back too, labelled, for the tracker's friend identity).
fn observe(
    s: &mut CameraSensor,
    others: &[[f64; 3]],
    threats: &[[f64; 3]],
    linked: bool,
) -> Vec<Detection> {
    let mut uavs = vec![quad([0.0, 0.0, 10.0])];
    uavs.extend(others.iter().map(|&p| quad(p)));
    let disturbances: Vec<Body> = threats.iter().map(|&p| quad(p)).collect();
    // Fresh news of every other UAV over the links.
    let friends: Vec<Vec<Friend>> = (0..uavs.len())
        .map(|i| {
            if linked {
                (0..uavs.len())
                    .filter(|&j| j != i)
                    .map(|j| Friend {
                        position: uavs[j].position,
                        sigma: 0.02,
                    })
                    .collect()
            } else {
                Vec::new()
            }
        })
        .collect();
    let all = s
        .observe(&SensorInput {
            t: 0.0,
            uavs: &uavs,
            disturbances: &disturbances,
            friends: &friends,
        })
        .expect("render");
    all.into_iter()
        .filter(|d| d.observer == 0 && !d.friend)
        .collect()
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

#[test]
fn a_disturbance_is_found_at_its_bearing_and_range() {
    let mut s = sensor("clear");
    let target = [15.0, 2.0, 12.0];
    let d = observe(&mut s, &[], &[target], true);
    assert_eq!(d.len(), 1, "{d:?}");
    let cam = [0.3 * 0.1, 0.0, 10.0]; // the lens is 0.6 spans ahead of the body
    let truth_range = dist(cam, target);
    assert!(
        (d[0].range - truth_range).abs() < 1.5,
        "range {} vs {truth_range}",
        d[0].range
    );
    let bearing = |p: [f64; 3]| {
        let v = [p[0] - cam[0], p[1] - cam[1], p[2] - cam[2]];
        let n = dist(p, cam);
        [v[0] / n, v[1] / n, v[2] / n]
    };
    let (a, b) = (bearing(d[0].position), bearing(target));
    let angle = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2])
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees();
    assert!(angle < 1.5, "bearing off by {angle} degrees");
    // Nothing there: nothing found.
    assert!(observe(&mut s, &[], &[], true).is_empty());
}

#[test]
fn the_cpu_and_gpu_renderers_give_the_same_detections() {
    use splat_render::RendererKind;
    let threats = [[15.0, 2.0, 12.0], [25.0, -6.0, 9.0], [9.0, 3.0, 10.5]];
    let friend = [6.0, -1.0, 10.2];
    let mut found = Vec::new();
    for kind in [RendererKind::Cpu, RendererKind::Gpu] {
        let mut s = sensor_on("clear", kind);
        found.push(observe(&mut s, &[friend], &threats, true));
    }
    assert_eq!(found[0].len(), found[1].len(), "{found:?}");
    assert!(found[0].len() >= 2, "{found:?}");
    for (c, g) in found[0].iter().zip(&found[1]) {
        assert!(dist(c.position, g.position) < 0.05, "{c:?} vs {g:?}");
        assert!((c.range - g.range).abs() < 0.05, "{c:?} vs {g:?}");
    }
}

#[test]
fn friends_are_told_apart_only_over_links() {
    let mut s = sensor("clear");
    let friend = [3.0, -0.5, 10.3];
    assert!(
        observe(&mut s, &[friend], &[], true).is_empty(),
        "a linked friend is no threat"
    );
    // Two linked friends side by side, their blobs merged into one; and one at the frame's edge.
    let pair = [[2.0, 0.06, 10.0], [2.0, -0.06, 10.0]];
    assert!(
        observe(&mut s, &pair, &[], true).is_empty(),
        "merged friends are friends"
    );
    let unlinked = observe(&mut s, &[friend], &[], false);
    assert_eq!(
        unlinked.len(),
        1,
        "without links the friend is a false alarm: {unlinked:?}"
    );
    assert!(dist(unlinked[0].position, friend) < 1.5);
}

#[test]
fn fog_shortens_the_detection_range() {
    let (near, far) = ([12.0, 0.0, 12.0], [35.0, 0.0, 14.0]);
    let mut clear = sensor("clear");
    let mut fog = sensor("fog");
    assert_eq!(
        observe(&mut clear, &[], &[far], true).len(),
        1,
        "clear: seen at 35 m"
    );
    assert!(
        observe(&mut fog, &[], &[far], true).is_empty(),
        "fog: lost at 35 m"
    );
    assert_eq!(
        observe(&mut fog, &[], &[near], true).len(),
        1,
        "fog: still seen at 12 m"
    );
}
