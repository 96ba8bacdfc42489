//! PPO with GAE for continuous actions (CleanRL's `ppo_continuous_action.py` as the spec,
//! `shared/design/swarm-model.md` §7), on candle (CPU, f32): the environment trait and two environments
//! (Gymnasium's `Pendulum-v1`, the check of the PPO implementation itself; the swarm's confrontation phase),
//! running normalisation, the actor and critic, Adam, the training loop, safetensors checkpoints, the trained
//! policy as a [`swarm::ConfrontPolicy`], and the policy-versus-heuristic evaluation.
//!
//! Dependencies point one way: `env` <- `pendulum`, `confront`; `tanh` <- `nets` <- `adam` <- `ppo` -> `checkpoint`;
//! `policy` reads checkpoints; `eval` runs scenarios with a policy; `vec_env` batches `confront` environments.

/// Adam lives in the `optim` crate, shared with the detector's training.
pub use optim as adam;
pub mod bench;
pub mod checkpoint;
pub mod confront;
pub mod constraint;
pub mod env;
mod error;
pub mod eval;
pub mod gae;
pub mod nets;
pub mod normalize;
pub mod pendulum;
pub mod plots;
pub mod policy;
pub mod ppo;
pub mod tanh;
pub mod vec_env;

pub use confront::Confrontation;
pub use constraint::Constraint;
pub use env::{Env, Step};
pub use error::PolicyError;
pub use pendulum::Pendulum;
pub use policy::Policy;
pub use ppo::{PpoConfig, Trainer};
pub use vec_env::VecConfrontation;
