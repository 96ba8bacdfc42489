//! Sense: the UAVs' state at step k as the rest of the step sees it, and the threat picture refreshed from its
//! source. The disturbances' true positions are handed on as jammers: they act on the channel whatever the swarm
//! perceives.

use crate::config::DisturbanceKinematics;
use crate::controller::V3;
use crate::perception::{Body, SensorInput};
use crate::threats::ThreatSource;
use crate::world::World;

/// The state at step k.
#[derive(Debug, Clone)]
pub struct Sensed {
    pub positions: Vec<V3>,
    pub velocities: Vec<V3>,
    /// The disturbances' true positions (jammers).
    pub jammers: Vec<V3>,
}

/// Snapshot the UAVs and refresh the threat picture: with ground truth every threat takes its disturbance's true
/// state (the fission bookkeeping on it is kept); with camera perception a tick renders and detects ([`perceive`]),
/// other steps predict the tracks.
pub fn sense(w: &mut World) -> Sensed {
    match w.threat_source() {
        ThreatSource::GroundTruth => {
            for (t, d) in w.threats.iter_mut().zip(&w.disturbances) {
                t.position = d.position();
                t.velocity = d.state.velocity();
            }
        }
        ThreatSource::Camera => perceive(w),
    }
    Sensed {
        positions: w.uavs.iter().map(|u| u.s.position()).collect(),
        velocities: w.uavs.iter().map(|u| u.s.velocity()).collect(),
        jammers: w.disturbances.iter().map(|d| d.position()).collect(),
    }
}

/// One step of camera perception: at a tick, the sensor's detections from every UAV; those of UAVs with a working
/// link (or of a lone UAV) reach the shared picture and are fused into tracks; between ticks the tracks coast.
pub fn perceive(w: &mut World) {
    let Some(cam) = w.camera.as_mut() else {
        return;
    };
    let tick = w.t + 1e-9 >= cam.next_tick && cam.error.is_none();
    if !tick {
        cam.coast(w.t, &mut w.threats);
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
        .map(|d| Body {
            position: d.position(),
            heading: d.state.psi,
            fixed_wing,
        })
        .collect();
    let positions: Vec<V3> = uavs.iter().map(|b| b.position).collect();
    let jammers: Vec<V3> = w.disturbances.iter().map(|d| d.position()).collect();
    let mut rng = crate::world::stream(w.cfg.seed, 3, w.steps as usize);
    let links = broadcast_links(&w.cfg, w.obstacles.as_ref(), &positions, &jammers, &mut rng);
    let friends = known_friends(&links, &positions);
    let input = SensorInput {
        t: w.t,
        uavs: &uavs,
        disturbances: &disturbances,
        friends: &friends,
    };
    match cam.sensor.observe(&input) {
        Ok(detections) => {
            // A detection reaches the shared picture when its UAV's broadcast is heard by another UAV.
            let alone = w.uavs.len() == 1;
            let mut heard_by_someone = vec![false; positions.len()];
            for l in &links {
                for &j in l {
                    heard_by_someone[j as usize] = true;
                }
            }
            let delivered: Vec<_> = detections
                .iter()
                .copied()
                .filter(|d| alone || heard_by_someone[d.observer])
                .collect();
            cam.detections += detections.len() as u64;
            cam.delivered += delivered.len() as u64;
            cam.fuse(w.t, &delivered, &mut w.threats);
        }
        Err(e) => {
            tracing::error!("camera perception failed at t = {:.1} s: {e}", w.t);
            cam.error = Some(format!("at t = {:.1} s: {e}", w.t));
            cam.coast(w.t, &mut w.threats);
        }
    }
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

/// Per UAV, the positions of the UAVs it knows over its links: its connected part of the `heard` graph
/// (positions are relayed hop by hop), itself included.
pub fn known_friends(heard: &[Vec<u32>], positions: &[V3]) -> Vec<Vec<V3>> {
    let n = positions.len();
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    for (i, from) in heard.iter().enumerate().take(n) {
        for &j in from {
            let (a, b) = (root(&mut parent, i), root(&mut parent, j as usize));
            if a != b {
                parent[a.max(b)] = a.min(b);
            }
        }
    }
    let roots: Vec<usize> = (0..n).map(|i| root(&mut parent, i)).collect();
    let mut parts: std::collections::BTreeMap<usize, Vec<V3>> = Default::default();
    for (i, &r) in roots.iter().enumerate() {
        parts.entry(r).or_default().push(positions[i]);
    }
    roots.iter().map(|r| parts[r].clone()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::step::tests::world;

    #[test]
    fn ground_truth_threats_follow_the_disturbances() {
        let mut w = world(6, 2);
        w.disturbances[1].state.x += 5.0;
        w.threats[1].group = Some(3);
        let s = sense(&mut w);
        assert_eq!(s.positions.len(), 6);
        assert_eq!(s.jammers[1], w.disturbances[1].position());
        assert_eq!(w.threats[1].position, w.disturbances[1].position());
        assert_eq!(w.threats[1].group, Some(3), "bookkeeping is kept");
    }

    #[test]
    fn friends_are_known_through_relayed_links_only() {
        let pos = [[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [9.0, 0.0, 0.0]];
        // 0 hears 1, 1 hears 2: 0 knows 2 through 1; 3 hears nobody and nobody hears 3.
        let heard = vec![vec![1], vec![2], vec![], vec![]];
        let f = known_friends(&heard, &pos);
        assert_eq!(f[0].len(), 3);
        assert_eq!(f[2], f[0]);
        assert_eq!(f[3], vec![pos[3]]);
    }

    #[test]
    fn broadcasts_reach_every_uav_the_radio_carries_to_whatever_its_group() {
        let mut w = world(6, 1);
        w.uavs[5].group = 1;
        let pos: Vec<V3> = w.uavs.iter().map(|u| u.s.position()).collect();
        let mut rng = crate::world::stream(0, 3, 0);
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
