//! A constraint on one reward term instead of a fixed weight (PPO-Lagrangian, Ray, Achiam & Amodei 2019,
//! "Benchmarking Safe Exploration in Deep RL"): the policy maximises `reward − λ · cost` where `cost` is one of the
//! environment's reward terms (the §7 risk by default), and after each rollout the multiplier takes one
//! projected gradient-ascent step on the constraint `E[cost per step] ≤ budget`:
//! `λ ← clip(λ + lr · (mean cost − budget), 0, max)`. λ grows while the policy takes more risk than the budget
//! allows and shrinks back to 0 once it is inside it, so the budget, not a hand-tuned weight, sets the trade-off.

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct Constraint {
    /// The reward term that is the cost (a name of [`crate::Step::terms`], e.g. `risk`).
    pub term: String,
    /// The allowed mean cost per environment step.
    pub budget: f64,
    /// Step size of the multiplier's update per iteration.
    pub lr: f64,
    /// λ at the start of training.
    pub init: f64,
    /// λ never exceeds this (keeps one bad rollout from swamping every other term).
    pub max: f64,
}

impl Default for Constraint {
    fn default() -> Self {
        Self {
            term: "risk".into(),
            budget: 0.25,
            lr: 2.0,
            init: 0.0,
            max: 20.0,
        }
    }
}

impl Constraint {
    /// The reward the policy learns from: `reward − λ · cost`.
    pub fn shaped(reward: f64, cost: f64, lambda: f64) -> f64 {
        reward - lambda * cost
    }

    /// The multiplier after a rollout whose mean cost per step was `mean_cost`.
    pub fn update(&self, lambda: f64, mean_cost: f64) -> f64 {
        (lambda + self.lr * (mean_cost - self.budget)).clamp(0.0, self.max)
    }

    /// This step's cost: the value of the term named [`Constraint::term`] (0 when the step has none).
    pub fn cost(&self, terms: &[(&'static str, f64)]) -> f64 {
        terms
            .iter()
            .find(|(k, _)| *k == self.term)
            .map_or(0.0, |(_, v)| *v)
    }

    pub fn validate(&self) -> Result<(), crate::PolicyError> {
        for (field, v, ok) in [
            ("constraint.budget", self.budget, self.budget >= 0.0),
            ("constraint.lr", self.lr, self.lr > 0.0),
            ("constraint.init", self.init, self.init >= 0.0),
            ("constraint.max", self.max, self.max >= self.init),
        ] {
            if !ok || !v.is_finite() {
                return Err(crate::PolicyError::Config {
                    field,
                    value: v.to_string(),
                    allowed: "finite; budget, init >= 0, lr > 0, max >= init",
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_multiplier_rises_over_budget_falls_under_it_and_stays_in_bounds() {
        let c = Constraint {
            budget: 0.1,
            lr: 2.0,
            max: 1.0,
            ..Constraint::default()
        };
        // 0 + 2 (0.3 − 0.1) = 0.4; 0.4 + 2 (0.25 − 0.1) = 0.7; then capped at 1; then 1 + 2 (0 − 0.1) = 0.8.
        let mut l = c.update(0.0, 0.3);
        assert!((l - 0.4).abs() < 1e-12, "{l}");
        l = c.update(l, 0.25);
        assert!((l - 0.7).abs() < 1e-12, "{l}");
        l = c.update(l, 0.9);
        assert_eq!(l, 1.0);
        l = c.update(l, 0.0);
        assert!((l - 0.8).abs() < 1e-12, "{l}");
        // Never below 0.
        assert_eq!(c.update(0.1, 0.0), 0.0);
        // The shaped reward and the cost of a step.
        assert!((Constraint::shaped(-0.5, 0.2, 0.8) - (-0.66)).abs() < 1e-12);
        assert_eq!(c.cost(&[("sinr", 1.0), ("risk", 0.25)]), 0.25);
        assert_eq!(c.cost(&[("sinr", 1.0)]), 0.0);
        assert!(
            Constraint {
                lr: 0.0,
                ..c.clone()
            }
            .validate()
            .is_err()
        );
    }
}
