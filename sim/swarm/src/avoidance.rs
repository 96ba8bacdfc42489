//! Collision avoidance at the autopilot's rate (a model choice, `[avoidance]`; the swarm model has none).
//!
//! The swarm controller runs once per `dt_swarm` (1 s). Two UAVs of one group fly `d0` = 0.3 apart and can close
//! at up to 2 `v_max`, while the autopilot takes τ_v = 0.7 s to brake and τ_ψ = 3.3 s to turn, so a command one
//! second old can carry a pair into contact: over 400 ground-truth runs of `fission_fusion`, 20 collided with the
//! controller's separation alone. Here, every `every_s` between two swarm steps, each UAV flies its held command
//! and a few alternatives (brake, cruise, turn, climb or sink) through its own autopilot model for `horizon_s`,
//! against the neighbours it knows: the same list its controller used this step, each flown on at its velocity
//! from where it was heard (a neighbour known only from old news already sits nearer by its uncertainty). It keeps
//! the controller's command unless an alternative intrudes less into `r_safe` around them by more than its
//! deviation costs.
//! No UAV uses anything it could not know.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

use crate::autopilot::{AirState, Autopilot, Command, wrap_pi};
use crate::config::{AvoidanceConfig, SimConfig};
use crate::links::UavLinks;
use crate::vec3::{V3, add, norm, scale, sub};

/// Heading offsets of the candidate commands (rad).
const TURNS: [f64; 6] = [0.0, FRAC_PI_4, -FRAC_PI_4, FRAC_PI_2, -FRAC_PI_2, PI];

/// A neighbour as the avoidance knows it at a check: where it is (heard over a working link) or should be
/// (remembered from older news), its velocity, and the margin its position may be off by.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Known {
    pub p: V3,
    pub v: V3,
    /// Added to `r_safe` for this neighbour: twice the uncertainty of remembered news, 0 for a heard one.
    pub margin: f64,
}

/// The avoidance of one run's config: its constants and the autopilot model each UAV predicts itself with.
#[derive(Debug, Clone)]
pub struct Avoider {
    cfg: AvoidanceConfig,
    /// The UAV's autopilot at the prediction step (`every_s`).
    model: Autopilot,
    /// Prediction steps over the horizon.
    steps: usize,
    /// Autopilot steps between two checks.
    pub per: usize,
    v_max: f64,
}

impl Avoider {
    /// The avoider of a scaled, validated config; `None` when `avoidance.enabled` is false.
    pub fn new(cfg: &SimConfig) -> Option<Self> {
        let a = &cfg.avoidance;
        if !a.enabled {
            return None;
        }
        Some(Self {
            cfg: a.clone(),
            model: Autopilot::new(&cfg.autopilot, a.every_s),
            steps: (a.horizon_s / a.every_s).ceil().max(1.0) as usize,
            per: ((a.every_s / cfg.time.dt_autopilot).round() as usize).max(1),
            v_max: cfg.autopilot.v_max,
        })
    }

    /// How far away another UAV can matter within one swarm step and the horizon after it: the range within
    /// which `communicate` listens to UAVs outside the neighbourhood (other groups, beyond the `k` nearest).
    pub fn reach(cfg: &SimConfig) -> f64 {
        let a = &cfg.avoidance;
        a.r_safe + 2.0 * cfg.autopilot.v_max * (cfg.time.dt_swarm + a.horizon_s)
    }

    /// The neighbours UAV `links` belongs to (now at `s`) knows at `t` seconds into the step and that could come
    /// within r_safe of it over the horizon: those heard this step, from `now` (every UAV's position and velocity
    /// at this check) when `beacons` is on, else from `start` (at the step's start) flown on at their velocity;
    /// those remembered from older news, flown on likewise.
    pub fn gather(
        &self,
        links: &UavLinks,
        start: &[(V3, V3)],
        now: &[(V3, V3)],
        t: f64,
        s: &AirState,
        out: &mut Vec<Known>,
    ) {
        out.clear();
        for &j in links.heard.iter().chain(&links.others) {
            let (p, v) = if self.cfg.beacons {
                now[j as usize]
            } else {
                let (p, v) = start[j as usize];
                (add(p, scale(v, t)), v)
            };
            out.push(Known { p, v, margin: 0.0 });
        }
        out.extend(links.stale.iter().map(|&(q, v, sigma)| Known {
            p: add(q, scale(v, t)),
            v,
            margin: 2.0 * sigma,
        }));
        // Only those that could come within r_safe over the horizon.
        let (c, p) = (&self.cfg, s.position());
        out.retain(|k| {
            let closing = s.v.max(self.v_max) + norm(k.v);
            norm(sub(k.p, p)) < c.r_safe + k.margin + closing * c.horizon_s
        });
    }

    /// The command to hold until the next check: `nominal` (the controller's) unless an alternative intrudes less
    /// into the `near` neighbours' `r_safe` (as [`Avoider::gather`] leaves them) by more than its deviation costs.
    pub fn choose(&self, s: &AirState, nominal: &Command, near: &[Known]) -> Command {
        let c = &self.cfg;
        if near.is_empty() {
            return *nominal;
        }
        let keep = self.intrusion(s, nominal, near);
        if keep == 0.0 {
            return *nominal;
        }
        let mut best = (keep, *nominal);
        let speeds = [nominal.v_c, 0.0, 0.5 * self.v_max, self.v_max];
        let heights = [nominal.h_c, s.h - c.dz, s.h + c.dz];
        let n_heights = if c.dz > 0.0 { 3 } else { 1 };
        for &v_c in &speeds {
            for &turn in &TURNS {
                for &h_c in &heights[..n_heights] {
                    let cand = Command {
                        v_c,
                        psi_c: nominal.psi_c + turn,
                        h_c,
                    };
                    let dz_cost = if c.dz > 0.0 {
                        (h_c - nominal.h_c).abs() / c.dz
                    } else {
                        0.0
                    };
                    let cost = (v_c - nominal.v_c).abs() / self.v_max.max(1e-9)
                        + wrap_pi(turn).abs() / PI
                        + dz_cost;
                    let score = self.intrusion(s, &cand, near) + c.deviation_cost * cost;
                    if score < best.0 {
                        best = (score, cand);
                    }
                }
            }
        }
        best.1
    }

    /// How far flying `cmd` for the horizon intrudes into `r_safe` (plus each neighbour's margin) around `near`
    /// (already placed at the check's time): the deepest intrusion plus the mean one over the horizon's steps, so
    /// that among commands sharing the deepest (say, the one at the first step, when the UAV is already too close)
    /// the one that opens the gap soonest wins. 0: clear.
    fn intrusion(&self, s: &AirState, cmd: &Command, near: &[Known]) -> f64 {
        let mut s = *s;
        let dt = self.cfg.every_s;
        let (mut deepest, mut sum) = (0.0f64, 0.0);
        for k in 1..=self.steps {
            self.model.step(&mut s, cmd);
            let p = s.position();
            let tau = k as f64 * dt;
            let mut d = 0.0f64;
            for n in near {
                let gap = norm(sub(p, add(n.p, scale(n.v, tau))));
                d = d.max(self.cfg.r_safe + n.margin - gap);
            }
            deepest = deepest.max(d);
            sum += d.max(0.0);
        }
        deepest + sum / self.steps as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> SimConfig {
        let mut c = SimConfig::default();
        c.avoidance.enabled = true;
        c
    }

    fn state(x: f64, v: f64) -> AirState {
        AirState {
            x,
            y: 0.0,
            h: 10.0,
            v,
            psi: 0.0,
            hdot: 0.0,
        }
    }

    fn cruise(v_c: f64) -> Command {
        Command {
            v_c,
            psi_c: 0.0,
            h_c: 10.0,
        }
    }

    fn heard(p: V3, v: V3) -> Known {
        Known { p, v, margin: 0.0 }
    }

    #[test]
    fn disabled_is_none() {
        assert!(Avoider::new(&SimConfig::default()).is_none());
        assert!(Avoider::new(&cfg()).is_some());
    }

    #[test]
    fn a_clear_command_is_kept() {
        let a = Avoider::new(&cfg()).unwrap();
        let s = state(0.0, 0.86);
        // A neighbour 3 m to the side, flying the same way: never near.
        let known = [heard([0.0, 3.0, 10.0], [0.86, 0.0, 0.0])];
        assert_eq!(a.choose(&s, &cruise(0.86), &known), cruise(0.86));
        assert_eq!(a.choose(&s, &cruise(0.86), &[]), cruise(0.86));
    }

    #[test]
    fn a_neighbour_on_the_path_is_avoided_where_the_controllers_command_would_collide() {
        let c = cfg();
        let a = Avoider::new(&c).unwrap();
        let ap = Autopilot::new(&c.autopilot, c.time.dt_autopilot);
        // A neighbour hovering 0.6 m ahead, on the UAV's path.
        let q = [0.6, 0.0, 10.0];
        let known = [heard(q, [0.0; 3])];
        let gap = |s: &AirState| norm(sub(s.position(), q));
        let (mut blind, mut avoiding) = (state(0.0, 0.86), state(0.0, 0.86));
        let (mut min_blind, mut min_avoid) = (f64::INFINITY, f64::INFINITY);
        for _ in 0..20 {
            ap.run(&mut blind, &cruise(0.86), a.per);
            let cmd = a.choose(&avoiding, &cruise(0.86), &known);
            ap.run(&mut avoiding, &cmd, a.per);
            min_blind = min_blind.min(gap(&blind));
            min_avoid = min_avoid.min(gap(&avoiding));
        }
        assert!(min_blind < c.metrics.r_coll, "flies through: {min_blind}");
        assert!(min_avoid > c.metrics.r_coll, "keeps clear: {min_avoid}");
    }

    #[test]
    fn a_remembered_neighbours_margin_counts() {
        let a = Avoider::new(&cfg()).unwrap();
        let s = state(0.0, 0.0);
        let hold = cruise(0.0);
        // 0.5 m behind and still: clear when heard; too close when its news is uncertain by 0.2, so the UAV
        // moves off ahead.
        let q = [-0.5, 0.0, 10.0];
        assert_eq!(a.choose(&s, &hold, &[heard(q, [0.0; 3])]), hold);
        let unsure = Known {
            margin: 0.4,
            ..heard(q, [0.0; 3])
        };
        assert!(a.choose(&s, &hold, &[unsure]).v_c > 0.0);
    }

    #[test]
    fn heard_neighbours_come_from_this_check_or_are_flown_on() {
        let mut c = cfg();
        // Heard: UAV 1 (its neighbourhood) and UAVs 2 and 3 (other groups); 3 is too far to matter.
        let links = UavLinks {
            heard: vec![1],
            others: vec![2, 3],
            stale: vec![([1.2, 0.0, 0.0], [1.0, 0.0, 0.0], 0.1)],
            ..UavLinks::default()
        };
        let start = [
            ([0.0; 3], [0.0; 3]),
            ([0.5, 0.0, 0.0], [1.0, 0.0, 0.0]),
            ([1.0, 0.0, 0.0], [0.0; 3]),
            ([20.0, 0.0, 0.0], [0.0; 3]),
        ];
        let now = [
            ([0.0; 3], [0.0; 3]),
            ([0.8, 0.0, 0.0], [0.0; 3]),
            ([1.0, 0.5, 0.0], [0.0; 3]),
            ([20.0, 0.0, 0.0], [0.0; 3]),
        ];
        let me = AirState {
            h: 0.0,
            ..state(0.0, 0.0)
        };
        let mut out = Vec::new();
        Avoider::new(&c)
            .unwrap()
            .gather(&links, &start, &now, 0.5, &me, &mut out);
        let p: Vec<V3> = out.iter().map(|k| k.p).collect();
        assert_eq!(p, [[0.8, 0.0, 0.0], [1.0, 0.5, 0.0], [1.7, 0.0, 0.0]]);
        assert_eq!(out[2].margin, 0.2);
        c.avoidance.beacons = false;
        Avoider::new(&c)
            .unwrap()
            .gather(&links, &start, &now, 0.5, &me, &mut out);
        let p: Vec<V3> = out.iter().map(|k| k.p).collect();
        assert_eq!(p, [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.7, 0.0, 0.0]]);
    }
}
