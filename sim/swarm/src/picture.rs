//! The swarm's threat picture built from its tracks, one path for every perception mode: a perception tick fuses
//! the tick's scans into the [`Tracker`]; a confirmed track that is not a friend stands for one threat
//! ([`Threat`]); when the track is lost the threat is kept, marked not alive, with its last fix and the time of
//! that fix, and a later confirmed track that lies where it could have flown since is the same threat again
//! (re-identification, [`ReidConfig`]): it keeps its sub-swarm, and a threat disarmed by its fusion stays
//! disarmed, so the same disturbance under a new track id does not start a second fission.
//!
//! Why re-identification rather than coasting a track while no camera looks at it: a lured threat spends long
//! stretches behind the cameras (the sub-swarm flies away from it), and a constant-velocity prediction over tens of
//! seconds of a target that turns to home is no estimate at all; the reachable set (last estimate grown by the
//! fastest a threat flies) is an honest bound for as long as it is remembered.

use crate::threats::Threat;
use crate::tracking::{Measurement, ReidConfig, Tracker, TrackerConfig};
use crate::vec3::{norm, sub};

#[derive(Debug, Clone)]
pub struct ThreatPicture {
    pub tracker: Tracker,
    /// Track id -> threat index, once the track has stood for a threat.
    threat_of_track: Vec<Option<usize>>,
    /// Threat index -> the track that stands for it now.
    track_of_threat: Vec<usize>,
    /// Lost threats found again under a new track.
    pub reidentified: u64,
}

impl ThreatPicture {
    /// `tick_s`: the time between perception ticks. A track may coast for at least 2.5 ticks whatever
    /// `max_coast_s` says, so sparse ticks do not drop every track between them.
    pub fn new(cfg: &TrackerConfig, tick_s: f64) -> Self {
        let mut cfg = cfg.clone();
        cfg.max_coast_s = cfg.max_coast_s.max(2.5 * tick_s);
        Self {
            tracker: Tracker::new(cfg),
            threat_of_track: Vec::new(),
            track_of_threat: Vec::new(),
            reidentified: 0,
        }
    }

    fn reid(&self) -> &ReidConfig {
        &self.tracker.cfg.reid
    }

    /// A perception tick at `t`: fuse the scans (one per observer), mark the tracks that lie on a friend the
    /// swarm knows (`friends`, each with its standard deviation, extent included), then refresh `threats`.
    pub fn fuse(
        &mut self,
        t: f64,
        scans: &[Vec<Measurement>],
        friends: &[crate::news::Friend],
        threats: &mut Vec<Threat>,
    ) {
        self.tracker.tick(t, scans);
        self.tracker.mark_friends(friends);
        self.refresh(t, threats);
    }

    /// Predict the tracks to `t` (no measurements) and refresh `threats`.
    pub fn coast(&mut self, t: f64, threats: &mut Vec<Threat>) {
        self.tracker.predict(t);
        self.refresh(t, threats);
    }

    fn refresh(&mut self, t: f64, threats: &mut Vec<Threat>) {
        let friend = self.tracker.cfg.friend_fraction;
        self.threat_of_track.resize(self.tracker.tracks.len(), None);
        for k in 0..self.tracker.tracks.len() {
            let tr = &self.tracker.tracks[k];
            match self.threat_of_track[tr.id] {
                Some(o) if self.track_of_threat[o] == tr.id && threats[o].alive => {
                    let th = &mut threats[o];
                    th.position = tr.position;
                    th.velocity = tr.velocity;
                    if tr.is_friend(friend) {
                        // It was a friend all along: forgotten, never found again.
                        th.alive = false;
                        th.lost_at = None;
                    } else if !tr.alive {
                        // Remembered from its last fix, when it was last seen.
                        th.alive = false;
                        th.position = tr.last_fix;
                        th.lost_at = Some(tr.last_update.min(t));
                    }
                }
                None if tr.is_threat(friend) => {
                    let (id, p, v) = (tr.id, tr.position, tr.velocity);
                    let o = match self.remembered(t, p, threats) {
                        Some(o) => {
                            self.reidentified += 1;
                            self.track_of_threat[o] = id;
                            let th = &mut threats[o];
                            th.alive = true;
                            th.lost_at = None;
                            o
                        }
                        None => {
                            threats.push(Threat::seen(p, v));
                            self.track_of_threat.push(id);
                            threats.len() - 1
                        }
                    };
                    threats[o].position = p;
                    threats[o].velocity = v;
                    self.threat_of_track[id] = Some(o);
                }
                _ => {}
            }
        }
    }

    /// The lost threat a new track at `p` is, if any: lost at most `memory_s` ago and within its reach, the
    /// nearest relative to its reach (ties by index).
    fn remembered(&self, t: f64, p: crate::vec3::V3, threats: &[Threat]) -> Option<usize> {
        let r = self.reid();
        threats
            .iter()
            .enumerate()
            .filter_map(|(o, th)| {
                let lost = th.lost_at.filter(|_| !th.alive)?;
                let age = t - lost;
                if age > r.memory_s {
                    return None;
                }
                let reach = r.gate + r.max_speed * age.max(0.0);
                let d = norm(sub(p, th.position));
                (d <= reach).then_some((d / reach.max(1e-9), o))
            })
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
            .map(|(_, o)| o)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    impl ThreatPicture {
        fn fuse_(&mut self, t: f64, scans: &[Vec<Measurement>], threats: &mut Vec<Threat>) {
            self.fuse(t, scans, &[], threats);
        }
    }

    fn scan(ps: &[[f64; 3]]) -> Vec<Vec<Measurement>> {
        vec![
            ps.iter()
                .map(|&position| Measurement {
                    position,
                    sigma: 0.3,
                    friend: false,
                })
                .collect(),
        ]
    }

    #[test]
    fn confirmed_tracks_become_threats_and_dropped_ones_are_lost() {
        let cfg = TrackerConfig::default();
        let mut p = ThreatPicture::new(&cfg, 0.5);
        let mut threats = Vec::new();
        p.fuse_(0.0, &scan(&[[5.0, 0.0, 10.0]]), &mut threats);
        assert!(threats.is_empty(), "one sighting is not a track yet");
        p.fuse_(0.5, &scan(&[[5.0, 0.0, 10.0]]), &mut threats);
        assert_eq!(threats.len(), 1);
        assert!(threats[0].alive);
        p.coast(0.5 + cfg.max_coast_s + 0.1, &mut threats);
        assert_eq!(threats.len(), 1);
        assert!(!threats[0].alive);
        assert_eq!(
            threats[0].lost_at,
            Some(0.5),
            "remembered from its last fix"
        );
        assert_eq!(threats[0].position, [5.0, 0.0, 10.0]);
    }

    #[test]
    fn a_lost_threat_seen_again_within_its_reach_is_the_same_threat() {
        let cfg = TrackerConfig::default();
        let mut p = ThreatPicture::new(&cfg, 1.0);
        let mut threats = Vec::new();
        for t in [0.0, 1.0] {
            p.fuse_(t, &scan(&[[0.0, 0.0, 10.0]]), &mut threats);
        }
        // Confronted, then fused: disarmed.
        threats[0].group = None;
        threats[0].armed = false;
        threats[0].ever_assigned = true;
        p.coast(10.0, &mut threats);
        assert!(!threats[0].alive);
        // 20 s later a new track 12 m away: reach 1 + 1 * 20 = 21 m -> the same threat, still disarmed.
        for t in [30.0, 31.0] {
            p.fuse_(t, &scan(&[[12.0, 0.0, 10.0]]), &mut threats);
        }
        assert_eq!(threats.len(), 1, "no new threat");
        assert!(threats[0].alive && !threats[0].armed && threats[0].ever_assigned);
        assert_eq!(p.reidentified, 1);
        assert_eq!(threats[0].position[0], p.tracker.tracks[1].position[0]);
        // Far beyond any reach: a new threat.
        for t in [32.0, 33.0] {
            p.fuse_(
                t,
                &scan(&[[12.0, 0.0, 10.0], [200.0, 0.0, 10.0]]),
                &mut threats,
            );
        }
        assert_eq!(threats.len(), 2);
        assert!(threats[1].armed);
    }

    #[test]
    fn without_memory_every_new_track_is_a_new_threat() {
        let mut cfg = TrackerConfig::default();
        cfg.reid.memory_s = 0.0;
        let mut p = ThreatPicture::new(&cfg, 1.0);
        let mut threats = Vec::new();
        for t in [0.0, 1.0] {
            p.fuse_(t, &scan(&[[0.0, 0.0, 10.0]]), &mut threats);
        }
        p.coast(10.0, &mut threats);
        for t in [11.0, 12.0] {
            p.fuse_(t, &scan(&[[1.0, 0.0, 10.0]]), &mut threats);
        }
        assert_eq!(threats.len(), 2);
    }
}
