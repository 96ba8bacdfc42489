//! The swarm's confrontation phase as an environment (§7): one agent, a sub-swarm, from its fission until it
//! disengages. `reset(seed)` builds the scenario's world for that seed and flies it with the heuristic until a
//! fission; the agent is one of the sub-swarms confronting at that moment (picked by the seed when there are
//! several; the others keep the heuristic while it learns). Each step: the agent's action, in `[-1, 1]³`, times
//! `v_max`, is added to its heuristic `u_nav` (`swarm::policy_hook::set_action`), the world steps, and the reward is
//! the scenario's §7 reward. When the sub-swarm disengages (the disengage rule, or `t_confront_max`), the step
//! flies the world on with the heuristic until the sub-swarm has fused, and that step's reward is the sum over
//! those steps: the risk the threats pose to the parent after the sub-swarm let them go counts against the
//! policy, so ending the confrontation early is no escape from the per-step costs. The episode terminates at
//! fusion, and is truncated when the scenario's duration runs out first. A seed whose run never splits moves on
//! to the next seed.
//!
//! Resets are the expensive part of an episode (the approach is ~34 swarm steps, the confrontation ~40), so the
//! environment can start episodes from a pool of stored fission states ([`EnvConfig::start_pool`]): the world of
//! start `k` is flown once, snapshotted at the agent's fission ([`swarm::World::snapshot`]), and every later episode
//! drawn to start `k` begins from a copy, bit for bit the state a re-flown reset reaches. The pool is shared by every
//! copy of the environment made with the same [`Starts`] (a start is a pure function of its seed, so sharing it
//! changes nothing but the time).

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use site::{GroundPlane, Obstacles};
use swarm::fission::Phase;
use swarm::{Scenario, World};

use crate::env::{Env, EnvConfig, Step, episode_seed};

/// One stored episode start: the scenario and world at the agent's fission.
struct Start {
    scenario: Box<dyn Scenario>,
    world: World,
    agent: usize,
}

/// The shared pool of episode starts (see the module docs) and what filling it cost.
#[derive(Default)]
pub struct Starts {
    stored: Mutex<HashMap<u64, Arc<Start>>>,
    /// Swarm steps flown by the heuristic to reach fissions, over all environments sharing the pool.
    pub warmup_steps: AtomicU64,
    /// Resets served from the pool.
    pub hits: AtomicU64,
}

impl Starts {
    pub fn new() -> Arc<Self> {
        Arc::new(Self::default())
    }
}

pub struct Confrontation {
    scenario: Box<dyn Scenario>,
    obstacles: Arc<dyn Obstacles>,
    world: Option<World>,
    /// The agent's sub-swarm id.
    pub agent: usize,
    /// Swarm steps flown by the heuristic before the agent's fission, over this environment's resets (the cost
    /// of its resets; with a pool, only the starts it flew itself).
    pub warmup_steps: u64,
    env: EnvConfig,
    starts: Arc<Starts>,
}

impl Confrontation {
    /// Refuse a scenario without fission or disturbances (it has no confrontation phase to learn or step), then
    /// environment settings `env` it cannot run with ([`EnvConfig::validate_for`] its swarm step).
    pub fn check(scenario: &dyn Scenario, env: &EnvConfig) -> Result<(), crate::PolicyError> {
        let c = scenario.config();
        if !c.fission.enabled || c.disturbance.count == 0 {
            return Err(crate::PolicyError::NoConfrontation {
                scenario: scenario.name().to_string(),
                fission_enabled: c.fission.enabled,
                disturbances: c.disturbance.count,
            });
        }
        env.validate_for(c.time.dt_swarm)
    }

    /// Over the open world (the ground plane), where policies are trained.
    pub fn new(scenario: Box<dyn Scenario>) -> Self {
        Self::with_obstacles(scenario, Arc::new(GroundPlane::default()))
    }

    /// Every reset re-flies its approach ([`EnvConfig::exact`]); see [`Confrontation::configured`].
    pub fn with_obstacles(scenario: Box<dyn Scenario>, obstacles: Arc<dyn Obstacles>) -> Self {
        Self::configured(scenario, obstacles, EnvConfig::exact(), Starts::new())
    }

    /// With `env`'s start pool and autopilot step; environments made with the same `starts` share stored starts.
    pub fn configured(
        scenario: Box<dyn Scenario>,
        obstacles: Arc<dyn Obstacles>,
        env: EnvConfig,
        starts: Arc<Starts>,
    ) -> Self {
        let scenario = match env.dt_autopilot {
            Some(dt) => {
                let mut c = scenario.config().clone();
                c.time.dt_autopilot = dt;
                scenario.with_config(c)
            }
            None => scenario,
        };
        Self {
            scenario,
            obstacles,
            world: None,
            agent: 0,
            warmup_steps: 0,
            env,
            starts,
        }
    }

    /// The seed an episode seeded `seed` starts its world from: its own, or its start's in the pool.
    pub fn start_seed(&self, seed: u64) -> u64 {
        match self.env.start_pool {
            0 => seed,
            n => episode_seed(0x5747_A275, (seed % n) as usize, 0),
        }
    }

    /// Fly `seed`'s world with the heuristic to the first fission (trying the next seeds when a run never
    /// splits): the start an episode seeded `seed` begins from.
    fn fly_to_fission(&mut self, seed: u64) -> Start {
        let max = self.max_steps();
        for attempt in 0..64u64 {
            let s = seed.wrapping_add(attempt.wrapping_mul(0x5851_F42D_4C95_7F2D));
            let (scenario, mut w) = self.scenario.reset(self.obstacles.clone(), s);
            while w.steps < max {
                w.step();
                scenario.after_step(&w);
                self.warmup_steps += 1;
                self.starts.warmup_steps.fetch_add(1, Ordering::Relaxed);
                let confronting: Vec<usize> = w
                    .active_subswarms()
                    .filter(|s| s.phase == Phase::Confront)
                    .map(|s| s.id)
                    .collect();
                if !confronting.is_empty() {
                    let agent = confronting[(s % confronting.len() as u64) as usize];
                    return Start {
                        scenario,
                        world: w,
                        agent,
                    };
                }
            }
        }
        panic!(
            "scenario {} never split in 64 seeds from {seed}: it has no confrontation to learn",
            self.scenario.name()
        );
    }

    pub fn world(&self) -> Option<&World> {
        self.world.as_ref()
    }

    /// What the episode came to so far, for `info` at its end: the agent's fission and fusion times, its
    /// centroid's path since fission, the closest any disturbance came to the parent, collisions.
    pub fn episode_metrics(&self) -> Vec<(&'static str, f64)> {
        let Some(w) = self.world.as_ref() else {
            return Vec::new();
        };
        let s = w.subswarms.iter().find(|s| s.id == self.agent);
        let nan = f64::NAN;
        vec![
            ("t", w.t),
            ("fission_time_s", s.map_or(nan, |s| s.t_fission)),
            (
                "disengage_time_s",
                s.and_then(|s| s.t_disengage).unwrap_or(nan),
            ),
            ("fusion_time_s", s.and_then(|s| s.t_fusion).unwrap_or(nan)),
            ("path_since_fission", s.map_or(nan, |s| s.centroid_path)),
            ("min_parent_distance", w.min_parent_distance()),
            ("collisions", w.uav_collisions as f64),
            ("site_collisions", w.site_collisions as f64),
        ]
    }

    fn max_steps(&self) -> u64 {
        let t = &self.scenario.config().time;
        (t.duration / t.dt_swarm).round() as u64
    }

    fn observe(&self) -> Vec<f32> {
        let w = self.world.as_ref().expect("reset before observing");
        self.scenario
            .observation(w, self.agent)
            .into_iter()
            .map(|x| x as f32)
            .collect()
    }
}

impl Env for Confrontation {
    fn name(&self) -> String {
        self.scenario.name().to_string()
    }
    fn obs_dim(&self) -> usize {
        swarm::OBS_DIM
    }
    fn act_dim(&self) -> usize {
        3
    }
    fn action_high(&self) -> f32 {
        1.0
    }

    fn reset(&mut self, seed: u64) -> Vec<f32> {
        let s = self.start_seed(seed);
        let start = if self.env.start_pool == 0 {
            self.fly_to_fission(s)
        } else {
            let stored = self
                .starts
                .stored
                .lock()
                .expect("not poisoned")
                .get(&s)
                .cloned();
            let start = match stored {
                Some(st) => {
                    self.starts.hits.fetch_add(1, Ordering::Relaxed);
                    st
                }
                None => {
                    // Flown outside the lock (another environment may fly the same start meanwhile: both
                    // get the same state, one is kept).
                    let st = Arc::new(self.fly_to_fission(s));
                    self.starts
                        .stored
                        .lock()
                        .expect("not poisoned")
                        .entry(s)
                        .or_insert(st)
                        .clone()
                }
            };
            Start {
                scenario: start.scenario.snapshot(),
                world: start
                    .world
                    .snapshot()
                    .expect("training worlds have no camera"),
                agent: start.agent,
            }
        };
        self.agent = start.agent;
        self.scenario = start.scenario;
        self.world = Some(start.world);
        self.observe()
    }

    fn step(&mut self, action: &[f32]) -> Step {
        let max = self.max_steps();
        let w = self.world.as_mut().expect("reset before stepping");
        let a = [action[0] as f64, action[1] as f64, action[2] as f64];
        w.policy_actions.clear();
        swarm::policy_hook::set_action(w, self.agent, a);
        w.step();
        self.scenario.after_step(w);
        let mut r = self.scenario.reward(w, self.agent);
        let phase = |w: &World| {
            w.subswarms
                .iter()
                .find(|s| s.id == self.agent)
                .map_or(Phase::Done, |s| s.phase)
        };
        // Disengaged: the heuristic flies the sub-swarm home; its steps' rewards are this step's (unless the agent
        // flies the return itself, a step at a time).
        while !self.env.act_while_fusing && phase(w) == Phase::Fuse && w.steps < max {
            w.step();
            self.scenario.after_step(w);
            r += self.scenario.reward(w, self.agent);
        }
        let terminated = phase(w) == Phase::Done;
        let truncated = !terminated && w.steps >= max;
        if terminated && self.env.risk_after_fusion_s > 0.0 {
            r += after_fusion_risk(
                self.scenario.as_ref(),
                w,
                self.agent,
                self.env.risk_after_fusion_s,
            );
        }
        Step {
            obs: self.observe(),
            reward: r.total,
            terms: r.named().to_vec(),
            terminated,
            truncated,
        }
    }
}

/// Fly `w` on for `seconds` (at most to the end of the run) with the heuristic, and return the risk that the
/// threats of sub-swarm `agent` (fused, so its own reward is zero now) pose to the parent over those steps, as
/// reward terms: `risk` summed and `total = −w_risk · risk`.
fn after_fusion_risk(
    scenario: &dyn Scenario,
    w: &mut World,
    agent: usize,
    seconds: f64,
) -> swarm::RewardTerms {
    let threats: Vec<usize> = w
        .subswarms
        .iter()
        .find(|s| s.id == agent)
        .map(|s| s.disturbances.clone())
        .unwrap_or_default();
    let (dt, end) = (w.cfg.time.dt_swarm, w.cfg.time.duration);
    let steps = (seconds / dt).round() as u64;
    let max = (end / dt).round() as u64;
    let mut risk = 0.0;
    for _ in 0..steps {
        if w.steps >= max {
            break;
        }
        w.policy_actions.clear();
        w.step();
        scenario.after_step(w);
        risk += swarm::scenario::threats_risk(w, &threats, w.group_stats()[0].centroid);
    }
    swarm::RewardTerms {
        risk,
        total: -w.cfg.reward.w_risk * risk,
        ..Default::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_episode_runs_from_fission_to_disengage() {
        let mut env = Confrontation::new(swarm::builtin("fission_fusion", None).unwrap());
        let o = env.reset(7);
        assert_eq!(o.len(), swarm::OBS_DIM);
        assert!(env.warmup_steps > 5, "fission comes after the approach");
        let mut steps = 0;
        loop {
            let s = env.step(&[0.0, 0.0, 0.0]);
            assert!(s.reward.is_finite());
            assert_eq!(s.terms.len(), 5);
            steps += 1;
            if s.terminated || s.truncated {
                break;
            }
        }
        assert!(steps > 3 && steps <= 61, "{steps}");
        // Same seed, same episode.
        let mut again = Confrontation::new(swarm::builtin("fission_fusion", None).unwrap());
        assert_eq!(again.reset(7), o);
    }

    /// Steps `env` from `reset(seed)` with a fixed action sequence to the episode's end: the first observation,
    /// then every step's observation and reward.
    fn episode(env: &mut Confrontation, seed: u64) -> (Vec<f32>, Vec<(Vec<f32>, f64)>) {
        let first = env.reset(seed);
        let mut steps = Vec::new();
        for k in 0..200 {
            let a = [((k % 5) as f32 - 2.0) / 2.0, 0.3, -0.2];
            let s = env.step(&a);
            let end = s.terminated || s.truncated;
            steps.push((s.obs, s.reward));
            if end {
                break;
            }
        }
        (first, steps)
    }

    #[test]
    fn a_reset_from_the_pool_equals_the_re_flown_reset() {
        let sc = || swarm::builtin("fission_fusion", None).unwrap();
        let ground: Arc<dyn Obstacles> = Arc::new(GroundPlane::default());
        let pooled = EnvConfig {
            start_pool: 4,
            dt_autopilot: None,
            ..EnvConfig::default()
        };
        let starts = Starts::new();
        let mut a = Confrontation::configured(sc(), ground.clone(), pooled.clone(), starts.clone());
        let mut b = Confrontation::configured(sc(), ground.clone(), pooled, starts.clone());
        for seed in [3u64, 7, 11] {
            // The re-flown reference: no pool, the start's own seed.
            let mut exact = Confrontation::new(sc());
            let reference = episode(&mut exact, a.start_seed(seed));
            let flown = episode(&mut a, seed);
            assert_eq!(
                flown, reference,
                "first reset of seed {seed} (flies and stores)"
            );
            let before = starts.warmup_steps.load(Ordering::Relaxed);
            // Another environment sharing the pool: served from it, nothing flown, the same episode.
            let served = episode(&mut b, seed);
            assert_eq!(starts.warmup_steps.load(Ordering::Relaxed), before);
            assert_eq!(served, reference, "pooled reset of seed {seed}");
        }
        assert!(starts.hits.load(Ordering::Relaxed) >= 3);
        // Seeds that share a start share the first observation; the pool holds at most 4 starts.
        assert_eq!(a.start_seed(1), a.start_seed(5));
        assert_eq!(a.reset(1), b.reset(5));
        assert!(starts.stored.lock().unwrap().len() <= 4);
    }

    /// fission_fusion's confrontation over the ground plane with `env`'s settings and a pool of its own.
    fn fission_fusion(env: EnvConfig) -> Confrontation {
        Confrontation::configured(
            swarm::builtin("fission_fusion", None).unwrap(),
            Arc::new(GroundPlane::default()),
            env,
            Starts::new(),
        )
    }

    #[test]
    fn a_coarser_autopilot_step_changes_only_the_training_world() {
        let mut c = fission_fusion(EnvConfig {
            start_pool: 0,
            dt_autopilot: Some(0.1),
            ..EnvConfig::default()
        });
        c.reset(2);
        assert_eq!(c.world().unwrap().cfg.time.dt_autopilot, 0.1);
        assert!(
            EnvConfig {
                start_pool: 0,
                dt_autopilot: Some(-1.0),
                ..EnvConfig::default()
            }
            .validate()
            .is_err()
        );
    }

    #[test]
    fn acting_while_fusing_steps_the_return_one_swarm_step_at_a_time() {
        let mut c = fission_fusion(EnvConfig {
            start_pool: 0,
            act_while_fusing: true,
            ..EnvConfig::default()
        });
        c.reset(7);
        let t0 = c.world().unwrap().steps;
        let (mut steps, mut fusing) = (0u64, 0u64);
        loop {
            let s = c.step(&[0.0, 0.0, 0.0]);
            steps += 1;
            assert_eq!(
                c.world().unwrap().steps,
                t0 + steps,
                "one swarm step per env step"
            );
            if s.obs[swarm::OBS_DIM - 1] == 1.0 {
                fusing += 1;
            }
            if s.terminated || s.truncated {
                assert!(s.terminated, "it fuses within the run");
                break;
            }
        }
        assert!(
            fusing > 3,
            "the return is the agent's: {fusing} of {steps} steps"
        );
        // With zero actions it is the heuristic's run: the same fusion time as the heuristic flying the return.
        let mut h = Confrontation::new(swarm::builtin("fission_fusion", None).unwrap());
        h.reset(7);
        while !h.step(&[0.0; 3]).terminated {}
        let t = |c: &Confrontation| {
            let w = c.world().unwrap();
            w.subswarms
                .iter()
                .find(|s| s.id == c.agent)
                .unwrap()
                .t_fusion
        };
        assert_eq!(t(&c), t(&h));
    }
}
