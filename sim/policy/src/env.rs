//! The environment interface, in the style of Gymnasium / VMAS: reset with a seed, step with an action, a reward
//! with its named components, terminated (a true end: no bootstrap) apart from truncated (a time limit: the
//! trainer bootstraps from the final observation).

use serde::{Deserialize, Serialize};

/// The confrontation environment's own settings (`[env]` in a PPO config), apart from the learner's; see
/// [`crate::Confrontation::configured`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct EnvConfig {
    /// Episodes start from this many stored fission states, episode seed `s` from start `s mod start_pool`
    /// (1024: a 200k-step run draws each ~5 times, the policy's action noise makes every episode its own).
    /// 0: every episode flies its own approach from its own seed (no pool, nothing stored).
    pub start_pool: u64,
    /// The autopilot step used while training (s), instead of the scenario's `time.dt_autopilot` (0.01); none:
    /// the scenario's. Evaluation always flies the scenario's own step. A coarser step trains faster (the
    /// swarm step integrates `dt_swarm / dt_autopilot` autopilot steps) but flies slightly different
    /// trajectories: `swarmtwin bench ppo` reports how far apart the heuristic's figures are.
    pub dt_autopilot: Option<f64>,
    /// The agent also flies its sub-swarm home after disengaging (its action added to the return's navigation,
    /// one step at a time, until fusion) instead of the heuristic flying the whole return as one step. About
    /// half of the heuristic's parent risk accrues on the return (the threats follow the sub-swarm back to the
    /// waiting parent), out of reach of a policy that only confronts. The trained policy keeps this
    /// ([`swarm::ConfrontPolicy::acts_while_fusing`]). False: CleanRL-era behaviour, the heuristic returns.
    pub act_while_fusing: bool,
    /// After the fusion that ends an episode, fly on this long (s) with the heuristic and charge the risk the
    /// sub-swarm's former threats still pose to the parent to the last step (term `risk`, weight `w_risk`). The
    /// threats that followed a sub-swarm home reach the waiting parent after the fusion: with the heuristic,
    /// half of a fission_fusion run's parent risk comes after it. 0: the episode's reward ends at the fusion.
    pub risk_after_fusion_s: f64,
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            start_pool: 1024,
            dt_autopilot: None,
            act_while_fusing: false,
            risk_after_fusion_s: 0.0,
        }
    }
}

impl EnvConfig {
    /// No pool, the scenario's own step: every reset re-flies the approach (the reference the pool is tested
    /// against, and what evaluation does).
    pub fn exact() -> Self {
        Self {
            start_pool: 0,
            ..Self::default()
        }
    }

    pub fn validate(&self) -> Result<(), crate::PolicyError> {
        self.validate_into(&mut ranges::Ranges::default())
    }

    /// [`EnvConfig::validate`], noting each field's range in `ck` (the config reference's `env.*` rows).
    pub(crate) fn validate_into(&self, ck: &mut ranges::Ranges) -> Result<(), crate::PolicyError> {
        ck.check(
            "env.risk_after_fusion_s",
            self.risk_after_fusion_s.to_string(),
            self.risk_after_fusion_s >= 0.0 && self.risk_after_fusion_s.is_finite(),
            ">= 0 s",
        )?;
        ck.check(
            "env.dt_autopilot",
            self.dt_autopilot
                .map_or("none".to_string(), |dt| dt.to_string()),
            self.dt_autopilot
                .is_none_or(|dt| dt > 0.0 && dt.is_finite()),
            "a positive step in seconds that divides time.dt_swarm (or leave it out)",
        )?;
        Ok(())
    }

    /// [`EnvConfig::validate`], and the training step against the scenario's swarm step `dt_swarm`: it must
    /// divide it (a swarm step integrates a whole number of autopilot steps).
    pub fn validate_for(&self, dt_swarm: f64) -> Result<(), crate::PolicyError> {
        self.validate()?;
        if let Some(dt) = self.dt_autopilot {
            let ratio = dt_swarm / dt;
            if (ratio - ratio.round()).abs() > 1e-6 || ratio < 1.0 {
                return Err(crate::PolicyError::Config {
                    field: "env.dt_autopilot",
                    value: format!("{dt} (the scenario's time.dt_swarm is {dt_swarm})"),
                    allowed: "an integer divisor of time.dt_swarm, e.g. 0.1 for a 1 s swarm step",
                });
            }
        }
        Ok(())
    }
}

/// What one step returns.
#[derive(Debug, Clone)]
pub struct Step {
    /// The observation after the step (the final observation when the episode ended).
    pub obs: Vec<f32>,
    pub reward: f64,
    /// The reward's components before their weights, e.g. `("risk", 0.3)`: logged per iteration.
    pub terms: Vec<(&'static str, f64)>,
    pub terminated: bool,
    pub truncated: bool,
}

pub trait Env: Send + Sync {
    /// A name for logs, reports and checkpoints (`pendulum`, `fission_fusion`, ...).
    fn name(&self) -> String;
    fn obs_dim(&self) -> usize;
    fn act_dim(&self) -> usize;
    /// Actions are clipped to `[-action_high, action_high]` per dimension before [`Env::step`].
    fn action_high(&self) -> f32;
    /// Start an episode; the same seed gives the same episode.
    fn reset(&mut self, seed: u64) -> Vec<f32>;
    fn step(&mut self, action: &[f32]) -> Step;
}

/// A seed for episode `episode` of environment `env` in a run seeded `seed` (SplitMix64 of the three): every
/// environment gets its own stream of episodes, whatever the thread count.
pub fn episode_seed(seed: u64, env: usize, episode: u64) -> u64 {
    let mut z = seed
        .wrapping_add((env as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15))
        .wrapping_add(episode.wrapping_mul(0xD1B5_4A32_D192_ED03));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
