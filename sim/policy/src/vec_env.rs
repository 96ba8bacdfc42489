//! Many confrontation environments stepped as one batch, in parallel (rayon), with Gymnasium 1.x's default
//! autoreset (`AutoresetMode.NEXT_STEP`): the step after an episode ended resets that environment (its action is
//! ignored, its reward 0, neither terminated nor truncated). Environment `e`'s `k`-th episode after
//! `reset(seed)` is seeded [`episode_seed`]`(seed, e, k)`, the seeds `train-policy`'s environments draw, so the
//! arrays depend on the seed alone, never on the thread count. The Python package's vector env is this.

use rayon::prelude::*;

use crate::confront::Confrontation;
use crate::env::{Env, Step, episode_seed};

/// The per-environment outputs of one batch step, row by row (`n` rows).
pub struct Batch<'a> {
    /// `n x obs_dim`.
    pub obs: &'a mut [f32],
    pub reward: &'a mut [f64],
    pub terminated: &'a mut [bool],
    pub truncated: &'a mut [bool],
    /// `n x 5`: the reward's terms before their weights ([`swarm::RewardTerms::named`] order); 0 on a reset.
    pub terms: &'a mut [f64],
}

pub struct VecConfrontation {
    envs: Vec<Confrontation>,
    seed: u64,
    episodes: Vec<u64>,
    needs_reset: Vec<bool>,
    started: bool,
}

/// Reward terms per step.
pub const TERMS: usize = 5;

enum Outcome {
    Reset(Vec<f32>),
    Stepped(Step),
}

impl VecConfrontation {
    pub fn new(envs: Vec<Confrontation>) -> Self {
        let n = envs.len();
        Self {
            envs,
            seed: 0,
            episodes: vec![0; n],
            needs_reset: vec![false; n],
            started: false,
        }
    }

    pub fn len(&self) -> usize {
        self.envs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    pub fn envs(&self) -> &[Confrontation] {
        &self.envs
    }

    pub fn started(&self) -> bool {
        self.started
    }

    /// Start episode 0 of every environment from `seed`; `obs` gets `n x obs_dim` values.
    pub fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        self.seed = seed;
        self.started = true;
        let od = swarm::OBS_DIM;
        let fresh: Vec<Vec<f32>> = self
            .envs
            .par_iter_mut()
            .enumerate()
            .map(|(e, env)| env.reset(episode_seed(seed, e, 0)))
            .collect();
        for (e, o) in fresh.into_iter().enumerate() {
            obs[e * od..(e + 1) * od].copy_from_slice(&o);
            self.episodes[e] = 0;
            self.needs_reset[e] = false;
        }
    }

    /// Step every environment with its row of `actions` (`n x 3`), or reset those whose episode ended at the
    /// last step. Panics before [`VecConfrontation::reset`].
    pub fn step(&mut self, actions: &[f32], out: Batch<'_>) {
        assert!(self.started, "reset before stepping");
        let (od, seed) = (swarm::OBS_DIM, self.seed);
        let episodes = &self.episodes;
        let needs_reset = &self.needs_reset;
        let outcomes: Vec<Outcome> = self
            .envs
            .par_iter_mut()
            .zip(actions.par_chunks(3))
            .enumerate()
            .map(|(e, (env, a))| {
                if needs_reset[e] {
                    Outcome::Reset(env.reset(episode_seed(seed, e, episodes[e])))
                } else {
                    Outcome::Stepped(env.step(a))
                }
            })
            .collect();
        for (e, o) in outcomes.into_iter().enumerate() {
            let terms = &mut out.terms[e * TERMS..(e + 1) * TERMS];
            match o {
                Outcome::Reset(obs) => {
                    out.obs[e * od..(e + 1) * od].copy_from_slice(&obs);
                    out.reward[e] = 0.0;
                    out.terminated[e] = false;
                    out.truncated[e] = false;
                    terms.fill(0.0);
                    self.needs_reset[e] = false;
                }
                Outcome::Stepped(s) => {
                    out.obs[e * od..(e + 1) * od].copy_from_slice(&s.obs);
                    out.reward[e] = s.reward;
                    out.terminated[e] = s.terminated;
                    out.truncated[e] = s.truncated;
                    for (t, (_, v)) in terms.iter_mut().zip(&s.terms) {
                        *t = *v;
                    }
                    if s.terminated || s.truncated {
                        self.needs_reset[e] = true;
                        self.episodes[e] += 1;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn make(n: usize) -> VecConfrontation {
        VecConfrontation::new(
            (0..n)
                .map(|_| Confrontation::new(swarm::builtin("fission_fusion", None).unwrap()))
                .collect(),
        )
    }

    fn roll(v: &mut VecConfrontation, steps: usize) -> (Vec<f32>, Vec<f64>, Vec<bool>) {
        let n = v.len();
        let mut obs = vec![0.0; n * swarm::OBS_DIM];
        v.reset(11, &mut obs);
        let (mut all_obs, mut all_rew, mut all_done) = (obs.clone(), Vec::new(), Vec::new());
        let (mut r, mut te, mut tr, mut terms) = (
            vec![0.0; n],
            vec![false; n],
            vec![false; n],
            vec![0.0; n * TERMS],
        );
        for k in 0..steps {
            let a: Vec<f32> = (0..n * 3)
                .map(|i| ((i + k) % 7) as f32 / 3.5 - 1.0)
                .collect();
            v.step(
                &a,
                Batch {
                    obs: &mut obs,
                    reward: &mut r,
                    terminated: &mut te,
                    truncated: &mut tr,
                    terms: &mut terms,
                },
            );
            all_obs.extend_from_slice(&obs);
            all_rew.extend_from_slice(&r);
            all_done.extend(te.iter().zip(&tr).map(|(a, b)| *a || *b));
        }
        (all_obs, all_rew, all_done)
    }

    #[test]
    fn episodes_autoreset_on_the_next_step_and_match_single_environments() {
        let mut v = make(2);
        let (obs, rew, done) = roll(&mut v, 80);
        assert!(done.iter().any(|&d| d), "an episode ends within 80 steps");
        let od = swarm::OBS_DIM;
        // The step after an end is a reset: reward 0, the next episode's first observation.
        let k = done.iter().position(|&d| d).unwrap();
        let (step, e) = (k / 2, k % 2);
        assert_eq!(rew[(step + 1) * 2 + e], 0.0);
        let mut single = Confrontation::new(swarm::builtin("fission_fusion", None).unwrap());
        let fresh = single.reset(episode_seed(11, e, 1));
        let row = (step + 2) * 2 + e;
        assert_eq!(&obs[row * od..(row + 1) * od], &fresh[..]);
        // The first episode of env 1 equals a single environment with the same seed and actions.
        let mut single = Confrontation::new(swarm::builtin("fission_fusion", None).unwrap());
        assert_eq!(&obs[od..2 * od], &single.reset(episode_seed(11, 1, 0))[..]);
    }

    #[test]
    fn same_seed_same_arrays_whatever_the_thread_count() {
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let a = one.install(|| roll(&mut make(3), 30));
        let b = roll(&mut make(3), 30);
        assert_eq!(a, b);
    }
}
