//! A trained policy, read from its folder, acting deterministically (the Gaussian's mean, clipped): in
//! evaluation, in `simulate --policy`, and as the confrontation guidance ([`swarm::ConfrontPolicy`]).

use std::path::Path;

use candle_core::{Device, Tensor};

use crate::checkpoint::{PolicyMeta, load_meta, load_weights};
use crate::error::PolicyError;
use crate::nets::Mlp;

pub struct Policy {
    pub meta: PolicyMeta,
    actor: Mlp,
}

impl Policy {
    pub fn load(dir: &Path) -> Result<Self, PolicyError> {
        let meta = load_meta(dir)?;
        let net = load_weights(dir, &meta)?;
        Ok(Self {
            meta,
            actor: net.actor,
        })
    }

    /// Refuse a policy trained on another environment (name or sizes).
    pub fn check(
        &self,
        dir: &Path,
        env: &str,
        obs_dim: usize,
        act_dim: usize,
    ) -> Result<(), PolicyError> {
        if self.meta.env != env || self.meta.obs_dim != obs_dim || self.meta.act_dim != act_dim {
            return Err(PolicyError::Mismatch {
                path: dir.join(crate::checkpoint::META),
                trained: self.meta.env.clone(),
                trained_obs: self.meta.obs_dim,
                trained_act: self.meta.act_dim,
                used: env.to_string(),
                used_obs: obs_dim,
                used_act: act_dim,
            });
        }
        Ok(())
    }

    /// The deterministic action for a raw observation: normalised with the training statistics, the actor's
    /// mean, clipped to the action bounds.
    pub fn action(&self, obs: &[f64]) -> Result<Vec<f32>, PolicyError> {
        let mut x = Vec::with_capacity(obs.len());
        if self.meta.ppo.normalize_obs {
            self.meta
                .obs_rms
                .normalize(obs, self.meta.ppo.obs_clip, &mut x);
        } else {
            x.extend(obs.iter().map(|&v| v as f32));
        }
        let t = Tensor::from_vec(x, (1, obs.len()), &Device::Cpu)?;
        let m = self.actor.forward(&t)?.flatten_all()?.to_vec1::<f32>()?;
        let h = self.meta.action_high;
        Ok(m.into_iter().map(|a| a.clamp(-h, h)).collect())
    }
}

impl swarm::ConfrontPolicy for Policy {
    fn name(&self) -> &str {
        "ppo"
    }

    fn acts_while_fusing(&self) -> bool {
        self.meta.ppo.env.act_while_fusing
    }

    fn act(&self, observation: &[f64]) -> [f64; 3] {
        // A shape error cannot happen past `check`; a failed tensor op falls back to action 0 (the heuristic).
        match self.action(observation) {
            Ok(a) if a.len() == 3 => [a[0] as f64, a[1] as f64, a[2] as f64],
            other => {
                tracing::warn!(
                    "policy gave no 3-D action ({other:?}); using the heuristic alone this step"
                );
                [0.0; 3]
            }
        }
    }
}
