//! Gymnasium's `Pendulum-v1` (swing-up), ported with its dynamics, reward, limits and the 200-step time limit:
//! the check of the PPO implementation itself, apart from the swarm task.
//! <https://gymnasium.farama.org/environments/classic_control/pendulum/>

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::env::{Env, Step};

pub const MAX_SPEED: f64 = 8.0;
pub const MAX_TORQUE: f64 = 2.0;
pub const DT: f64 = 0.05;
pub const G: f64 = 10.0;
pub const M: f64 = 1.0;
pub const L: f64 = 1.0;
/// `TimeLimit` of the registered environment.
pub const MAX_STEPS: usize = 200;

#[derive(Debug, Clone, Default)]
pub struct Pendulum {
    /// Angle (rad, 0 upright) and angular velocity (rad/s).
    pub th: f64,
    pub thdot: f64,
    pub steps: usize,
}

/// The angle wrapped to [-π, π).
pub fn angle_normalize(x: f64) -> f64 {
    use std::f64::consts::PI;
    (x + PI).rem_euclid(2.0 * PI) - PI
}

impl Pendulum {
    fn obs(&self) -> Vec<f32> {
        vec![
            self.th.cos() as f32,
            self.th.sin() as f32,
            self.thdot as f32,
        ]
    }
}

impl Env for Pendulum {
    fn name(&self) -> String {
        "pendulum".into()
    }
    fn obs_dim(&self) -> usize {
        3
    }
    fn act_dim(&self) -> usize {
        1
    }
    fn action_high(&self) -> f32 {
        MAX_TORQUE as f32
    }

    fn reset(&mut self, seed: u64) -> Vec<f32> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        self.th = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        self.thdot = rng.random_range(-1.0..1.0);
        self.steps = 0;
        self.obs()
    }

    fn step(&mut self, action: &[f32]) -> Step {
        let u = (action[0] as f64).clamp(-MAX_TORQUE, MAX_TORQUE);
        let cost = angle_normalize(self.th).powi(2) + 0.1 * self.thdot.powi(2) + 0.001 * u * u;
        let thdot = (self.thdot
            + (3.0 * G / (2.0 * L) * self.th.sin() + 3.0 / (M * L * L) * u) * DT)
            .clamp(-MAX_SPEED, MAX_SPEED);
        self.th += thdot * DT;
        self.thdot = thdot;
        self.steps += 1;
        Step {
            obs: self.obs(),
            reward: -cost,
            terms: vec![("cost", cost)],
            terminated: false,
            truncated: self.steps >= MAX_STEPS,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dynamics_match_gymnasium() {
        // Hand-computed from Gymnasium's step(): th = 1, thdot = 0.5, u = 1.5.
        let mut p = Pendulum {
            th: 1.0,
            thdot: 0.5,
            steps: 0,
        };
        let s = p.step(&[1.5]);
        let expect_thdot = 0.5 + (15.0 * 1f64.sin() + 3.0 * 1.5) * 0.05;
        assert!((p.thdot - expect_thdot).abs() < 1e-12);
        assert!((p.th - (1.0 + expect_thdot * 0.05)).abs() < 1e-12);
        assert!((s.reward + (1.0 + 0.1 * 0.25 + 0.001 * 2.25)).abs() < 1e-12);
        // Torque and speed limits.
        let mut p = Pendulum {
            th: 0.0,
            thdot: 7.9,
            steps: 0,
        };
        p.step(&[100.0]);
        assert_eq!(p.thdot, MAX_SPEED);
        assert!((angle_normalize(3.5) - (3.5 - 2.0 * std::f64::consts::PI)).abs() < 1e-12);
    }

    #[test]
    fn truncates_at_200_steps() {
        let mut p = Pendulum::default();
        p.reset(3);
        for k in 1..=MAX_STEPS {
            let s = p.step(&[0.0]);
            assert_eq!(s.truncated, k == MAX_STEPS);
            assert!(!s.terminated);
        }
    }
}
