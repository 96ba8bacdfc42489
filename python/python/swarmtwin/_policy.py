"""A policy trained by ``swarmtwin train-policy``, acting from Python."""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from . import _native


class Policy:
    """A trained confrontation policy folder (``policy.safetensors`` + ``policy.json``), acting as
    ``swarmtwin simulate --policy`` flies it: the observation normalised with the training statistics, the
    actor's mean, clipped to [-1, 1]. ``predict`` has Stable-Baselines3's signature, so evaluation code written for
    an SB3 model runs this one unchanged.
    """

    def __init__(self, path: str | os.PathLike, scenario: str | None = None) -> None:
        self._native = _native.Policy(os.fspath(path), scenario)

    @property
    def scenario(self) -> str:
        return self._native.scenario

    def act(self, observation: Any) -> np.ndarray:
        """The action (float32, 3) for one observation of ``swarmtwin/Confrontation-v0``."""
        return self._native.act(np.ascontiguousarray(observation, dtype=np.float32))

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        """SB3-style ``(action, state)``; one observation or a batch of them."""
        obs = np.asarray(observation, dtype=np.float32)
        if obs.ndim == 2:
            return np.stack([self.act(o) for o in obs]), None
        return self.act(obs), None
