"""swarmtwin from Python: the simulator behind the ``swarmtwin`` CLI, at the speed of its Rust core.

- ``gymnasium.make("swarmtwin/Confrontation-v0", scenario="fission_fusion")``: the confrontation environment that
  ``swarmtwin train-policy`` trains on (:class:`swarmtwin.envs.ConfrontationEnv`), and
  ``gymnasium.make_vec("swarmtwin/Confrontation-v0", num_envs=N)``: N of them stepped in Rust threads
  (:class:`swarmtwin.envs.ConfrontationVectorEnv`).
- ``swarmtwin.swarm_v0.parallel_env(scenario="fission_fusion")``: the whole swarm as a PettingZoo ``ParallelEnv``.
- :func:`simulate`, :func:`validate`: the ``simulate`` and ``validate`` jobs.
- :class:`Site`: ray casts, heights and line of sight on a site's collision mesh, and renders of its splats.

Frames and units: the scene frame is metric ENU (x east, y north, z up, metres) for georeferenced sites.
"""

from __future__ import annotations

import os as _os

from . import _native

# Mesa's drivers print "XDG_RUNTIME_DIR is invalid or not set" without a runtime folder: the CLI's private one,
# set before any GPU context exists.
if (_d := _native.private_runtime_dir()) is not None:
    _os.environ["XDG_RUNTIME_DIR"] = _os.fspath(_d)

from ._jobs import colour_detector_onnx, simulate, validate  # noqa: E402
from ._site import Site  # noqa: E402
from ._policy import Policy  # noqa: E402
from ._native import OBS_DIM, REWARD_TERMS, UAV_OBS_DIM  # noqa: E402

__version__ = _native.__version__
BUILTIN_SCENARIOS: tuple[str, ...] = tuple(_native.builtin_scenarios())

__all__ = [
    "BUILTIN_SCENARIOS",
    "OBS_DIM",
    "REWARD_TERMS",
    "UAV_OBS_DIM",
    "colour_detector_onnx",
    "Policy",
    "Site",
    "scenario_config",
    "simulate",
    "validate",
]


def scenario_config(scenario: str = "fission_fusion", config: dict | None = None) -> dict:
    """The resolved config of ``scenario`` (a built-in name or a scenario ``.toml``) with ``config`` overrides
    merged in, as a dict. Raises ``ValueError`` naming an unknown scenario or field."""
    import json

    from ._jobs import config_json

    return json.loads(_native.scenario_config(scenario, config_json(config)))


def _register() -> None:
    import gymnasium

    env_id = "swarmtwin/Confrontation-v0"
    if env_id not in gymnasium.registry:
        gymnasium.register(
            id=env_id,
            entry_point="swarmtwin.envs:ConfrontationEnv",
            vector_entry_point="swarmtwin.envs:ConfrontationVectorEnv",
        )


_register()
