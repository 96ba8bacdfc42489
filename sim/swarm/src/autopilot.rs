//! The UAV autopilot: Mach-hold / heading-hold / altitude-hold (Proud, Pachter & D'Azzo 1999), discretised as in
//! the design note: exact zero-order hold for speed and heading, semi-implicit Euler for the altitude pair.

use std::f64::consts::{PI, TAU};

use crate::config::{AutopilotConfig, ParamKind};

/// Kinematic state of one UAV in scene ENU (`h = z`, heading counter-clockwise from east).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AirState {
    pub x: f64,
    pub y: f64,
    pub h: f64,
    /// Horizontal speed.
    pub v: f64,
    /// Heading (rad).
    pub psi: f64,
    /// Climb rate.
    pub hdot: f64,
}

impl AirState {
    /// The velocity vector fed back to the swarm controller: `(v cos ψ, v sin ψ, ḣ)`.
    pub fn velocity(&self) -> [f64; 3] {
        [self.v * self.psi.cos(), self.v * self.psi.sin(), self.hdot]
    }
    pub fn position(&self) -> [f64; 3] {
        [self.x, self.y, self.h]
    }
}

/// Autopilot commands, held for one swarm step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    pub v_c: f64,
    pub psi_c: f64,
    pub h_c: f64,
}

pub fn wrap_pi(a: f64) -> f64 {
    let mut a = (a + PI) % TAU;
    if a < 0.0 {
        a += TAU;
    }
    a - PI
}

/// Precomputed per-step factors for a fixed `dt` (the hot loop does no `exp`).
#[derive(Debug, Clone, Copy)]
pub struct Autopilot {
    pub cfg_v_min: f64,
    pub cfg_v_max: f64,
    dt: f64,
    ev: f64,
    epsi: f64,
    turn: f64,
    v_eps: f64,
    climb_max: f64,
    sink_max: f64,
    a_hdot: f64,
    a_h: f64,
}

impl Autopilot {
    pub fn new(c: &AutopilotConfig, dt: f64) -> Self {
        let [tau_v, tau_psi, p3, p4] = c.params;
        let (a_hdot, a_h) = match c.param_kind {
            ParamKind::TimeConstants => (1.0 / p3, 1.0 / p4),
            ParamKind::Gains => (p3, p4),
        };
        Self {
            cfg_v_min: c.v_min,
            cfg_v_max: c.v_max,
            dt,
            ev: (-dt / tau_v).exp(),
            epsi: (-dt / tau_psi).exp(),
            turn: c.n_max * c.g * dt,
            v_eps: c.v_eps,
            climb_max: c.climb_max,
            sink_max: c.sink_max,
            a_hdot,
            a_h,
        }
    }

    /// One autopilot step. Always inlined: the hot loop of [`Autopilot::run`] (and the quadrotor's reference) must
    /// not pay a call per step.
    #[inline(always)]
    pub fn step(&self, s: &mut AirState, c: &Command) {
        s.v = (c.v_c + (s.v - c.v_c) * self.ev).clamp(self.cfg_v_min, self.cfg_v_max);
        let target = c.psi_c + wrap_pi(s.psi - c.psi_c) * self.epsi;
        let max_turn = self.turn / s.v.max(self.v_eps);
        let dpsi = wrap_pi(target - s.psi).clamp(-max_turn, max_turn);
        s.psi = wrap_pi(s.psi + dpsi);
        let hddot = -self.a_hdot * s.hdot + self.a_h * (c.h_c - s.h);
        s.hdot = (s.hdot + hddot * self.dt).clamp(-self.sink_max, self.climb_max);
        s.h += s.hdot * self.dt;
        s.x += s.v * s.psi.cos() * self.dt;
        s.y += s.v * s.psi.sin() * self.dt;
    }

    /// `n` steps with the command held; returns the horizontal+vertical path length flown.
    #[inline]
    pub fn run(&self, s: &mut AirState, c: &Command, n: usize) -> f64 {
        let mut path = 0.0;
        for _ in 0..n {
            let (x, y, h) = (s.x, s.y, s.h);
            self.step(s, c);
            path += ((s.x - x).powi(2) + (s.y - y).powi(2) + (s.h - h).powi(2)).sqrt();
        }
        path
    }
}

/// §4: desired velocity -> autopilot commands. `t_h` is the altitude-command horizon (default Δt_swarm).
pub fn command_from_velocity(c: &AutopilotConfig, s: &AirState, vd: [f64; 3], t_h: f64) -> Command {
    let speed = (vd[0] * vd[0] + vd[1] * vd[1]).sqrt();
    let psi_c = if speed > 1e-9 {
        s.psi + wrap_pi(vd[1].atan2(vd[0]) - s.psi)
    } else {
        s.psi
    };
    Command {
        v_c: speed.clamp(c.v_min, c.v_max),
        psi_c,
        h_c: s.h + vd[2].clamp(-c.sink_max, c.climb_max) * t_h,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at_rest() -> AirState {
        AirState {
            x: 0.0,
            y: 0.0,
            h: 10.0,
            v: 0.0,
            psi: 0.0,
            hdot: 0.0,
        }
    }

    #[test]
    fn speed_step_response_is_first_order() {
        let c = AutopilotConfig::default();
        let ap = Autopilot::new(&c, 0.01);
        let mut s = at_rest();
        let cmd = Command {
            v_c: 0.5,
            psi_c: 0.0,
            h_c: 10.0,
        };
        for k in 1..=300 {
            ap.step(&mut s, &cmd);
            let t = k as f64 * 0.01;
            let want = 0.5 * (1.0 - (-t / 0.70).exp());
            assert!((s.v - want).abs() < 1e-9, "t={t}: {} vs {want}", s.v);
        }
        // 63.2 % at t = τ.
        let mut s = at_rest();
        ap.run(&mut s, &cmd, 70);
        assert!((s.v / 0.5 - 0.632).abs() < 1e-3);
    }

    #[test]
    fn heading_step_response_and_turn_limit() {
        let c = AutopilotConfig::default();
        let ap = Autopilot::new(&c, 0.01);
        let mut s = AirState {
            v: 0.5,
            ..at_rest()
        };
        let cmd = Command {
            v_c: 0.5,
            psi_c: 0.2,
            h_c: 10.0,
        };
        for k in 1..=500 {
            let before = s.psi;
            ap.step(&mut s, &cmd);
            let t = k as f64 * 0.01;
            assert!((s.psi - 0.2 * (1.0 - (-t / 3.32).exp())).abs() < 1e-9);
            assert!((s.psi - before).abs() <= c.n_max * c.g * 0.01 / s.v + 1e-12);
        }
        // A large heading error at high speed hits the overload limit.
        let c2 = AutopilotConfig { n_max: 0.01, ..c };
        let ap2 = Autopilot::new(&c2, 0.01);
        let mut s = AirState {
            v: 0.86,
            ..at_rest()
        };
        let before = s.psi;
        ap2.step(
            &mut s,
            &Command {
                v_c: 0.86,
                psi_c: 3.0,
                h_c: 10.0,
            },
        );
        assert!(((s.psi - before).abs() - 0.01 * 9.8 * 0.01 / 0.86).abs() < 1e-12);
    }

    #[test]
    fn climb_and_sink_limits_and_no_overshoot() {
        let c = AutopilotConfig::default();
        let ap = Autopilot::new(&c, 0.01);
        let mut s = at_rest();
        let up = Command {
            v_c: 0.0,
            psi_c: 0.0,
            h_c: 15.0,
        };
        let mut max_h: f64 = 0.0;
        for _ in 0..20_000 {
            ap.step(&mut s, &up);
            assert!(s.hdot <= 0.2 + 1e-12 && s.hdot >= -1.0 - 1e-12);
            max_h = max_h.max(s.h);
        }
        assert!(
            max_h <= 15.0 + 1e-9,
            "time-constant altitude loop must not overshoot: {max_h}"
        );
        assert!((s.h - 15.0).abs() < 1e-3);
        let mut s = at_rest();
        let down = Command {
            v_c: 0.0,
            psi_c: 0.0,
            h_c: 0.0,
        };
        for _ in 0..1000 {
            ap.step(&mut s, &down);
            assert!(s.hdot >= -1.0 - 1e-12);
        }
    }

    #[test]
    fn gains_mode_is_lightly_damped() {
        let c = AutopilotConfig {
            param_kind: ParamKind::Gains,
            climb_max: 10.0,
            sink_max: 10.0,
            ..Default::default()
        };
        let ap = Autopilot::new(&c, 0.01);
        let mut s = at_rest();
        let cmd = Command {
            v_c: 0.0,
            psi_c: 0.0,
            h_c: 11.0,
        };
        let max_h = (0..3000)
            .map(|_| {
                ap.step(&mut s, &cmd);
                s.h
            })
            .fold(0.0, f64::max);
        assert!(max_h > 11.3, "ζ ≈ 0.22 overshoots: {max_h}");
    }

    #[test]
    fn mapping_from_desired_velocity() {
        let c = AutopilotConfig::default();
        let s = AirState {
            psi: 3.0,
            ..at_rest()
        };
        let cmd = command_from_velocity(&c, &s, [-1.0, -0.01, 5.0], 1.0);
        assert_eq!(cmd.v_c, 0.86);
        assert!((cmd.psi_c - (-0.01f64).atan2(-1.0) - TAU).abs() < 1e-12); // unwrapped near ψ = 3
        assert!((cmd.h_c - 10.2).abs() < 1e-12);
    }
}
