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

use std::sync::Arc;

use site::{GroundPlane, Obstacles};
use swarm::fission::Phase;
use swarm::{Scenario, World};

use crate::env::{Env, Step};

pub struct Confrontation {
    scenario: Box<dyn Scenario>,
    obstacles: Arc<dyn Obstacles>,
    world: Option<World>,
    /// The agent's sub-swarm id.
    pub agent: usize,
    /// Swarm steps flown by the heuristic before the agent's fission, over all resets (the cost of a reset).
    pub warmup_steps: u64,
}

impl Confrontation {
    /// Refuse a scenario without fission or disturbances: it has no confrontation phase to learn or step.
    pub fn check_scenario(scenario: &dyn Scenario) -> Result<(), crate::PolicyError> {
        let c = scenario.config();
        if !c.fission.enabled || c.disturbance.count == 0 {
            return Err(crate::PolicyError::NoConfrontation {
                scenario: scenario.name().to_string(),
                fission_enabled: c.fission.enabled,
                disturbances: c.disturbance.count,
            });
        }
        Ok(())
    }

    /// Over the open world (the ground plane), where policies are trained.
    pub fn new(scenario: Box<dyn Scenario>) -> Self {
        Self::with_obstacles(scenario, Arc::new(GroundPlane::default()))
    }

    pub fn with_obstacles(scenario: Box<dyn Scenario>, obstacles: Arc<dyn Obstacles>) -> Self {
        Self {
            scenario,
            obstacles,
            world: None,
            agent: 0,
            warmup_steps: 0,
        }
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
        let max = self.max_steps();
        for attempt in 0..64u64 {
            let s = seed.wrapping_add(attempt.wrapping_mul(0x5851_F42D_4C95_7F2D));
            let (scenario, mut w) = self.scenario.reset(self.obstacles.clone(), s);
            while w.steps < max {
                w.step();
                scenario.after_step(&w);
                self.warmup_steps += 1;
                let confronting: Vec<usize> = w
                    .active_subswarms()
                    .filter(|s| s.phase == Phase::Confront)
                    .map(|s| s.id)
                    .collect();
                if !confronting.is_empty() {
                    self.agent = confronting[(s % confronting.len() as u64) as usize];
                    self.scenario = scenario;
                    self.world = Some(w);
                    return self.observe();
                }
            }
        }
        panic!(
            "scenario {} never split in 64 seeds from {seed}: it has no confrontation to learn",
            self.scenario.name()
        );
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
        // Disengaged: the heuristic flies the sub-swarm home; its steps' rewards are this step's.
        while phase(w) == Phase::Fuse && w.steps < max {
            w.step();
            self.scenario.after_step(w);
            r += self.scenario.reward(w, self.agent);
        }
        let terminated = phase(w) == Phase::Done;
        let truncated = !terminated && w.steps >= max;
        Step {
            obs: self.observe(),
            reward: r.total,
            terms: r.named().to_vec(),
            terminated,
            truncated,
        }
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
}
