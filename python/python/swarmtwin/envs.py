"""Gymnasium environments: the confrontation phase ``train-policy`` trains on, one at a time or as a vector.

Observation (``OBS_DIM`` = 21 float32, §7 of the swarm model; lengths over ``R_c``, speeds over ``v_max``): the two
nearest disturbances the sub-swarm confronts (position, then velocity relative to the sub-swarm), the parent's
centroid relative to the sub-swarm's, the sub-swarm's velocity, the parent's mean linear SINR, the time since
fission over ``t_confront_max``, and 1 once the sub-swarm flies home (``act_while_fusing``), else 0. Action: 3 float32 in [-1, 1], times ``v_max``, added to the sub-swarm's
navigation on top of the lure heuristic (zero: the heuristic alone). Reward: the §7 reward
``w_sinr·sinr − w_energy·energy − w_comm·comm − w_risk·risk − w_cost·cost``, its terms in ``info["reward_terms"]``.
An episode runs from a fission until the sub-swarm fuses again (``terminated``); it is ``truncated`` when the
scenario's duration runs out first. ``info["metrics"]`` at an episode's end: fission, disengage and fusion times, the
path since fission, the closest any disturbance came to the parent, collisions.

Seeding: ``reset(seed=s)`` starts episode 0 of seed ``s``; each later ``reset()`` the next episode; episode ``k``
flies the Rust seed ``episode_seed(s, 0, k)`` (environment ``e`` of the vector env: ``episode_seed(s, e, k)``),
the seeds ``train-policy --seed s`` gives its environments.
"""

from __future__ import annotations

import os
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _native
from ._jobs import config_json

REWARD_TERMS = tuple(_native.REWARD_TERMS)


def _obs_space() -> spaces.Box:
    return spaces.Box(-np.inf, np.inf, shape=(_native.OBS_DIM,), dtype=np.float32)


def _act_space() -> spaces.Box:
    return spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)


def as_actions(action: Any, shape: tuple[int, ...], what: str = "action") -> np.ndarray:
    """``action`` as contiguous float32 of ``shape``; ``ValueError`` for a wrong shape or a non-numeric dtype
    (finiteness is checked by the extension)."""
    a = np.asarray(action)
    if a.dtype.kind not in "fiu":
        raise ValueError(f"{what}: expected real numbers (float32), got dtype {a.dtype}")
    if a.shape != shape:
        raise ValueError(f"{what}: expected shape {shape}, got {a.shape}")
    return np.ascontiguousarray(a, dtype=np.float32)


def check_render_mode(mode: str | None, metadata: dict) -> None:
    """``ValueError`` unless ``mode`` is None or one of ``metadata["render_modes"]``."""
    if mode is not None and mode not in metadata["render_modes"]:
        raise ValueError(f"render_mode {mode!r}: use one of {metadata['render_modes']} or None")


def seed_base(seed: int | None, np_random: np.random.Generator | None) -> int:
    """The Rust seed an episode chain starts from: ``seed`` itself (checked: a non-negative integer), or without
    one a draw from ``np_random``."""
    if seed is None:
        return int(np_random.integers(0, 2**63 - 1))
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, not {seed!r}")
    return int(seed)


class ConfrontationEnv(gymnasium.Env):
    """The confrontation environment of ``swarmtwin train-policy`` (module docs).

    Args:
        scenario: a built-in scenario (``fission_fusion``, ``sea_reconnaissance``) or a scenario ``.toml``.
        site: a site folder: the world's obstacles, and with splats the camera for ``render_mode="rgb_array"``.
        config: config overrides (``{"disturbance.count": 2}``).
        render_mode: ``"rgb_array"``: the world from above (``render_size``), or with a site that has splats the
            view of the sub-swarm's first UAV (a camera 20° below its heading).
        start_pool: episodes start from this many stored fission states (``train-policy``'s ``[env]
            start_pool``; 0, the default here: every reset flies its own approach).
        dt_autopilot: a coarser autopilot step (s) for training, instead of the scenario's.
        act_while_fusing: the agent also flies the return after disengaging, a step at a time (default: the
            heuristic flies it as one step).
        risk_after_fusion_s: after the fusion that ends an episode, fly on this long and charge the risk the
            sub-swarm's former threats still pose to the parent to the last step (``train-policy``'s ``[env]``).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 1}

    def __init__(
        self,
        scenario: str = "fission_fusion",
        site: str | os.PathLike | None = None,
        config: dict | None = None,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (256, 256),
        start_pool: int = 0,
        dt_autopilot: float | None = None,
        act_while_fusing: bool = False,
        risk_after_fusion_s: float = 0.0,
    ) -> None:
        check_render_mode(render_mode, self.metadata)
        site_path = None if site is None else os.fspath(site)
        self._env = _native.Confrontation(
            os.fspath(scenario),
            config_json(config),
            site_path,
            int(start_pool),
            dt_autopilot,
            bool(act_while_fusing),
            float(risk_after_fusion_s),
        )
        self.scenario = os.fspath(scenario)
        self.render_mode = render_mode
        self.render_size = render_size
        self.observation_space = _obs_space()
        self.action_space = _act_space()
        self._site_path = site_path
        self._site = None
        self._base: int | None = None
        self._episode = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None or self._base is None:
            self._base, self._episode = seed_base(seed, self.np_random), 0
        else:
            self._episode += 1
        rust_seed = _native.episode_seed(self._base, 0, self._episode)
        obs = self._env.reset(rust_seed)
        return obs, {"rust_seed": rust_seed, "agent": self._env.agent}

    def step(self, action):
        a = as_actions(action, (3,))
        obs, reward, terminated, truncated, terms = self._env.step(a)
        info: dict[str, Any] = {"reward_terms": dict(terms)}
        if terminated or truncated:
            info["metrics"] = dict(self._env.episode_metrics())
        return obs, float(reward), bool(terminated), bool(truncated), info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        w, h = self.render_size
        if self._site_path is not None and self._has_splats():
            poses = self._env.agent_poses()
            if poses:
                return self._camera_frame(poses[0], w, h)
        return self._env.top_view(w, h)

    def _has_splats(self) -> bool:
        return any(os.path.isfile(os.path.join(self._site_path, n)) for n in ("splats.ply",))

    def _camera_frame(self, pose, w: int, h: int) -> np.ndarray:
        from ._site import Site

        if self._site is None:
            self._site = Site(self._site_path)
        (x, y, z), psi = pose
        pitch = np.deg2rad(20.0)
        d = np.array([np.cos(psi) * np.cos(pitch), np.sin(psi) * np.cos(pitch), -np.sin(pitch)])
        cam = {"width": w, "height": h, "fov_deg": 90.0, "position": [x, y, z],
               "look_at": [x + d[0], y + d[1], z + d[2]]}
        rgb, _ = self._site.render([cam])
        return rgb[0]


class ConfrontationVectorEnv(VectorEnv):
    """``num_envs`` confrontation environments stepped together in Rust threads, the GIL released, arrays
    written by Rust (``gymnasium.make_vec("swarmtwin/Confrontation-v0", num_envs=N)``). Autoreset: Gymnasium
    1.x's default, ``AutoresetMode.NEXT_STEP`` (the step after an episode ended returns the next episode's first
    observation, reward 0, and ignores that environment's action). ``infos["reward_terms"]`` every step;
    ``infos["metrics"]`` (with the mask ``infos["_metrics"]``) on the step an episode ends, as the single env's
    ``info["metrics"]``. Same seed, same arrays, for any thread count
    (``RAYON_NUM_THREADS``). ``reset(seed=s)`` takes one integer: environment ``e`` then flies
    ``episode_seed(s, e, k)`` for its episode ``k``.
    """

    metadata = {"render_modes": ["rgb_array"], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 16,
        scenario: str = "fission_fusion",
        site: str | os.PathLike | None = None,
        config: dict | None = None,
        render_mode: str | None = None,
        start_pool: int = 0,
        dt_autopilot: float | None = None,
        act_while_fusing: bool = False,
        risk_after_fusion_s: float = 0.0,
    ) -> None:
        self._vec = _native.VecConfrontation(
            os.fspath(scenario),
            int(num_envs),
            config_json(config),
            None if site is None else os.fspath(site),
            int(start_pool),
            dt_autopilot,
            bool(act_while_fusing),
            float(risk_after_fusion_s),
        )
        self.num_envs = int(num_envs)
        self.render_mode = render_mode
        self.single_observation_space = _obs_space()
        self.single_action_space = _act_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._np_random = None
        self._np_random_seed = None

    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        if isinstance(seed, (list, tuple)):
            raise ValueError("reset(seed=...) takes one integer for all environments (environment e flies "
                             "episode_seed(seed, e, k)), not a list")
        if seed is not None:
            self._np_random, self._np_random_seed = gymnasium.utils.seeding.np_random(seed)
        elif self._np_random is None:
            self._np_random, self._np_random_seed = gymnasium.utils.seeding.np_random()
        base = seed_base(seed, self._np_random)
        return self._vec.reset(base), {}

    def step(self, actions):
        a = as_actions(actions, (self.num_envs, 3), "actions")
        obs, rew, term, trunc, terms = self._vec.step(a)
        infos: dict[str, Any] = {"reward_terms": {n: terms[:, k] for k, n in enumerate(REWARD_TERMS)}}
        done = term | trunc
        if done.any():
            # Gymnasium's vector info convention: arrays over the envs, and the mask of those that have a value.
            metrics: dict[str, np.ndarray] = {}
            for e in np.flatnonzero(done):
                for k, v in self._vec.episode_metrics(int(e)):
                    metrics.setdefault(k, np.full(self.num_envs, np.nan))[e] = v
            infos["metrics"], infos["_metrics"] = metrics, done.copy()
        return obs, rew, term, trunc, infos
