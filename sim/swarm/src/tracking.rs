//! Multi-target tracking of camera detections: one constant-velocity Kalman filter per track, detections fused
//! across UAVs by gated sequential updates (measurements of one tick are independent, so updating one after the
//! other is the joint update), new tracks from detections no track claims, confirmation after `confirm_hits`
//! updates, deletion after `max_coast_s` without one.
//!
//! Model: state `(p, v)` per axis with white-acceleration process noise of spectral density `q` (m²/s³);
//! measurement `z = p + n`, `n ~ N(0, σ² I)` with σ from the detection. With isotropic measurement noise the
//! three axes share one 2 × 2 covariance, so the filter is kept per axis exactly, not approximated.

use serde::{Deserialize, Serialize};

use crate::vec3::{V3, add, scale, sub};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackerConfig {
    /// Process noise spectral density (m²/s³): how hard the targets may manoeuvre.
    pub q: f64,
    /// Gate on the squared Mahalanobis distance (χ², 3 degrees of freedom: 11.34 is the 99 % gate).
    pub gate_chi2: f64,
    /// Updates before a track enters the threat picture.
    pub confirm_hits: u32,
    /// A track not updated for this long is dropped (s); at least 2.5 perception ticks in a world.
    pub max_coast_s: f64,
    /// Initial velocity standard deviation of a new track (m/s).
    pub init_speed_sigma: f64,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            q: 2.0,
            gate_chi2: 11.34,
            confirm_hits: 2,
            max_coast_s: 3.0,
            init_speed_sigma: 3.0,
        }
    }
}

/// One detection handed to the tracker: a position estimate (scene ENU) and its standard deviation per axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    pub position: V3,
    pub sigma: f64,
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
    pub hits: u32,
    pub confirmed: bool,
    pub alive: bool,
}

impl Track {
    /// Predict to time `t` (constant velocity).
    fn predict(&mut self, t: f64, q: f64) {
        let dt = t - self.t;
        if dt <= 0.0 {
            return;
        }
        self.position = add(self.position, scale(self.velocity, dt));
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
        (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]) / (self.cov[0][0] + m.sigma * m.sigma)
    }

    fn update(&mut self, m: &Measurement) {
        let s = self.cov[0][0] + m.sigma * m.sigma;
        let (kp, kv) = (self.cov[0][0] / s, self.cov[1][0] / s);
        let r = sub(m.position, self.position);
        self.position = add(self.position, scale(r, kp));
        self.velocity = add(self.velocity, scale(r, kv));
        let [[a, b], [_, d]] = self.cov;
        self.cov = [
            [(1.0 - kp) * a, (1.0 - kp) * b],
            [(1.0 - kp) * b, d - kv * b],
        ];
        self.last_update = self.t;
        self.hits += 1;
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
            tr.predict(t, self.cfg.q);
            if t - tr.last_update > self.cfg.max_coast_s {
                tr.alive = false;
            }
        }
    }

    /// Predict to `t`, then fuse the tick's measurements in order: each goes to the live track nearest within the
    /// gate (Mahalanobis), else starts a new track.
    pub fn update(&mut self, t: f64, measurements: &[Measurement]) {
        self.predict(t);
        for m in measurements {
            let best = self
                .tracks
                .iter()
                .filter(|tr| tr.alive)
                .map(|tr| (tr.distance2(m), tr.id))
                .filter(|&(d2, _)| d2 <= self.cfg.gate_chi2)
                .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            match best {
                Some((_, id)) => {
                    let tr = &mut self.tracks[id];
                    tr.update(m);
                    if tr.hits >= self.cfg.confirm_hits {
                        tr.confirmed = true;
                    }
                }
                None => {
                    let id = self.tracks.len();
                    let v = self.cfg.init_speed_sigma.powi(2);
                    self.tracks.push(Track {
                        id,
                        position: m.position,
                        velocity: [0.0; 3],
                        cov: [[m.sigma * m.sigma, 0.0], [0.0, v]],
                        t,
                        last_update: t,
                        hits: 1,
                        confirmed: self.cfg.confirm_hits <= 1,
                        alive: true,
                    });
                }
            }
        }
    }

    /// The confirmed live tracks.
    pub fn confirmed(&self) -> impl Iterator<Item = &Track> {
        self.tracks.iter().filter(|t| t.alive && t.confirmed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vec3::norm;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    #[test]
    fn follows_a_moving_target_from_noisy_fixes() {
        // A steady target: low process noise (the default q lets a homing target turn).
        let mut tr = Tracker::new(TrackerConfig {
            q: 0.05,
            ..Default::default()
        });
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let noise = Normal::new(0.0, 0.5).expect("sigma > 0");
        let truth = |t: f64| [10.0 + 2.0 * t, -3.0 + 1.0 * t, 20.0];
        for k in 0..40 {
            let t = k as f64 * 0.5;
            let p = truth(t);
            let z = [
                p[0] + noise.sample(&mut rng),
                p[1] + noise.sample(&mut rng),
                p[2] + noise.sample(&mut rng),
            ];
            tr.update(
                t,
                &[Measurement {
                    position: z,
                    sigma: 0.5,
                }],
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
            norm(sub(t.velocity, [2.0, 1.0, 0.0])) < 0.5,
            "{:?}",
            t.velocity
        );
    }

    #[test]
    fn two_observers_of_one_target_make_one_track_and_two_targets_two() {
        let mut tr = Tracker::new(TrackerConfig::default());
        let m = |x: f64| Measurement {
            position: [x, 0.0, 10.0],
            sigma: 0.5,
        };
        tr.update(0.0, &[m(0.0), m(0.3), m(30.0)]);
        tr.update(0.5, &[m(0.1), m(29.9)]);
        assert_eq!(tr.tracks.len(), 2);
        assert_eq!(tr.confirmed().count(), 2);
    }

    #[test]
    fn a_lone_false_alarm_is_never_confirmed_and_a_lost_track_is_dropped() {
        let cfg = TrackerConfig::default();
        let mut tr = Tracker::new(cfg.clone());
        let m = Measurement {
            position: [5.0, 5.0, 5.0],
            sigma: 0.5,
        };
        tr.update(0.0, &[m]);
        assert_eq!(tr.confirmed().count(), 0);
        tr.update(0.5, &[m]);
        assert_eq!(tr.confirmed().count(), 1);
        tr.predict(0.5 + cfg.max_coast_s + 0.1);
        assert_eq!(tr.confirmed().count(), 0);
        assert!(!tr.tracks[0].alive);
    }
}
