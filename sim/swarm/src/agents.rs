//! The whole swarm as agents: the multi-agent environment behind the Python package's `swarmtwin.swarm_v0`
//! (PettingZoo `ParallelEnv`). Every UAV is an agent, named by its id (`uav_<id>`), which it keeps through fission
//! and fusion. Its action is a velocity residual in `[-1, 1]³` times `v_max`, added to what the fission–fusion
//! controller asks of it ([`crate::policy_hook::set_uav_action`]); a UAV without an action flies the controller
//! alone, so a caller can drive one UAV, a sub-swarm or all of them.
//!
//! Observation of UAV `i` ([`UAV_OBS_DIM`] values; lengths over `R_c`, speeds over `v_max`, scene ENU):
//!
//! | values | what |
//! |---|---|
//! | 3 | its velocity |
//! | 3 | its position relative to its group's centroid |
//! | 3 | its group's centroid relative to the parent's (zero in the parent) |
//! | 1 | 1 in a sub-swarm, 0 in the parent |
//! | 1 | its height above the site's ground |
//! | 1 | neighbours heard at the last step over the channel, over `N − 1` |
//! | 4 x 6 | the [`HEARD_SLOTS`] nearest neighbours it heard: relative position, relative velocity (zero-padded) |
//! | 2 x 6 | the [`THREAT_SLOTS`] nearest live threats of the swarm's picture: relative position and velocity |
//! | 1 | its downlink linear SINR at the last step |
//!
//! Reward of UAV `i`: in a sub-swarm, that sub-swarm's §7 reward ([`Scenario::reward`], shared by its members);
//! in the parent, `w_sinr · sinr_i − w_energy · energy_i − w_risk · Σ_o risk(‖p_o − c_parent‖)` over every
//! disturbance (its own link, its own control energy, the risk the parent runs). Nobody terminates (no UAV is
//! removed); every agent is truncated when the scenario's duration runs out.

use std::sync::Arc;

use site::Obstacles;

use crate::controller::{norm, scale, sub};
use crate::scenario::{Scenario, risk};
use crate::world::World;

/// Neighbours in the observation.
pub const HEARD_SLOTS: usize = 4;
/// Threats in the observation.
pub const THREAT_SLOTS: usize = 2;
/// Length of [`uav_observation`].
pub const UAV_OBS_DIM: usize = 12 + 6 * HEARD_SLOTS + 6 * THREAT_SLOTS + 1;

/// The observation of UAV `i` (module docs), written into `out` (`UAV_OBS_DIM` values).
pub fn uav_observation(w: &World, stats: &[crate::world::GroupStats], i: usize, out: &mut [f64]) {
    debug_assert_eq!(out.len(), UAV_OBS_DIM);
    let (rc, vmax) = (w.cfg.swarm.r_c, w.cfg.autopilot.v_max.max(1e-9));
    let u = &w.uavs[i];
    let (p, v, g) = (u.s.position(), u.s.velocity(), u.group);
    let mut o: Vec<f64> = Vec::with_capacity(UAV_OBS_DIM);
    o.extend(scale(v, 1.0 / vmax));
    o.extend(scale(sub(p, stats[g].centroid), 1.0 / rc));
    let rel_group = if g == 0 {
        [0.0; 3]
    } else {
        sub(stats[g].centroid, stats[0].centroid)
    };
    o.extend(scale(rel_group, 1.0 / rc));
    o.push(if g > 0 { 1.0 } else { 0.0 });
    let at = glam::Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32);
    o.push(w.obstacles.height_above_ground(at) as f64 / rc);
    let heard: &[u32] = w.links.get(i).map_or(&[], |l| &l.heard);
    o.push(heard.len() as f64 / (w.uavs.len().max(2) - 1) as f64);
    for s in 0..HEARD_SLOTS {
        let (dp, dv) = heard.get(s).map_or(([0.0; 3], [0.0; 3]), |&j| {
            let n = &w.uavs[j as usize];
            (sub(n.s.position(), p), sub(n.s.velocity(), v))
        });
        o.extend(scale(dp, 1.0 / rc));
        o.extend(scale(dv, 1.0 / vmax));
    }
    let mut threats: Vec<([f64; 3], [f64; 3])> = w
        .threats
        .iter()
        .filter(|t| t.alive)
        .map(|t| (sub(t.position, p), sub(t.velocity, v)))
        .collect();
    threats.sort_by(|a, b| norm(a.0).total_cmp(&norm(b.0)));
    for s in 0..THREAT_SLOTS {
        let (dp, dv) = threats.get(s).copied().unwrap_or_default();
        o.extend(scale(dp, 1.0 / rc));
        o.extend(scale(dv, 1.0 / vmax));
    }
    o.push(u.sinr);
    out.copy_from_slice(&o);
}

/// Every UAV's reward for the last step (module docs), by id.
pub fn uav_rewards(scenario: &dyn Scenario, w: &World) -> Vec<f64> {
    let rc = &w.cfg.reward;
    let parent = w.group_stats()[0].centroid;
    let parent_risk: f64 = w
        .disturbances
        .iter()
        .filter(|d| d.active())
        .map(|d| risk(norm(sub(d.position(), parent)), rc.y_max))
        .sum();
    let mut group_reward: Vec<Option<f64>> = vec![None; w.subswarms.len() + 1];
    w.uavs
        .iter()
        .map(|u| {
            if u.group == 0 {
                rc.w_sinr * u.sinr - rc.w_energy * u.step_energy - rc.w_risk * parent_risk
            } else {
                *group_reward[u.group].get_or_insert_with(|| scenario.reward(w, u.group).total)
            }
        })
        .collect()
}

/// The swarm of one scenario as agents: reset with a seed, step with per-UAV actions.
pub struct SwarmAgents {
    scenario: Box<dyn Scenario>,
    obstacles: Arc<dyn Obstacles>,
    world: Option<World>,
}

impl SwarmAgents {
    pub fn new(scenario: Box<dyn Scenario>, obstacles: Arc<dyn Obstacles>) -> Self {
        Self {
            scenario,
            obstacles,
            world: None,
        }
    }

    /// Agents in every episode (the scenario's `world.n_uavs`).
    pub fn n_agents(&self) -> usize {
        self.scenario.config().world.n_uavs
    }

    pub fn scenario(&self) -> &dyn Scenario {
        self.scenario.as_ref()
    }

    pub fn world(&self) -> Option<&World> {
        self.world.as_ref()
    }

    /// Steps in an episode (the scenario's duration over `dt_swarm`).
    pub fn max_steps(&self) -> u64 {
        let t = &self.scenario.config().time;
        (t.duration / t.dt_swarm).round() as u64
    }

    /// A new episode: the scenario's world for `seed`.
    pub fn reset(&mut self, seed: u64) {
        let (scenario, world) = self.scenario.reset(self.obstacles.clone(), seed);
        self.scenario = scenario;
        self.world = Some(world);
    }

    /// One swarm step with `actions` (UAV id, action in `[-1, 1]³`); UAVs without one fly their controller.
    /// Returns whether the episode's time ran out (every agent truncated). Panics before [`SwarmAgents::reset`].
    pub fn step(&mut self, actions: &[(usize, [f64; 3])]) -> bool {
        let w = self.world.as_mut().expect("reset before stepping");
        w.uav_actions.clear();
        for &(i, a) in actions {
            crate::policy_hook::set_uav_action(w, i, a);
        }
        w.step();
        self.scenario.after_step(w);
        w.steps >= self.max_steps()
    }

    /// Every UAV's observation, `n_agents x UAV_OBS_DIM` values row by row.
    pub fn observe_into(&self, out: &mut [f64]) {
        let w = self.world.as_ref().expect("reset before observing");
        let stats = w.group_stats();
        for (i, row) in out.chunks_exact_mut(UAV_OBS_DIM).enumerate() {
            uav_observation(w, &stats, i, row);
        }
    }

    /// Every UAV's reward for the last step.
    pub fn rewards(&self) -> Vec<f64> {
        let w = self.world.as_ref().expect("reset before rewards");
        uav_rewards(self.scenario.as_ref(), w)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn agents() -> SwarmAgents {
        SwarmAgents::new(
            crate::builtin("fission_fusion", None).unwrap(),
            Arc::new(site::GroundPlane::default()),
        )
    }

    #[test]
    fn observations_have_the_documented_layout_and_an_action_moves_its_uav() {
        let mut a = agents();
        let n = a.n_agents();
        a.reset(3);
        let mut obs = vec![0.0; n * UAV_OBS_DIM];
        a.observe_into(&mut obs);
        assert!(obs.iter().all(|x| x.is_finite()));
        a.step(&[]);
        a.observe_into(&mut obs);
        // After a step every UAV heard someone: the heard fraction and the first neighbour slot are set.
        assert!(obs[11] > 0.0, "{:?}", &obs[..UAV_OBS_DIM]);
        assert!(obs[12..15].iter().any(|x| *x != 0.0));
        // Same seed, one UAV pushed east: only that UAV (and what reacts to it) differs, and it moved east.
        let mut b = agents();
        b.reset(3);
        let mut c = agents();
        c.reset(3);
        b.step(&[]);
        c.step(&[(5, [1.0, 0.0, 0.0])]);
        let (wb, wc) = (b.world().unwrap(), c.world().unwrap());
        assert!(wc.uavs[5].s.x > wb.uavs[5].s.x + 0.05);
        assert_eq!(wc.uavs[0].s.position(), wb.uavs[0].s.position());
    }

    #[test]
    fn rewards_are_finite_and_shared_within_a_subswarm() {
        let mut a = agents();
        a.reset(7);
        let mut split = false;
        for _ in 0..a.max_steps() {
            let done = a.step(&[]);
            let r = a.rewards();
            assert_eq!(r.len(), a.n_agents());
            assert!(r.iter().all(|x| x.is_finite()));
            let w = a.world().unwrap();
            if let Some(s) = w.active_subswarms().next() {
                let m = &s.members;
                assert!(m.iter().all(|&i| r[i] == r[m[0]]));
                split = true;
            }
            if done {
                break;
            }
        }
        assert!(split, "fission_fusion splits");
        assert!(a.world().unwrap().steps >= a.max_steps());
    }
}
