//! The environment interface, in the style of Gymnasium / VMAS: reset with a seed, step with an action, a reward
//! with its named components, terminated (a true end: no bootstrap) apart from truncated (a time limit: the
//! trainer bootstraps from the final observation).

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
