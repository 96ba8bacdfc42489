//! Every hyper-parameter of the PPO loop ([`PpoConfig`]), apart from its running state ([`super::Trainer`]).

use serde::{Deserialize, Serialize};

use crate::constraint::Constraint;
use crate::env::EnvConfig;
use crate::error::PolicyError;

/// Every hyper-parameter, CleanRL's default unless noted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct PpoConfig {
    /// Environment steps in all, summed over the parallel environments (CleanRL: 1e6).
    pub total_steps: u64,
    /// Environments stepped in parallel (CleanRL: 1; here 16, with `num_steps` scaled so the batch stays 2048).
    pub num_envs: usize,
    /// Steps per environment per rollout (CleanRL: 2048 with one environment).
    pub num_steps: usize,
    /// Adam learning rate (3e-4).
    pub learning_rate: f64,
    /// Anneal the learning rate linearly to 0 over the run (true).
    pub anneal_lr: bool,
    /// Discount γ (0.99).
    pub gamma: f64,
    /// GAE λ (0.95).
    pub gae_lambda: f64,
    /// Minibatches per epoch (32).
    pub num_minibatches: usize,
    /// Epochs over each rollout (10).
    pub update_epochs: usize,
    /// Normalise advantages per minibatch (true).
    pub norm_adv: bool,
    /// Surrogate clipping ε (0.2).
    pub clip_coef: f64,
    /// Clip the value loss around the old values with the same ε (true).
    pub clip_vloss: bool,
    /// Entropy bonus coefficient (0.0).
    pub ent_coef: f64,
    /// Value-loss coefficient (0.5).
    pub vf_coef: f64,
    /// Global gradient-norm clip (0.5).
    pub max_grad_norm: f64,
    /// Stop an update's epochs early when the approximate KL exceeds this (none).
    pub target_kl: Option<f64>,
    /// Hidden layer sizes of both MLPs ([64, 64]).
    pub hidden: Vec<usize>,
    /// Normalise observations by running statistics, clipped to ±`obs_clip` (true, 10).
    pub normalize_obs: bool,
    /// Normalised observations are clipped to ±this.
    pub obs_clip: f64,
    /// Scale rewards by the running std of the discounted return, clipped to ±`reward_clip` (true, 10).
    pub normalize_reward: bool,
    /// Scaled rewards are clipped to ±this.
    pub reward_clip: f64,
    /// Adam ε (1e-5).
    pub adam_eps: f64,
    /// Seed of the initial weights, the action noise, the minibatch order and every episode.
    pub seed: u64,
    /// Learn under a constraint on one reward term (Lagrangian PPO) instead of its fixed weight alone: none by
    /// default (CleanRL); see [`Constraint`].
    pub constraint: Option<Constraint>,
    /// Initial log standard deviation of the action noise (CleanRL: 0, i.e. std 1 in action units).
    pub init_log_std: f64,
    /// The confrontation environment's settings (start pool, training autopilot step); unused by the pendulum.
    pub env: EnvConfig,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            total_steps: 1_000_000,
            num_envs: 16,
            num_steps: 128,
            learning_rate: 3e-4,
            anneal_lr: true,
            gamma: 0.99,
            gae_lambda: 0.95,
            num_minibatches: 32,
            update_epochs: 10,
            norm_adv: true,
            clip_coef: 0.2,
            clip_vloss: true,
            ent_coef: 0.0,
            vf_coef: 0.5,
            max_grad_norm: 0.5,
            target_kl: None,
            hidden: vec![64, 64],
            normalize_obs: true,
            obs_clip: 10.0,
            normalize_reward: true,
            reward_clip: 10.0,
            adam_eps: 1e-5,
            seed: 1,
            constraint: None,
            init_log_std: 0.0,
            env: EnvConfig::default(),
        }
    }
}

impl PpoConfig {
    /// The pendulum check's settings: RL Zoo's tuned PPO for `Pendulum-v1` (4 envs x 1024 steps, γ = 0.9,
    /// lr 1e-3, minibatch 64), without gSDE, over 300k steps.
    pub fn pendulum() -> Self {
        Self {
            total_steps: 300_000,
            num_envs: 4,
            num_steps: 1024,
            learning_rate: 1e-3,
            gamma: 0.9,
            num_minibatches: 64,
            ..Self::default()
        }
    }

    /// The confrontation's settings: CleanRL's, with 16 environments, and what made the policy beat the
    /// heuristic's risk (README, the confrontation policy): action noise starting at std 0.37 (log −1) so early
    /// policies stay near the heuristic they add to; the risk as a constraint (mean per step <= 0.25) instead of
    /// its weight alone; the agent flying the return too, charged with the risk its threats pose for 40 s after
    /// the fusion; episodes from a pool of 1024 stored fission states, at a 0.1 s autopilot step.
    pub fn confrontation() -> Self {
        Self {
            total_steps: 200_000,
            init_log_std: -1.0,
            constraint: Some(Constraint {
                budget: 0.25,
                lr: 2.0,
                max: 20.0,
                ..Constraint::default()
            }),
            env: EnvConfig {
                start_pool: 1024,
                dt_autopilot: Some(0.1),
                act_while_fusing: true,
                risk_after_fusion_s: 40.0,
            },
            ..Self::default()
        }
    }

    pub fn batch_size(&self) -> usize {
        self.num_envs * self.num_steps
    }

    pub fn minibatch_size(&self) -> usize {
        self.batch_size() / self.num_minibatches.max(1)
    }

    pub fn iterations(&self) -> usize {
        (self.total_steps as usize / self.batch_size().max(1)).max(1)
    }

    /// Reject impossible values, naming the field and its allowed range (the environment's and the constraint's
    /// first).
    pub fn validate(&self) -> Result<(), PolicyError> {
        let mut ck = ranges::Ranges::default();
        self.env.validate_into(&mut ck)?;
        if let Some(c) = &self.constraint {
            c.validate()?;
        }
        self.validate_into(&mut ck)
    }

    /// The allowed range of every top-level and `env` field [`validate`](Self::validate) checks, as its error states it
    /// (checked on the defaults): what the config reference prints.
    pub fn allowed_ranges() -> Vec<(String, String)> {
        let mut ranges = ranges::Ranges::default();
        let defaults = PpoConfig::default();
        defaults
            .env
            .validate_into(&mut ranges)
            .and_then(|()| defaults.validate_into(&mut ranges))
            .expect("the default PPO config is valid");
        ranges.into_vec()
    }

    fn validate_into(&self, ck: &mut ranges::Ranges) -> Result<(), PolicyError> {
        ck.check(
            "num_envs",
            self.num_envs.to_string(),
            self.num_envs >= 1,
            ">= 1",
        )?;
        ck.check(
            "num_steps",
            self.num_steps.to_string(),
            self.num_steps >= 1,
            ">= 1",
        )?;
        ck.check(
            "num_minibatches",
            self.num_minibatches.to_string(),
            self.num_minibatches >= 1 && self.num_minibatches <= self.batch_size(),
            "between 1 and num_envs * num_steps",
        )?;
        ck.check(
            "hidden",
            format!("{:?}", self.hidden),
            !self.hidden.is_empty() && !self.hidden.contains(&0),
            "non-empty sizes >= 1",
        )?;
        for (field, v, ok, allowed) in [
            (
                "learning_rate",
                self.learning_rate,
                self.learning_rate > 0.0,
                "> 0",
            ),
            (
                "gamma",
                self.gamma,
                (0.0..=1.0).contains(&self.gamma),
                "0..=1",
            ),
            (
                "gae_lambda",
                self.gae_lambda,
                (0.0..=1.0).contains(&self.gae_lambda),
                "0..=1",
            ),
            ("clip_coef", self.clip_coef, self.clip_coef > 0.0, "> 0"),
            (
                "max_grad_norm",
                self.max_grad_norm,
                self.max_grad_norm > 0.0,
                "> 0",
            ),
            ("obs_clip", self.obs_clip, self.obs_clip > 0.0, "> 0"),
            (
                "reward_clip",
                self.reward_clip,
                self.reward_clip > 0.0,
                "> 0",
            ),
        ] {
            ck.check(field, v.to_string(), ok && v.is_finite(), allowed)?;
        }
        Ok(())
    }
}
