//! Sense: the UAVs' state at step k as the rest of the step sees it, and the threat picture refreshed from its
//! source. The disturbances' true positions are handed on as jammers: they act on the channel whatever the swarm
//! perceives.

use crate::config::DisturbanceKinematics;
use crate::controller::{V3, norm, sub};
use crate::news::News;
use crate::perception::{Body, Friend, SensorInput, scans};
use crate::threats::ThreatSource;
use crate::tracking::Measurement;
use crate::world::World;

/// The state at step k.
#[derive(Debug, Clone)]
pub struct Sensed {
    /// The time of step k (s).
    pub t: f64,
    pub positions: Vec<V3>,
    pub velocities: Vec<V3>,
    /// The disturbances' true positions (jammers).
    pub jammers: Vec<V3>,
}

/// Snapshot the UAVs and refresh the threat picture, one path for both sources: with ground truth a perfect
/// detector reports every disturbance at every step (one scan); with camera perception a tick renders and detects
/// ([`perceive`]), other steps predict the tracks. Either way the scans go through the swarm's tracker
/// ([`crate::picture`]).
pub fn sense(w: &mut World) -> Sensed {
    match w.threat_source() {
        ThreatSource::GroundTruth => {
            let sigma = w.cfg.perception.ground_truth_sigma;
            let scan: Vec<Measurement> = w
                .disturbances
                .iter()
                .filter(|d| d.active())
                .map(|d| Measurement {
                    position: d.position(),
                    sigma,
                    friend: false,
                })
                .collect();
            w.picture.fuse(w.t, &[scan], &[], &mut w.threats);
        }
        ThreatSource::Camera => perceive(w),
    }
    log_tracks(w);
    Sensed {
        t: w.t,
        positions: w.uavs.iter().map(|u| u.s.position()).collect(),
        velocities: w.uavs.iter().map(|u| u.s.velocity()).collect(),
        jammers: w
            .disturbances
            .iter()
            .filter(|d| d.active())
            .map(|d| d.position())
            .collect(),
    }
}

/// One step of camera perception: at a tick, a broadcast round ([`News`]: who hears whom under the jamming now),
/// then the sensor's sightings from every UAV, told friend or foe against the friends the shared picture knows;
/// those of UAVs whose broadcast somebody hears (or of a lone UAV) reach the picture, one scan per UAV; between
/// ticks the tracks coast.
pub fn perceive(w: &mut World) {
    let Some(cam) = w.camera.as_mut() else {
        return;
    };
    let tick = w.t + 1e-9 >= cam.next_tick && cam.error.is_none();
    if !tick {
        w.picture.coast(w.t, &mut w.threats);
        return;
    }
    cam.next_tick = cam.next_tick.max(w.t) + 1.0 / w.cfg.perception.rate_hz;
    let uavs: Vec<Body> = w
        .uavs
        .iter()
        .map(|u| Body {
            position: u.s.position(),
            heading: u.s.psi,
            fixed_wing: false,
        })
        .collect();
    let fixed_wing = w.cfg.disturbance.kinematics == DisturbanceKinematics::FixedWing;
    let disturbances: Vec<Body> = w
        .disturbances
        .iter()
        .filter(|d| d.active())
        .map(|d| Body {
            position: d.position(),
            heading: d.state.psi,
            fixed_wing,
        })
        .collect();
    let positions: Vec<V3> = uavs.iter().map(|b| b.position).collect();
    let velocities: Vec<V3> = w.uavs.iter().map(|u| u.s.velocity()).collect();
    let jammers: Vec<V3> = disturbances.iter().map(|b| b.position).collect();
    let mut rng = crate::rng::stream(w.cfg.seed, 3, w.steps as usize);
    let links = broadcast_links(&w.cfg, w.obstacles.as_ref(), &positions, &jammers, &mut rng);
    let news = w.news.get_or_insert_with(|| News::new(positions.len()));
    news.exchange(w.t, &links, &positions, &velocities);
    let det = &w.cfg.perception.detection;
    // A UAV's sightings reach the shared picture when its broadcast is heard by another UAV.
    let alone = w.uavs.len() == 1;
    let mut heard_by_someone = vec![false; positions.len()];
    for l in &links {
        for &j in l {
            heard_by_someone[j as usize] = true;
        }
    }
    // Friend-or-foe is the shared picture's, where the sightings are fused: it knows every UAV whose broadcast
    // somebody heard now, and the freshest news anybody holds of the others.
    let known = shared_friends(news, w.t, &heard_by_someone, &positions, det);
    let friends: Vec<Vec<Friend>> = (0..positions.len())
        .map(|i| {
            known
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .filter_map(|(_, f)| *f)
                .collect()
        })
        .collect();
    let input = SensorInput {
        t: w.t,
        uavs: &uavs,
        disturbances: &disturbances,
        friends: &friends,
    };
    match cam.sensor.observe(&input) {
        Ok(detections) => {
            let delivered: Vec<_> = detections
                .iter()
                .copied()
                .filter(|d| alone || heard_by_someone[d.observer])
                .collect();
            let half = 0.5 * w.cfg.perception.bodies.uav_span;
            cam.detections += detections.len() as u64;
            cam.delivered += delivered.len() as u64;
            cam.delivered_foes += delivered.iter().filter(|d| !d.friend).count() as u64;
            let extent = w.cfg.perception.tracker.extent;
            let on_friends: Vec<Friend> = known
                .iter()
                .flatten()
                .map(|f| Friend {
                    sigma: (f.sigma * f.sigma + half * half).sqrt(),
                    ..*f
                })
                .collect();
            w.picture
                .fuse(w.t, &scans(&delivered, extent), &on_friends, &mut w.threats);
        }
        Err(e) => {
            tracing::error!("camera perception failed at t = {:.1} s: {e}", w.t);
            cam.error = Some(format!("at t = {:.1} s: {e}", w.t));
            w.picture.coast(w.t, &mut w.threats);
        }
    }
}

/// The step's frame of the tracking metrics, the picture and the truth at the same instant (for the outputs
/// only): the disturbances within `perception.detection.max_range_m` of the
/// nearest UAV, and the live threats within the same range (their ids the threat entries).
pub fn log_tracks(w: &mut World) {
    let range = w.cfg.perception.detection.max_range_m;
    let pos = w.positions();
    let near = |p: [f64; 3]| pos.iter().any(|q| norm(sub(*q, p)) <= range);
    let gt = w
        .disturbances
        .iter()
        .filter(|d| d.active() && near(d.position()))
        .map(|d| (d.id, d.position()))
        .collect();
    let tracks = w
        .threats
        .iter()
        .enumerate()
        .filter(|(_, t)| t.alive && near(t.position))
        .map(|(o, t)| (o, t.position))
        .collect();
    w.track_log
        .push(crate::track_metrics::Frame { t: w.t, gt, tracks });
}

/// What the shared picture knows of each UAV `j` at `t`: its position now when somebody heard its broadcast
/// this tick, else the freshest news of it any UAV holds ([`News`], aged), else nothing.
fn shared_friends(
    news: &News,
    t: f64,
    heard_now: &[bool],
    positions: &[V3],
    det: &crate::perception::DetectionConfig,
) -> Vec<Option<Friend>> {
    (0..positions.len())
        .map(|j| {
            if heard_now[j] {
                return Some(Friend {
                    position: positions[j],
                    sigma: det.friend_sigma,
                });
            }
            (0..positions.len())
                .filter_map(|i| news.get(i, j))
                .filter(|h| t - h.t <= det.friend_max_age_s)
                .max_by(|a, b| a.t.total_cmp(&b.t))
                .map(|h| h.predict(t, det.friend_sigma, det.friend_sigma_per_s))
        })
        .collect()
}

/// Per UAV, whose position broadcast it receives this step: every other UAV whose link to it delivers under the
/// jamming it suffers (the channel model of `channel`; with `in_the_loop = false` every link works). Independent
/// of the flocking neighbourhood: a UAV hears the whole swarm's broadcasts, sub-swarms included, as far as the
/// radio carries them.
pub fn broadcast_links<R: rand::Rng + ?Sized>(
    cfg: &crate::config::SimConfig,
    obstacles: &dyn site::Obstacles,
    positions: &[V3],
    jammers: &[V3],
    rng: &mut R,
) -> Vec<Vec<u32>> {
    let channel = crate::channel::Channel::new(&cfg.channel, obstacles);
    let jam_radius = cfg.swarm.r_c.max(cfg.channel.paper.jam_range);
    positions
        .iter()
        .enumerate()
        .map(|(i, &p)| {
            let near: Vec<V3> = jammers
                .iter()
                .copied()
                .filter(|q| crate::controller::norm(crate::controller::sub(*q, p)) <= jam_radius)
                .collect();
            let jam = channel.jamming(p, &near, rng);
            (0..positions.len())
                .filter(|&j| {
                    j != i
                        && (!cfg.channel.in_the_loop || {
                            let sinr = channel.sinr(positions[j], p, jam, rng);
                            channel.delivers(sinr, rng)
                        })
                })
                .map(|j| j as u32)
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::step::tests::world;

    #[test]
    fn ground_truth_threats_follow_the_disturbances_through_the_tracker() {
        let mut w = crate::step::tests::fresh_world(6, 2);
        sense(&mut w);
        assert!(w.threats.is_empty(), "confirmed on the second tick");
        w.t = 1.0;
        w.disturbances[1].state.x += 0.5;
        let s = sense(&mut w);
        assert_eq!(s.positions.len(), 6);
        assert_eq!(s.jammers[1], w.disturbances[1].position());
        assert_eq!(w.threats.len(), 2);
        assert_eq!(
            w.threats[1].position,
            w.disturbances[1].position(),
            "a perfect fix"
        );
        w.threats[1].group = Some(3);
        w.disturbances[1].state.x += 0.5;
        w.t = 2.0;
        sense(&mut w);
        assert_eq!(w.threats[1].position, w.disturbances[1].position());
        assert_eq!(w.threats[1].group, Some(3), "bookkeeping is kept");
    }

    #[test]
    fn broadcasts_reach_every_uav_the_radio_carries_to_whatever_its_group() {
        let mut w = world(6, 1);
        w.uavs[5].group = 1;
        let pos: Vec<V3> = w.uavs.iter().map(|u| u.s.position()).collect();
        let mut rng = crate::rng::stream(0, 3, 0);
        let far_jammer = [[1e4, 0.0, 0.0]];
        let l = broadcast_links(&w.cfg, w.obstacles.as_ref(), &pos, &far_jammer, &mut rng);
        assert!(l.iter().all(|h| h.len() == 5), "{l:?}");
        // A strong jammer on UAV 0: it hears nobody, the others still hear it.
        w.cfg.channel.paper.pi = 1e6;
        w.cfg.channel.paper.jam_range = 0.2;
        let on_0 = [pos[0]];
        let l = broadcast_links(&w.cfg, w.obstacles.as_ref(), &pos, &on_0, &mut rng);
        assert!(l[0].is_empty());
        assert!(l[5].contains(&0));
    }

    #[test]
    fn camera_threats_are_not_overwritten_by_the_truth() {
        struct Blind;
        impl crate::perception::Sensor for Blind {
            fn observe(
                &mut self,
                _: &SensorInput,
            ) -> Result<Vec<crate::perception::Detection>, String> {
                Ok(Vec::new())
            }
        }
        let mut w = world(6, 2);
        w.attach_sensor(Box::new(Blind));
        assert_eq!(w.threat_source(), ThreatSource::Camera);
        assert!(
            w.threats.is_empty(),
            "camera perception starts knowing nothing"
        );
        w.threats
            .push(crate::threats::Threat::seen([1.0, 2.0, 3.0], [0.0; 3]));
        sense(&mut w);
        assert_eq!(w.threats[0].position, [1.0, 2.0, 3.0]);
    }
}
