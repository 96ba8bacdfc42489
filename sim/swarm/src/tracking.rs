//! Multi-target tracking of the swarm's sightings: one constant-velocity Kalman filter per track. A perception tick
//! hands over one *scan* per observer (a perfect detector's one scan with ground truth; each camera UAV's sightings
//! with cameras). Inside a scan a target gives at most one measurement, so measurements and tracks are paired one
//! to one (global nearest neighbour: the gated pairs in order of their Mahalanobis distance); the scans of one tick
//! are independent, so fusing them one after the other is the joint update. A measurement no track claims starts a
//! tentative track. A track is *confirmed* once it was updated at `confirm_m` of its last `confirm_n` ticks (M of N),
//! so one false sighting, or the same false sighting from two UAVs in one tick, confirms nothing. A track not
//! updated for `max_coast_s` is dropped. Every measurement says whether it matched a friend's broadcast position;
//! a track most of whose updates did is a friend (identity at the track level). A friend's sighting that falls in
//! a confirmed threat's gate counts as evidence only: it does not move the threat's estimate.
//!
//! Model: state `(p, v)` per axis with white-acceleration process noise of spectral density `q` (m²/s³);
//! measurement `z = p + n`, `n ~ N(0, σ² I)` with σ from the detection. With isotropic measurement noise the
//! three axes share one 2 × 2 covariance, so the filter is kept per axis exactly, not approximated.

use serde::{Deserialize, Serialize};

use crate::vec3::{V3, add, norm, scale, sub};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct TrackerConfig {
    /// Process noise spectral density (m²/s³): how hard the targets may manoeuvre.
    pub q: f64,
    /// Gate on the squared Mahalanobis distance (χ², 3 degrees of freedom: 11.34 is the 99 % gate).
    pub gate_chi2: f64,
    /// M of N confirmation: a track enters the threat picture once it was updated at `confirm_m` of its last
    /// `confirm_n` perception ticks (1 of 1: every sighting is a threat at once).
    pub confirm_m: u32,
    /// Window of the M-of-N confirmation: a track is confirmed at `confirm_m` updates in its last `confirm_n` ticks.
    pub confirm_n: u32,
    /// A track not updated for this long is dropped (s); at least 2.5 perception ticks in a world.
    pub max_coast_s: f64,
    /// Initial velocity standard deviation of a new track (m/s).
    pub init_speed_sigma: f64,
    /// A target's half extent, added in quadrature to every camera sighting's standard deviation (paper units ×
    /// `units.length_scale`): cameras on different sides of a 0.8-unit disturbance sight different parts of it,
    /// and those sightings are still one target. (Ground truth's perfect fixes are of the centre.)
    pub extent: f64,
    /// A track is a friend while at least this fraction of its updates matched a friend's broadcast position
    /// (0..1]: a friend seen where its broadcast was late is still the friend its track has been.
    pub friend_fraction: f64,
    /// Re-identification of lost threats ([`ReidConfig`]).
    pub reid: ReidConfig,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            q: 2.0,
            gate_chi2: 11.34,
            confirm_m: 2,
            confirm_n: 3,
            max_coast_s: 3.0,
            init_speed_sigma: 3.0,
            extent: 0.4,
            friend_fraction: 0.5,
            reid: ReidConfig::default(),
        }
    }
}

/// The memory of a threat whose track was lost: a new confirmed track is the same threat (it keeps its sub-swarm,
/// and a disarmed threat stays disarmed) when it lies where the lost one could have flown since: within
/// `gate + max_speed · (t − t_lost)` of its last estimate, for at most `memory_s`. Of several, the one it is
/// nearest to relative to that reach.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct ReidConfig {
    /// How long a lost threat is remembered (s); 0: never (every new track is a new threat).
    pub memory_s: f64,
    /// The fastest a target is taken to fly (paper units × `units.length_scale` per second): the disturbances'
    /// speed 0.7 and the UAVs' 0.86 with a margin. It bounds a lost threat's reach and every track's velocity.
    pub max_speed: f64,
    /// The reach at the moment of loss (paper units × `units.length_scale`).
    pub gate: f64,
}

impl Default for ReidConfig {
    fn default() -> Self {
        Self {
            memory_s: 90.0,
            max_speed: 1.0,
            gate: 1.0,
        }
    }
}

/// One measurement handed to the tracker: a position estimate (scene ENU), its standard deviation per axis, and
/// whether it matched a friend's broadcast position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    pub position: V3,
    pub sigma: f64,
    pub friend: bool,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    pub id: usize,
    pub position: V3,
    pub velocity: V3,
    /// Per-axis covariance `[[p_pp, p_pv], [p_pv, p_vv]]`.
    pub cov: [[f64; 2]; 2],
    /// Time of the estimate (s).
    pub t: f64,
    pub last_update: f64,
    /// The estimate right after the last update (what re-identification starts from once the track is lost:
    /// the prediction since has only drifted).
    pub last_fix: V3,
    /// Ticks at which it was updated.
    pub hits: u32,
    /// Bit `k`: updated at the `k`-th last tick (bit 0: the latest).
    pub history: u32,
    /// Updates, and those that matched a friend.
    pub updates: u32,
    pub friend_updates: u32,
    /// Ticks at which its estimate lay on a friend the swarm knows ([`Tracker::mark_friends`]).
    pub friend_ticks: u32,
    pub confirmed: bool,
    pub alive: bool,
}

impl Track {
    /// Predict to time `t` (constant velocity, at most `max_speed`: no target flies faster, so a velocity beyond it
    /// is the filter fooled by a stray sighting and must not carry the estimate off while it coasts).
    fn predict(&mut self, t: f64, q: f64, max_speed: f64) {
        let dt = t - self.t;
        if dt <= 0.0 {
            return;
        }
        let v = norm(self.velocity);
        let step = if max_speed > 0.0 && v > max_speed {
            scale(self.velocity, max_speed / v)
        } else {
            self.velocity
        };
        self.position = add(self.position, scale(step, dt));
        let [[a, b], [_, d]] = self.cov;
        // F P Fᵀ + Q with F = [[1, dt], [0, 1]], Q = q [[dt³/3, dt²/2], [dt²/2, dt]].
        let pp = a + 2.0 * dt * b + dt * dt * d + q * dt.powi(3) / 3.0;
        let pv = b + dt * d + q * dt * dt / 2.0;
        let vv = d + q * dt;
        self.cov = [[pp, pv], [pv, vv]];
        self.t = t;
    }

    /// Squared Mahalanobis distance of a measurement from the predicted position.
    pub fn distance2(&self, m: &Measurement) -> f64 {
        let r = sub(m.position, self.position);
        let r2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
        let s = self.cov[0][0] + m.sigma * m.sigma;
        if s > 0.0 {
            r2 / s
        } else if r2 == 0.0 {
            0.0
        } else {
            f64::INFINITY
        }
    }

    /// Standard deviation of the position estimate per axis.
    pub fn sigma(&self) -> f64 {
        self.cov[0][0].max(0.0).sqrt()
    }

    fn update(&mut self, m: &Measurement) {
        let s = self.cov[0][0] + m.sigma * m.sigma;
        let (kp, kv) = if s > 0.0 {
            (self.cov[0][0] / s, self.cov[1][0] / s)
        } else {
            (1.0, 0.0)
        };
        let r = sub(m.position, self.position);
        self.position = add(self.position, scale(r, kp));
        self.velocity = add(self.velocity, scale(r, kv));

        let [[a, b], [_, d]] = self.cov;
        self.cov = [
            [(1.0 - kp) * a, (1.0 - kp) * b],
            [(1.0 - kp) * b, d - kv * b],
        ];
        self.last_update = self.t;
        self.last_fix = self.position;
        self.updates += 1;
        self.friend_updates += m.friend as u32;
    }

    /// Whether it stands for a threat: alive, confirmed, and not a friend.
    pub fn is_threat(&self, friend_fraction: f64) -> bool {
        self.alive && self.confirmed && !self.is_friend(friend_fraction)
    }

    /// Whether it is a friend: at least `fraction` of its updates matched a friend, or at least `fraction` of the
    /// ticks it was seen at its estimate lay on a friend the swarm knows.
    pub fn is_friend(&self, fraction: f64) -> bool {
        (self.updates > 0 && self.friend_updates as f64 >= fraction * self.updates as f64)
            || (self.hits > 0 && self.friend_ticks as f64 >= fraction * self.hits as f64)
    }
}

/// The tracks of one swarm (shared over its links). Track ids are indices into `tracks` and never reused.
#[derive(Debug, Clone, Default)]
pub struct Tracker {
    pub cfg: TrackerConfig,
    pub tracks: Vec<Track>,
}

impl Tracker {
    pub fn new(cfg: TrackerConfig) -> Self {
        Self {
            cfg,
            tracks: Vec::new(),
        }
    }

    /// Predict every live track to `t`; drop those not updated for `max_coast_s`.
    pub fn predict(&mut self, t: f64) {
        for tr in self.tracks.iter_mut().filter(|tr| tr.alive) {
            tr.predict(t, self.cfg.q, self.cfg.reid.max_speed);
            if t - tr.last_update > self.cfg.max_coast_s {
                tr.alive = false;
            }
        }
    }

    /// One perception tick at `t`: predict, fuse each scan in turn (one to one inside a scan), then age every
    /// live track's M-of-N history and confirm those that qualify.
    pub fn tick(&mut self, t: f64, scans: &[Vec<Measurement>]) {
        self.predict(t);
        let mut updated = vec![false; self.tracks.len()];
        for scan in scans {
            self.fuse_scan(t, scan, &mut updated);
        }
        let window = if self.cfg.confirm_n >= 32 {
            u32::MAX
        } else {
            (1u32 << self.cfg.confirm_n.max(1)) - 1
        };
        for tr in self.tracks.iter_mut().filter(|tr| tr.alive) {
            let hit = updated[tr.id];
            tr.history = (tr.history << 1) | hit as u32;
            tr.hits += hit as u32;
            if (tr.history & window).count_ones() >= self.cfg.confirm_m {
                tr.confirmed = true;
            }
        }
    }

    /// Global nearest neighbour inside one scan: gated (track, measurement) pairs by increasing distance, each
    /// track and measurement used once; the rest start tentative tracks.
    fn fuse_scan(&mut self, t: f64, scan: &[Measurement], updated: &mut Vec<bool>) {
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for tr in self.tracks.iter().filter(|tr| tr.alive) {
            for (k, m) in scan.iter().enumerate() {
                let d2 = tr.distance2(m);
                if d2 <= self.cfg.gate_chi2 {
                    pairs.push((d2, tr.id, k));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        let mut used = vec![false; scan.len()];
        let mut claimed = vec![false; self.tracks.len()];
        for (_, id, k) in pairs {
            if used[k] || claimed[id] {
                continue;
            }
            used[k] = true;
            claimed[id] = true;
            let tr = &mut self.tracks[id];
            if scan[k].friend && tr.confirmed && !tr.is_friend(self.cfg.friend_fraction) {
                // A friend's sighting in a threat's gate: evidence that the track may be a friend, but no update,
                // so the friends flying by do not carry a threat's estimate off with them.
                tr.updates += 1;
                tr.friend_updates += 1;
                continue;
            }
            updated[id] = true;
            tr.update(&scan[k]);
        }
        for (m, _) in scan.iter().zip(&used).filter(|(_, u)| !**u) {
            let id = self.tracks.len();
            let v = self.cfg.init_speed_sigma.powi(2);
            self.tracks.push(Track {
                id,
                position: m.position,
                velocity: [0.0; 3],
                cov: [[m.sigma * m.sigma, 0.0], [0.0, v]],
                t,
                last_update: t,
                last_fix: m.position,
                hits: 0,
                history: 0,
                updates: 1,
                friend_updates: m.friend as u32,
                friend_ticks: 0,
                confirmed: false,
                alive: true,
            });
            updated.push(true);
        }
    }

    /// Identity at the track level: each live track updated at the latest tick whose estimate is within the gate
    /// of a known friend (squared Mahalanobis distance under the track's and the friend's variances) gains a
    /// friend tick. A track fuses many sightings, so it can lie on a friend where single sightings, their range
    /// spoilt (a friend seen through a tree's translucent splats), did not.
    pub fn mark_friends(&mut self, friends: &[crate::news::Friend]) {
        if friends.is_empty() {
            return;
        }
        let gate = self.cfg.gate_chi2;
        for tr in self
            .tracks
            .iter_mut()
            .filter(|tr| tr.alive && tr.history & 1 == 1)
        {
            let on = friends.iter().any(|f| {
                let r = sub(tr.position, f.position);
                let r2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
                r2 <= gate * (tr.cov[0][0] + f.sigma * f.sigma).max(1e-12)
            });
            tr.friend_ticks += on as u32;
        }
    }

    /// The confirmed live tracks that are not friends.
    pub fn confirmed(&self) -> impl Iterator<Item = &Track> {
        let f = self.cfg.friend_fraction;
        self.tracks.iter().filter(move |t| t.is_threat(f))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vec3::norm;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    fn m(x: f64, y: f64) -> Measurement {
        Measurement {
            position: [x, y, 10.0],
            sigma: 0.5,
            friend: false,
        }
    }

    #[test]
    fn follows_a_moving_target_from_noisy_fixes() {
        // A steady target: low process noise (the default q lets a homing target turn).
        let mut tr = Tracker::new(TrackerConfig {
            q: 0.05,
            ..Default::default()
        });
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let noise = Normal::new(0.0, 0.5).expect("sigma > 0");
        let truth = |t: f64| [10.0 + 0.6 * t, -3.0 + 0.3 * t, 20.0];
        for k in 0..40 {
            let t = k as f64 * 0.5;
            let p = truth(t);
            let z = [
                p[0] + noise.sample(&mut rng),
                p[1] + noise.sample(&mut rng),
                p[2] + noise.sample(&mut rng),
            ];
            tr.tick(
                t,
                &[vec![Measurement {
                    position: z,
                    sigma: 0.5,
                    friend: false,
                }]],
            );
        }
        let live: Vec<_> = tr.confirmed().collect();
        assert_eq!(
            live.len(),
            1,
            "one target, one track: {:?}",
            tr.tracks.len()
        );
        let t = live[0];
        assert!(norm(sub(t.position, truth(t.t))) < 0.6, "{:?}", t.position);
        assert!(
            norm(sub(t.velocity, [0.6, 0.3, 0.0])) < 0.3,
            "{:?}",
            t.velocity
        );
    }

    #[test]
    fn two_observers_of_one_target_make_one_track_and_two_targets_two() {
        let mut tr = Tracker::new(TrackerConfig::default());
        tr.tick(0.0, &[vec![m(0.0, 0.0), m(30.0, 0.0)], vec![m(0.3, 0.0)]]);
        tr.tick(0.5, &[vec![m(0.1, 0.0), m(29.9, 0.0)]]);
        assert_eq!(tr.tracks.len(), 2);
        assert_eq!(tr.confirmed().count(), 2);
    }

    #[test]
    fn two_close_targets_in_one_scan_keep_two_tracks() {
        // Inside each other's gate: one to one inside a scan, so neither track swallows both.
        let mut tr = Tracker::new(TrackerConfig::default());
        for k in 0..5 {
            let x = k as f64 * 0.7;
            tr.tick(k as f64, &[vec![m(x, 0.0), m(x, 1.0)]]);
        }
        assert_eq!(tr.tracks.len(), 2);
        assert!((tr.tracks[0].position[1] - 0.0).abs() < 0.1);
        assert!((tr.tracks[1].position[1] - 1.0).abs() < 0.1);
    }

    #[test]
    fn m_of_n_confirms_and_a_false_alarm_seen_twice_in_one_tick_does_not() {
        let cfg = TrackerConfig::default();
        let mut tr = Tracker::new(cfg.clone());
        // Two UAVs report the same false alarm at one tick: one tick, not two.
        tr.tick(0.0, &[vec![m(5.0, 5.0)], vec![m(5.0, 5.0)]]);
        assert_eq!(tr.confirmed().count(), 0);
        tr.tick(1.0, &[]);
        tr.tick(2.0, &[]);
        assert_eq!(tr.confirmed().count(), 0, "1 of 3 ticks");
        // A real target: seen at ticks 3 and 5 of 3..5 -> 2 of 3.
        tr.tick(3.0, &[vec![m(-200.0, 0.0)]]);
        tr.tick(4.0, &[]);
        assert_eq!(tr.confirmed().count(), 0);
        tr.tick(5.0, &[vec![m(-200.0, 0.0)]]);
        assert_eq!(tr.confirmed().count(), 1);
        tr.predict(5.0 + cfg.max_coast_s + 0.1);
        assert_eq!(tr.confirmed().count(), 0, "lost");
    }

    #[test]
    fn a_stray_sighting_cannot_make_a_track_fly_faster_than_a_target() {
        let mut tr = Tracker::new(TrackerConfig::default());
        tr.tick(0.0, &[vec![m(0.0, 0.0)]]);
        tr.tick(1.0, &[vec![m(2.5, 0.0)]]);
        assert!(tr.tracks[0].velocity[0] > 1.5, "the filter's own estimate");
        let x = tr.tracks[0].position[0];
        tr.predict(4.0);
        let drift = tr.tracks[0].position[0] - x;
        assert!(
            (drift - 3.0 * TrackerConfig::default().reid.max_speed).abs() < 1e-9,
            "{drift}"
        );
    }

    #[test]
    fn friends_flying_by_do_not_carry_a_threat_off() {
        let mut tr = Tracker::new(TrackerConfig::default());
        for k in 0..3 {
            tr.tick(k as f64, &[vec![m(0.0, 0.0)]]);
        }
        assert_eq!(tr.confirmed().count(), 1);
        let friend = Measurement {
            friend: true,
            ..m(1.0, 0.0)
        };
        tr.tick(3.0, &[vec![friend]]);
        let t = &tr.tracks[0];
        assert!(t.position[0].abs() < 1e-9, "not moved: {:?}", t.position);
        assert_eq!(t.last_update, 2.0);
        assert_eq!(t.friend_updates, 1);
        assert_eq!(tr.tracks.len(), 1, "and no new track from it");
    }

    #[test]
    fn a_track_that_keeps_matching_a_friend_is_a_friend() {
        let mut tr = Tracker::new(TrackerConfig::default());
        let f = |friend| Measurement {
            friend,
            ..m(3.0, 3.0)
        };
        for (k, friend) in [true, true, false, true].into_iter().enumerate() {
            tr.tick(k as f64, &[vec![f(friend)]]);
        }
        assert_eq!(tr.tracks.len(), 1);
        assert!(tr.tracks[0].confirmed);
        assert!(
            tr.tracks[0].is_friend(0.5),
            "3 of 4 updates matched a friend"
        );
        assert_eq!(tr.confirmed().count(), 0, "a friend is no threat");
        // Foe-labelled sightings of a target that lies on a known friend, tick after tick.
        let mut tr = Tracker::new(TrackerConfig::default());
        let f = crate::news::Friend {
            position: [3.2, 3.0, 10.0],
            sigma: 0.1,
        };
        for k in 0..4 {
            tr.tick(k as f64, &[vec![m(3.0, 3.0)]]);
            tr.mark_friends(&[f]);
        }
        assert_eq!(tr.confirmed().count(), 0, "its estimate lies on a friend");
        let mut far = Tracker::new(TrackerConfig::default());
        for k in 0..4 {
            far.tick(k as f64, &[vec![m(9.0, 3.0)]]);
            far.mark_friends(&[f]);
        }
        assert_eq!(far.confirmed().count(), 1, "6 m from the friend: a threat");
    }
}
