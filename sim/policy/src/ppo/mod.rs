//! The PPO loop (CleanRL `ppo_continuous_action.py`, read top to bottom): collect `num_steps` from every
//! environment in parallel, GAE, then `update_epochs` passes of clipped-surrogate minibatch updates with Adam.
//! Observation and reward normalisation as Gymnasium's wrappers; time-limit truncation bootstraps from the final
//! observation (a true termination does not). Deterministic for a fixed seed and thread count: every random draw
//! comes from a ChaCha stream of (seed, iteration), environments are stepped in parallel but merged in order.

use std::time::Instant;

use candle_core::{Device, Tensor};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use serde::Serialize;

use crate::adam::Adam;
use crate::constraint::Constraint;
use crate::env::{Env, episode_seed};
use crate::error::PolicyError;
use crate::gae::gae;
use crate::nets::{ActorCritic, entropy, log_prob};
use crate::normalize::{RewardScaler, RunningMeanStd};

mod config;
mod loss;

pub use config::PpoConfig;
pub use loss::{explained_variance, policy_loss, value_loss};

/// What one iteration (rollout + update) did.
#[derive(Debug, Clone, Serialize)]
pub struct IterationLog {
    pub iteration: usize,
    pub global_step: u64,
    /// Environment steps per second over this iteration (collection + update).
    pub sps: f64,
    pub collect_seconds: f64,
    pub update_seconds: f64,
    /// Episodes that ended in this iteration, their mean raw (unnormalised) return and length.
    pub episodes: usize,
    pub episodic_return: Option<f64>,
    pub episodic_length: Option<f64>,
    /// Mean per step of each reward component.
    pub reward_terms: Vec<(String, f64)>,
    pub learning_rate: f64,
    /// The constraint's multiplier this rollout learned with (0 without a constraint).
    pub lambda: f64,
    pub pg_loss: f64,
    pub v_loss: f64,
    pub entropy: f64,
    pub approx_kl: f64,
    pub clipfrac: f64,
    pub explained_variance: f64,
}

pub struct Trainer {
    pub cfg: PpoConfig,
    pub envs: Vec<Box<dyn Env>>,
    pub net: ActorCritic,
    pub adam: Adam,
    pub obs_rms: RunningMeanStd,
    pub rewards: RewardScaler,
    /// The constraint's multiplier λ (0 without a constraint).
    pub lambda: f64,
    /// Iterations done.
    pub iteration: usize,
    pub global_step: u64,
    obs_dim: usize,
    act_dim: usize,
    action_high: f32,
    /// Normalised current observation of every environment, `[e * obs_dim + k]`.
    obs: Vec<f32>,
    /// Whether each environment's current observation starts a new episode.
    done: Vec<bool>,
    episodes: Vec<u64>,
    ep_return: Vec<f64>,
    ep_len: Vec<usize>,
    /// Where the network runs: see [`on_net`].
    net_pool: Option<std::sync::Arc<rayon::ThreadPool>>,
}

/// Run `f` (network work) on a one-thread pool of its own when candle's kernels are single-threaded
/// (`RAYON_NUM_THREADS=1`, which the CLI sets for candle after sizing the global pool, see
/// [`single_threaded_candle`]), else on the caller's pool. At these network sizes candle's threaded kernels cost
/// more in synchronisation than they gain (1.2 s against 0.77 s per pendulum update, 2 cores); the
/// environments keep the global pool's threads.
fn on_net<R: Send>(
    pool: &Option<std::sync::Arc<rayon::ThreadPool>>,
    f: impl FnOnce() -> R + Send,
) -> R {
    match pool {
        Some(p) => p.install(f),
        None => f(),
    }
}

/// Whether candle's CPU kernels run single-threaded in this process.
pub fn single_threaded_candle() -> bool {
    candle_core::utils::get_num_threads() == 1
}

fn tensor(data: &[f32], rows: usize, cols: usize) -> Result<Tensor, PolicyError> {
    Ok(Tensor::from_slice(data, (rows, cols), &Device::Cpu)?)
}

fn vec1(t: &Tensor) -> Result<Vec<f32>, PolicyError> {
    Ok(t.flatten_all()?.to_vec1::<f32>()?)
}

impl Trainer {
    /// A fresh run: new weights and statistics; every environment reset.
    pub fn new(cfg: PpoConfig, envs: Vec<Box<dyn Env>>) -> Result<Self, PolicyError> {
        cfg.validate()?;
        if envs.len() != cfg.num_envs {
            return Err(PolicyError::Config {
                field: "num_envs",
                value: format!("{} (but {} environments given)", cfg.num_envs, envs.len()),
                allowed: "the number of environments",
            });
        }
        let (od, ad) = (envs[0].obs_dim(), envs[0].act_dim());
        let net = ActorCritic::new(od, ad, &cfg.hidden, cfg.seed)?;
        if cfg.init_log_std != 0.0 {
            net.log_std
                .set(&(net.log_std.as_tensor().ones_like()? * cfg.init_log_std)?)?;
        }
        let vars = net.named_vars().into_iter().map(|(_, v)| v).collect();
        let adam = Adam::new(vars, cfg.learning_rate, cfg.adam_eps)?;
        let n = envs.len();
        let action_high = envs[0].action_high();
        let mut t = Self {
            obs_rms: RunningMeanStd::new(od),
            rewards: RewardScaler::new(n, cfg.gamma),
            net,
            adam,
            lambda: cfg.constraint.as_ref().map_or(0.0, |c| c.init),
            iteration: 0,
            global_step: 0,
            obs_dim: od,
            act_dim: ad,
            action_high,
            obs: Vec::new(),
            done: vec![false; n],
            episodes: vec![0; n],
            ep_return: vec![0.0; n],
            ep_len: vec![0; n],
            net_pool: if single_threaded_candle() {
                Some(std::sync::Arc::new(
                    rayon::ThreadPoolBuilder::new()
                        .num_threads(1)
                        .build()
                        .map_err(|e| PolicyError::Config {
                            field: "threads",
                            value: e.to_string(),
                            allowed: "a thread pool",
                        })?,
                ))
            } else {
                None
            },
            cfg,
            envs,
        };
        t.reset_envs();
        Ok(t)
    }

    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    pub fn act_dim(&self) -> usize {
        self.act_dim
    }
    pub fn action_high(&self) -> f32 {
        self.action_high
    }

    /// Start a new episode in every environment (a fresh run, or a resumed one: the environments' own state is
    /// not part of a checkpoint).
    pub fn reset_envs(&mut self) {
        let seed = self.cfg.seed;
        let it = self.iteration as u64;
        let raw: Vec<Vec<f32>> = self
            .envs
            .par_iter_mut()
            .enumerate()
            .map(|(e, env)| env.reset(episode_seed(seed, e, (it << 32) | 0xFFFF_FFFF)))
            .collect();
        self.done.iter_mut().for_each(|d| *d = false);
        self.ep_return.iter_mut().for_each(|r| *r = 0.0);
        self.ep_len.iter_mut().for_each(|l| *l = 0);
        self.obs = self.normalize_new(&raw, true);
    }

    /// Normalise newly arrived raw observations (updating the running statistics when `update`).
    fn normalize_new(&mut self, raw: &[Vec<f32>], update: bool) -> Vec<f32> {
        if !self.cfg.normalize_obs {
            return raw.concat();
        }
        let flat: Vec<f64> = raw.iter().flatten().map(|&x| x as f64).collect();
        if update {
            self.obs_rms.update(&flat);
        }
        let mut out = Vec::with_capacity(flat.len());
        for r in flat.chunks_exact(self.obs_dim) {
            self.obs_rms.normalize(r, self.cfg.obs_clip, &mut out);
        }
        out
    }

    fn learning_rate(&self) -> f64 {
        if self.cfg.anneal_lr {
            let frac = 1.0 - self.iteration as f64 / self.cfg.iterations() as f64;
            self.cfg.learning_rate * frac.max(0.0)
        } else {
            self.cfg.learning_rate
        }
    }

    pub fn done_training(&self) -> bool {
        self.iteration >= self.cfg.iterations()
    }

    /// One iteration: rollout, GAE, update.
    pub fn iterate(&mut self) -> Result<IterationLog, PolicyError> {
        let start = Instant::now();
        let (n, od, ad, steps) = (
            self.envs.len(),
            self.obs_dim,
            self.act_dim,
            self.cfg.num_steps,
        );
        let mut rng = ChaCha8Rng::seed_from_u64(self.cfg.seed);
        rng.set_stream(self.iteration as u64 + 1);
        let lr = self.learning_rate();
        self.adam.lr = lr;
        let b = n * steps;
        let mut b_obs = Vec::with_capacity(b * od);
        let mut b_act = Vec::with_capacity(b * ad);
        let mut b_logp = Vec::with_capacity(b);
        let mut b_val = Vec::with_capacity(b);
        let mut b_rew = Vec::with_capacity(b);
        let mut b_done = Vec::with_capacity(b);
        let mut finished: Vec<(f64, usize)> = Vec::new();
        let mut term_sums: Vec<(String, f64)> = Vec::new();
        let mut cost_sum = 0.0;
        let high = self.action_high;
        // --- Rollout.
        for _ in 0..steps {
            b_obs.extend_from_slice(&self.obs);
            b_done.extend(self.done.iter().map(|&d| d as u8 as f32));
            let Sampled {
                actions,
                logp,
                values: value,
            } = on_net(&self.net_pool, || self.act(&self.obs, &mut rng))?;
            let results: Vec<_> = self
                .envs
                .par_iter_mut()
                .zip(actions.par_chunks(ad))
                .map(|(env, a)| {
                    let a: Vec<f32> = a.iter().map(|x| x.clamp(-high, high)).collect();
                    env.step(&a)
                })
                .collect();
            self.global_step += n as u64;
            let mut raw_rewards = Vec::with_capacity(n);
            let mut done = Vec::with_capacity(n);
            let mut truncated_final: Vec<(usize, Vec<f32>)> = Vec::new();
            let mut next_raw: Vec<Vec<f32>> = Vec::with_capacity(n);
            let mut resets = Vec::new();
            for (e, s) in results.into_iter().enumerate() {
                let learned = match &self.cfg.constraint {
                    Some(c) => {
                        let cost = c.cost(&s.terms);
                        cost_sum += cost;
                        Constraint::shaped(s.reward, cost, self.lambda)
                    }
                    None => s.reward,
                };
                raw_rewards.push(learned);
                for (k, (name, v)) in s.terms.iter().enumerate() {
                    if term_sums.len() <= k {
                        term_sums.push((name.to_string(), 0.0));
                    }
                    term_sums[k].1 += v;
                }
                self.ep_return[e] += s.reward;
                self.ep_len[e] += 1;
                let d = s.terminated || s.truncated;
                done.push(d);
                if d {
                    finished.push((self.ep_return[e], self.ep_len[e]));
                    self.ep_return[e] = 0.0;
                    self.ep_len[e] = 0;
                    if s.truncated && !s.terminated {
                        truncated_final.push((e, s.obs.clone()));
                    }
                    self.episodes[e] += 1;
                    resets.push(e);
                }
                next_raw.push(s.obs);
            }
            // Auto-reset finished environments (in parallel, merged in order).
            let seed = self.cfg.seed;
            let episodes = &self.episodes;
            let fresh: Vec<(usize, Vec<f32>)> = self
                .envs
                .par_iter_mut()
                .enumerate()
                .filter(|(e, _)| resets.contains(e))
                .map(|(e, env)| (e, env.reset(episode_seed(seed, e, episodes[e]))))
                .collect();
            for (e, o) in fresh {
                next_raw[e] = o;
            }
            let mut r: Vec<f64> = if self.cfg.normalize_reward {
                self.rewards
                    .scale(&raw_rewards, &done, self.cfg.reward_clip)
            } else {
                raw_rewards
            };
            if !truncated_final.is_empty() {
                // Bootstrap a time-limit end from the final observation's value.
                let raw: Vec<Vec<f32>> = truncated_final.iter().map(|(_, o)| o.clone()).collect();
                let norm = self.normalize_new(&raw, false);
                let v = on_net(&self.net_pool, || self.values(&norm))?;
                for ((e, _), v) in truncated_final.iter().zip(v) {
                    r[*e] += self.cfg.gamma * v as f64;
                }
            }
            b_act.extend_from_slice(&actions);
            b_logp.extend_from_slice(&logp);
            b_val.extend_from_slice(&value);
            b_rew.extend(r.iter().map(|&x| x as f32));
            self.obs = self.normalize_new(&next_raw, true);
            self.done = done;
        }
        let next_value = on_net(&self.net_pool, || self.values(&self.obs))?;
        let next_done: Vec<f32> = self.done.iter().map(|&d| d as u8 as f32).collect();
        let (adv, ret) = gae(
            &b_rew,
            &b_val,
            &b_done,
            &next_value,
            &next_done,
            n,
            self.cfg.gamma as f32,
            self.cfg.gae_lambda as f32,
        );
        let collect_seconds = start.elapsed().as_secs_f64();
        // The multiplier's step on this rollout's mean cost per step (used from the next rollout on).
        let lambda = self.lambda;
        if let Some(c) = &self.cfg.constraint {
            self.lambda = c.update(self.lambda, cost_sum / b as f64);
        }
        // --- Update.
        let t_update = Instant::now();
        let batch = Batch {
            obs: &b_obs,
            act: &b_act,
            logp: &b_logp,
            val: &b_val,
            adv: &adv,
            ret: &ret,
        };
        let pool = self.net_pool.clone();
        let stats = on_net(&pool, || self.update(&batch, &mut rng))?;
        self.iteration += 1;
        let update_seconds = t_update.elapsed().as_secs_f64();
        let seconds = start.elapsed().as_secs_f64();
        let (episodes, episodic_return, episodic_length) = if finished.is_empty() {
            (0, None, None)
        } else {
            let k = finished.len() as f64;
            (
                finished.len(),
                Some(finished.iter().map(|f| f.0).sum::<f64>() / k),
                Some(finished.iter().map(|f| f.1 as f64).sum::<f64>() / k),
            )
        };
        Ok(IterationLog {
            iteration: self.iteration,
            global_step: self.global_step,
            sps: b as f64 / seconds.max(1e-9),
            collect_seconds,
            update_seconds,
            episodes,
            episodic_return,
            episodic_length,
            reward_terms: term_sums
                .into_iter()
                .map(|(k, v)| (k, v / b as f64))
                .collect(),
            learning_rate: lr,
            lambda,
            pg_loss: stats.pg_loss,
            v_loss: stats.v_loss,
            entropy: stats.entropy,
            approx_kl: stats.approx_kl,
            clipfrac: stats.clipfrac,
            explained_variance: explained_variance(&b_val, &ret),
        })
    }

    /// Sample actions for the current observations (`n x obs_dim`, normalised): the Gaussian around the actor's
    /// mean, its log-density, and the critic's values.
    fn act(&self, obs: &[f32], rng: &mut ChaCha8Rng) -> Result<Sampled, PolicyError> {
        let (od, ad) = (self.obs_dim, self.act_dim);
        let n = obs.len() / od;
        let obs_t = tensor(obs, n, od)?;
        let mean = self.net.mean(&obs_t)?;
        let value = vec1(&self.net.value(&obs_t)?)?;
        let std: Vec<f32> = vec1(&self.net.log_std.exp()?)?;
        let actions: Vec<f32> = vec1(&mean)?
            .iter()
            .enumerate()
            .map(|(i, m)| {
                let eps: f64 = StandardNormal.sample(rng);
                m + std[i % ad] * eps as f32
            })
            .collect();
        let act_t = tensor(&actions, n, ad)?;
        let logp = vec1(&log_prob(&mean, self.net.log_std.as_tensor(), &act_t)?)?;
        Ok(Sampled {
            actions,
            logp,
            values: value,
        })
    }

    /// Critic values of normalised observations (`rows x obs_dim`).
    fn values(&self, obs: &[f32]) -> Result<Vec<f32>, PolicyError> {
        let rows = obs.len() / self.obs_dim;
        vec1(&self.net.value(&tensor(obs, rows, self.obs_dim)?)?)
    }

    /// `update_epochs` passes over the batch in shuffled minibatches: clipped surrogate, (clipped) value loss,
    /// entropy bonus, one Adam step each.
    fn update(&mut self, b: &Batch, rng: &mut ChaCha8Rng) -> Result<UpdateStats, PolicyError> {
        let (od, ad) = (self.obs_dim, self.act_dim);
        let total = b.logp.len();
        let mb = self.cfg.minibatch_size().max(1);
        let c = self.cfg.clip_coef;
        let mut order: Vec<usize> = (0..total).collect();
        let mut s = UpdateStats::default();
        let mut count = 0usize;
        'epochs: for _ in 0..self.cfg.update_epochs {
            order.shuffle(rng);
            for idx in order.chunks(mb) {
                let m = idx.len();
                let gather = |src: &[f32], w: usize| -> Vec<f32> {
                    idx.iter()
                        .flat_map(|&i| src[i * w..(i + 1) * w].iter().copied())
                        .collect()
                };
                let obs = tensor(&gather(b.obs, od), m, od)?;
                let act = tensor(&gather(b.act, ad), m, ad)?;
                let old_logp = Tensor::from_vec(gather(b.logp, 1), m, &Device::Cpu)?;
                let old_v = Tensor::from_vec(gather(b.val, 1), m, &Device::Cpu)?;
                let ret = Tensor::from_vec(gather(b.ret, 1), m, &Device::Cpu)?;
                let mut adv = gather(b.adv, 1);
                if self.cfg.norm_adv && m > 1 {
                    let mean = adv.iter().sum::<f32>() / m as f32;
                    let var =
                        adv.iter().map(|a| (a - mean).powi(2)).sum::<f32>() / (m as f32 - 1.0);
                    let sd = var.sqrt();
                    adv.iter_mut().for_each(|a| *a = (*a - mean) / (sd + 1e-8));
                }
                let adv = Tensor::from_vec(adv, m, &Device::Cpu)?;
                let mean = self.net.mean(&obs)?;
                let logp = log_prob(&mean, self.net.log_std.as_tensor(), &act)?;
                let logratio = (&logp - &old_logp)?;
                let ratio = logratio.exp()?;
                // Diagnostics (no gradient needed).
                let r = vec1(&ratio)?;
                let lr = vec1(&logratio)?;
                let kl =
                    r.iter().zip(&lr).map(|(r, l)| (r - 1.0) - l).sum::<f32>() as f64 / m as f64;
                let clipfrac =
                    r.iter().filter(|r| (**r - 1.0).abs() as f64 > c).count() as f64 / m as f64;
                let pg_loss = policy_loss(&ratio, &adv, c)?;
                let v = self.net.value(&obs)?;
                let v_loss = value_loss(&v, &old_v, &ret, self.cfg.clip_vloss.then_some(c))?;
                let ent = entropy(self.net.log_std.as_tensor())?;
                let loss =
                    ((&pg_loss - (&ent * self.cfg.ent_coef)?)? + (&v_loss * self.cfg.vf_coef)?)?;
                let grads = loss.backward()?;
                self.adam.step(&grads, self.cfg.max_grad_norm)?;
                s.pg_loss += pg_loss.to_scalar::<f32>()? as f64;
                s.v_loss += v_loss.to_scalar::<f32>()? as f64;
                s.entropy += ent.to_scalar::<f32>()? as f64;
                s.approx_kl += kl;
                s.clipfrac += clipfrac;
                count += 1;
                if let Some(target) = self.cfg.target_kl
                    && kl > target
                {
                    break 'epochs;
                }
            }
        }
        let k = count.max(1) as f64;
        Ok(UpdateStats {
            pg_loss: s.pg_loss / k,
            v_loss: s.v_loss / k,
            entropy: s.entropy / k,
            approx_kl: s.approx_kl / k,
            clipfrac: s.clipfrac / k,
        })
    }
}

/// One rollout step's actions (sampled), their log-densities and the critic's values.
struct Sampled {
    actions: Vec<f32>,
    logp: Vec<f32>,
    values: Vec<f32>,
}

struct Batch<'a> {
    obs: &'a [f32],
    act: &'a [f32],
    logp: &'a [f32],
    val: &'a [f32],
    adv: &'a [f32],
    ret: &'a [f32],
}

#[derive(Default)]
struct UpdateStats {
    pg_loss: f64,
    v_loss: f64,
    entropy: f64,
    approx_kl: f64,
    clipfrac: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(v: &[f32]) -> Tensor {
        Tensor::from_slice(v, v.len(), &Device::Cpu).unwrap()
    }

    #[test]
    fn clipped_objective() {
        // ε = 0.2. Positive advantage: the gain stops at ρ = 1.2; negative: the loss is kept when ρ is far off.
        let ratio = t(&[1.5, 0.5, 1.1, 0.5]);
        let adv = t(&[2.0, 2.0, -1.0, -1.0]);
        let l = policy_loss(&ratio, &adv, 0.2)
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        // Per sample: −min(3.0, 2.4) = −2.4; −min(1.0, 1.6) = −1.0; −min(−1.1, −1.1) = 1.1; −min(−0.5, −0.8) = 0.8.
        let expect = (-2.4 - 1.0 + 1.1 + 0.8) / 4.0;
        assert!((l - expect).abs() < 1e-6, "{l} vs {expect}");
    }

    #[test]
    fn value_loss_clipping() {
        let (v, old, ret) = (t(&[2.0, 0.0]), t(&[1.0, 0.5]), t(&[0.0, 0.0]));
        let plain = value_loss(&v, &old, &ret, None)
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        assert!((plain - 0.5 * (4.0 + 0.0) / 2.0).abs() < 1e-6);
        // Clipped: sample 0: V_clip = 1.2 -> max(4, 1.44) = 4; sample 1: V_clip = 0.3 -> max(0, 0.09) = 0.09.
        let clipped = value_loss(&v, &old, &ret, Some(0.2))
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        assert!(
            (clipped - 0.5 * (4.0 + 0.09) / 2.0).abs() < 1e-6,
            "{clipped}"
        );
    }

    #[test]
    fn explained_variance_of_a_perfect_and_a_constant_guess() {
        let y = [1.0, 2.0, 3.0];
        assert!((explained_variance(&y, &y) - 1.0).abs() < 1e-12);
        assert!(explained_variance(&[2.0; 3], &y).abs() < 1e-12);
    }
}
