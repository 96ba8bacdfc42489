//! A policy folder: `policy.safetensors` (actor, critic, log-std), `optimizer.safetensors` (Adam's moments, for
//! `--resume`) and `policy.json` (what was trained, on which environment, with which config, and the
//! normalisation statistics). Every file is written to a temporary name and renamed, so an interrupted write
//! never leaves a half checkpoint.

use std::collections::HashMap;
use std::path::Path;

use candle_core::{Device, Tensor, Var};
use serde::{Deserialize, Serialize};

use crate::adam::Adam;
use crate::error::PolicyError;
use crate::nets::{ActorCritic, Mlp};
use crate::normalize::{RewardScaler, RunningMeanStd};
use crate::ppo::{PpoConfig, Trainer};

pub const WEIGHTS: &str = "policy.safetensors";
pub const OPTIMIZER: &str = "optimizer.safetensors";
pub const META: &str = "policy.json";
pub const FORMAT: u32 = 1;

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PolicyMeta {
    pub format: u32,
    /// The environment it was trained on (`pendulum`, `fission_fusion`, ...).
    pub env: String,
    pub obs_dim: usize,
    pub act_dim: usize,
    /// Actions are clipped to ±this.
    pub action_high: f32,
    pub ppo: PpoConfig,
    pub iteration: usize,
    pub iterations: usize,
    pub global_step: u64,
    pub adam_step: u64,
    /// Observation statistics (used when `ppo.normalize_obs`).
    pub obs_rms: RunningMeanStd,
    pub rewards: RewardScaler,
    /// The constraint's multiplier λ (0 without a constraint).
    #[serde(default)]
    pub lambda: f64,
}

fn write_atomic(
    path: &Path,
    f: impl FnOnce(&Path) -> Result<(), PolicyError>,
) -> Result<(), PolicyError> {
    let tmp = path.with_extension("tmp");
    f(&tmp)?;
    std::fs::rename(&tmp, path).map_err(|e| PolicyError::file(path, e))
}

/// Write the trainer's state into `dir`.
pub fn save(dir: &Path, t: &Trainer) -> Result<(), PolicyError> {
    std::fs::create_dir_all(dir).map_err(|e| PolicyError::file(dir, e))?;
    let named = t.net.named_vars();
    let weights: HashMap<String, Tensor> = named
        .iter()
        .map(|(k, v)| (k.clone(), v.as_tensor().clone()))
        .collect();
    let mut moments = HashMap::new();
    for (k, (name, _)) in named.iter().enumerate() {
        let dev = &Device::Cpu;
        let m = Tensor::from_slice(&t.adam.m[k], t.adam.m[k].len(), dev)?;
        let v = Tensor::from_slice(&t.adam.v[k], t.adam.v[k].len(), dev)?;
        moments.insert(format!("m.{name}"), m);
        moments.insert(format!("v.{name}"), v);
    }
    let meta = PolicyMeta {
        format: FORMAT,
        env: t.envs[0].name(),
        obs_dim: t.obs_dim(),
        act_dim: t.act_dim(),
        action_high: t.action_high(),
        ppo: t.cfg.clone(),
        iteration: t.iteration,
        iterations: t.cfg.iterations(),
        global_step: t.global_step,
        adam_step: t.adam.t,
        obs_rms: t.obs_rms.clone(),
        rewards: t.rewards.clone(),
        lambda: t.lambda,
    };
    write_atomic(&dir.join(WEIGHTS), |p| {
        candle_core::safetensors::save(&weights, p).map_err(|e| PolicyError::file(p, e))
    })?;
    write_atomic(&dir.join(OPTIMIZER), |p| {
        candle_core::safetensors::save(&moments, p).map_err(|e| PolicyError::file(p, e))
    })?;
    write_atomic(&dir.join(META), |p| {
        let text = serde_json::to_string_pretty(&meta).expect("serialisable");
        std::fs::write(p, text).map_err(|e| PolicyError::file(p, e))
    })
}

pub fn load_meta(dir: &Path) -> Result<PolicyMeta, PolicyError> {
    let path = dir.join(META);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        PolicyError::file(
            &path,
            format!("cannot read it ({e}); train a policy into this folder with `swarmtwin train-policy -o DIR`"),
        )
    })?;
    let meta: PolicyMeta = serde_json::from_str(&text).map_err(|e| PolicyError::file(&path, e))?;
    if meta.format != FORMAT {
        return Err(PolicyError::file(
            &path,
            format!("format {} is not {FORMAT}; retrain the policy", meta.format),
        ));
    }
    Ok(meta)
}

fn load_tensors(path: &Path) -> Result<HashMap<String, Tensor>, PolicyError> {
    candle_core::safetensors::load(path, &Device::Cpu)
        .map_err(|e| PolicyError::file(path, format!("cannot read it as safetensors ({e})")))
}

fn take(map: &HashMap<String, Tensor>, key: &str, path: &Path) -> Result<Tensor, PolicyError> {
    map.get(key)
        .cloned()
        .ok_or_else(|| PolicyError::file(path, format!("has no tensor `{key}`")))
}

/// An MLP named `prefix` (`actor` / `critic`) from a weights file.
pub fn load_mlp(
    map: &HashMap<String, Tensor>,
    prefix: &str,
    layers: usize,
    path: &Path,
) -> Result<Mlp, PolicyError> {
    let mut vars = Vec::new();
    for k in 0..layers {
        let w = take(map, &format!("{prefix}.{k}.weight"), path)?;
        let b = take(map, &format!("{prefix}.{k}.bias"), path)?;
        vars.push((Var::from_tensor(&w)?, Var::from_tensor(&b)?));
    }
    Ok(Mlp::from_vars(vars))
}

/// The weights of a policy folder.
pub fn load_weights(dir: &Path, meta: &PolicyMeta) -> Result<ActorCritic, PolicyError> {
    let path = dir.join(WEIGHTS);
    let map = load_tensors(&path)?;
    let layers = meta.ppo.hidden.len() + 1;
    let actor = load_mlp(&map, "actor", layers, &path)?;
    let critic = load_mlp(&map, "critic", layers, &path)?;
    let log_std = Var::from_tensor(&take(&map, "log_std", &path)?)?;
    let shape = actor.vars[0].0.dims().to_vec();
    if shape != [meta.ppo.hidden[0], meta.obs_dim] {
        return Err(PolicyError::file(
            &path,
            format!(
                "actor input layer {shape:?} does not match policy.json (observation {})",
                meta.obs_dim
            ),
        ));
    }
    Ok(ActorCritic {
        actor,
        critic,
        log_std,
    })
}

/// Continue a run from `dir`: weights, Adam moments, statistics and counters; the environments start new
/// episodes. The config is the checkpoint's, with `total_steps` raised to `total_steps` when given.
pub fn resume(
    dir: &Path,
    envs: Vec<Box<dyn crate::Env>>,
    total_steps: Option<u64>,
) -> Result<Trainer, PolicyError> {
    let meta = load_meta(dir)?;
    let (od, ad) = (envs[0].obs_dim(), envs[0].act_dim());
    if meta.env != envs[0].name() || meta.obs_dim != od || meta.act_dim != ad {
        return Err(PolicyError::Mismatch {
            path: dir.join(META),
            trained: meta.env.clone(),
            trained_obs: meta.obs_dim,
            trained_act: meta.act_dim,
            used: envs[0].name(),
            used_obs: od,
            used_act: ad,
        });
    }
    let mut cfg = meta.ppo.clone();
    if let Some(t) = total_steps {
        cfg.total_steps = t;
    }
    let mut t = Trainer::new(cfg, envs)?;
    let net = load_weights(dir, &meta)?;
    let opath = dir.join(OPTIMIZER);
    let moments = load_tensors(&opath)?;
    let named = net.named_vars();
    let mut adam = Adam::new(
        named.iter().map(|(_, v)| v.clone()).collect(),
        t.cfg.learning_rate,
        t.cfg.adam_eps,
    )?;
    for (k, (name, _)) in named.iter().enumerate() {
        adam.m[k] = take(&moments, &format!("m.{name}"), &opath)?.to_vec1::<f32>()?;
        adam.v[k] = take(&moments, &format!("v.{name}"), &opath)?.to_vec1::<f32>()?;
        if adam.m[k].len() != adam.vars[k].elem_count() || adam.v[k].len() != adam.m[k].len() {
            return Err(PolicyError::file(
                &opath,
                format!("moments of `{name}` have the wrong size"),
            ));
        }
    }
    adam.t = meta.adam_step;
    t.net = net;
    t.adam = adam;
    t.obs_rms = meta.obs_rms;
    t.rewards = meta.rewards;
    t.lambda = meta.lambda;
    t.iteration = meta.iteration;
    t.global_step = meta.global_step;
    t.reset_envs();
    Ok(t)
}
