//! Where a learned confrontation policy (§7, the PPO policy) enters the world: before each step it reads the world
//! and sets `World::policy_actions`, which the step adds to each confronting sub-swarm's `u_nav` on top of the
//! heuristic guidance. Used by `run_scenario` (`simulate --policy`) and by the training environment.

use crate::controller::V3;
use crate::fission::Phase;
use crate::scenario::Scenario;
use crate::world::World;

/// A policy over the confrontation phase (§7): per confronting sub-swarm, an action in `[-1, 1]³` that the world
/// scales by `v_max` and adds to the sub-swarm's `u_nav`. No policy is action 0: the heuristic alone.
pub trait ConfrontPolicy: Send + Sync {
    fn name(&self) -> &str;
    /// The action of sub-swarm `agent` for its observation (`Scenario::observation`).
    fn act(&self, observation: &[f64]) -> V3;
    /// Whether it also acts while its sub-swarm flies home after disengaging (the fuse phase), not only while it
    /// confronts (a policy trained with the confrontation environment's `act_while_fusing`).
    fn acts_while_fusing(&self) -> bool {
        false
    }
}

/// Set `world.policy_actions` from `policy` for every sub-swarm in its confront phase (and its fuse phase when the
/// policy [acts while fusing](ConfrontPolicy::acts_while_fusing)), in scene units: the action times `v_max`. The
/// one place where a policy's action enters the world (training and `simulate --policy`).
pub fn apply_policy(policy: &dyn ConfrontPolicy, scenario: &dyn Scenario, world: &mut World) {
    let agents: Vec<usize> = world
        .active_subswarms()
        .filter(|s| acts_in(policy.acts_while_fusing(), s.phase))
        .map(|s| s.id)
        .collect();
    world.policy_actions.clear();
    for g in agents {
        let a = policy.act(&scenario.observation(world, g));
        set_action(world, g, a);
    }
}

/// Whether a policy acts on a sub-swarm in `phase`: while it confronts, and while it flies home if `fusing`.
pub fn acts_in(fusing: bool, phase: Phase) -> bool {
    phase == Phase::Confront || (fusing && phase == Phase::Fuse)
}

/// Queue action `a` (in `[-1, 1]³`, clipped) for sub-swarm `agent` in the next step.
pub fn set_action(world: &mut World, agent: usize, a: V3) {
    let v_max = world.cfg.autopilot.v_max;
    let a = a.map(|x| x.clamp(-1.0, 1.0) * v_max);
    world.policy_actions.push((agent, a));
}

/// Queue action `a` (in `[-1, 1]³`, clipped) for UAV `uav` in the next step: `a · v_max` is added to the velocity
/// its controller asks for. The one place where a per-UAV action enters the world (the multi-agent environment).
pub fn set_uav_action(world: &mut World, uav: usize, a: V3) {
    let v_max = world.cfg.autopilot.v_max;
    let a = a.map(|x| x.clamp(-1.0, 1.0) * v_max);
    world.uav_actions.push((uav, a));
}
