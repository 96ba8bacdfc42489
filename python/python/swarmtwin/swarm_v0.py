"""The whole swarm as a PettingZoo ``ParallelEnv``: every UAV an agent.

``from swarmtwin import swarm_v0; env = swarm_v0.parallel_env(scenario="fission_fusion")``

- Agents ``uav_0`` .. ``uav_{N-1}`` (``N`` = the scenario's ``world.n_uavs``); a UAV keeps its name through fission
  and fusion (``infos[agent]["group"]``: 0 in the parent swarm, g in sub-swarm g).
- Action: 3 float32 in [-1, 1], times ``v_max``, added to the velocity the fission–fusion controller asks of that
  UAV. An agent missing from the actions dict (or given zeros) flies the controller alone, so a caller can drive
  one UAV, one sub-swarm or all of them.
- Observation (``UAV_OBS_DIM`` = 49 float32; lengths over ``R_c``, speeds over ``v_max``): its velocity, its
  position relative to its group's centroid, its group's centroid relative to the parent's, whether it is in a
  sub-swarm, its height above the site's ground, the fraction of the swarm it heard over the channel at the last
  step, the 4 nearest neighbours it heard (relative position and velocity), the 2 nearest threats of the swarm's
  picture (relative position and velocity), its downlink linear SINR.
- Reward: in a sub-swarm, the sub-swarm's §7 reward (shared by its members); in the parent,
  ``w_sinr·sinr − w_energy·energy − w_risk·Σ risk`` of its own link and control and the parent's risk.
- No agent terminates; all are truncated when the scenario's duration runs out, and ``agents`` is then empty.
"""

from __future__ import annotations

import functools
import os
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from . import _native
from ._jobs import config_json
from .envs import as_actions, check_render_mode, seed_base


def parallel_env(**kwargs: Any) -> "SwarmParallelEnv":
    """The swarm environment (PettingZoo's versioned-module convention); ``kwargs`` go to
    :class:`SwarmParallelEnv`."""
    return SwarmParallelEnv(**kwargs)


class SwarmParallelEnv(ParallelEnv):
    """Every UAV of ``scenario`` as an agent (module docs).

    Args:
        scenario: a built-in scenario or a scenario ``.toml``.
        site: a site folder (its collision mesh and heightfield).
        config: config overrides.
        render_mode: ``"rgb_array"``: the swarm from above.
    """

    metadata = {"name": "swarm_v0", "render_modes": ["rgb_array"], "is_parallelizable": True, "render_fps": 1}

    def __init__(
        self,
        scenario: str = "fission_fusion",
        site: str | os.PathLike | None = None,
        config: dict | None = None,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (256, 256),
    ) -> None:
        check_render_mode(render_mode, self.metadata)
        self._swarm = _native.Swarm(
            os.fspath(scenario), config_json(config), None if site is None else os.fspath(site)
        )
        self.render_mode = render_mode
        self.render_size = render_size
        n = self._swarm.n_agents
        self.possible_agents = [f"uav_{i}" for i in range(n)]
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self.agents: list[str] = []
        self._np_random: np.random.Generator | None = None

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent: str) -> spaces.Box:
        return spaces.Box(-np.inf, np.inf, shape=(_native.UAV_OBS_DIM,), dtype=np.float32)

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent: str) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)

    def _infos(self, groups: list[int], t: float) -> dict[str, dict]:
        return {a: {"group": g, "t": t} for a, g in zip(self.possible_agents, groups)}

    def reset(self, seed: int | None = None, options: dict | None = None):
        # A seed is the episode's Rust seed; without one the next is drawn from the generator it seeded.
        if seed is not None:
            rust_seed = seed_base(seed, None)
            self._np_random = np.random.default_rng(rust_seed)
        else:
            if self._np_random is None:
                self._np_random = np.random.default_rng()
            rust_seed = seed_base(None, self._np_random)
        obs = self._swarm.reset(rust_seed)
        self.agents = list(self.possible_agents)
        return dict(zip(self.agents, obs)), self._infos(*self._swarm.groups_and_time())

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise RuntimeError("step() with no live agents: call reset() first (the episode ended or never began)")
        index = self._index
        try:
            ids = [index[a] for a in actions]
        except KeyError as e:
            raise ValueError(
                f"unknown agent {e.args[0]!r}: agents are uav_0 .. uav_{len(self.possible_agents) - 1}"
            ) from None
        if ids:
            try:
                acts = np.asarray(list(actions.values()))
            except ValueError:
                acts = None
            if acts is None or acts.shape != (len(ids), 3):
                for agent, action in actions.items():
                    as_actions(action, (3,), f"action of {agent}")  # names the agent whose action is wrong
            acts = as_actions(acts, (len(ids), 3), "actions")
        else:
            acts = np.zeros((0, 3), dtype=np.float32)
        obs, rewards, groups, t, truncated = self._swarm.step(ids, acts)
        live = self.agents  # every UAV lives until the end: agent i is row i
        r = rewards.tolist()
        observations = dict(zip(live, obs))
        rew = dict(zip(live, r))
        terminations = dict.fromkeys(live, False)
        truncations = dict.fromkeys(live, bool(truncated))
        infos = self._infos(groups, t)
        if truncated:
            self.agents = []
        return observations, rew, terminations, truncations, infos

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        w, h = self.render_size
        return self._swarm.top_view(w, h)

    def state(self) -> np.ndarray:
        """Every UAV's observation, stacked (``N x UAV_OBS_DIM``): the centralised critic's input."""
        return self._swarm.observations()

    def close(self) -> None:
        pass
