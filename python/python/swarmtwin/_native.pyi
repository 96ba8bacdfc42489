"""Type stubs of the extension module `swarmtwin._native` (pyo3). Use the wrappers in `swarmtwin` instead."""

from os import PathLike
from typing import Any, Callable, Literal

import numpy as np
import numpy.typing as npt

OBS_DIM: int
UAV_OBS_DIM: int
REWARD_TERMS: list[str]
__version__: str

class Confrontation:
    def __init__(
        self,
        scenario: str,
        config: str | None = None,
        site: str | PathLike | None = None,
        start_pool: int = 0,
        dt_autopilot: float | None = None,
        act_while_fusing: bool = False,
        risk_after_fusion_s: float = 0.0,
    ) -> None: ...
    def reset(self, seed: int) -> npt.NDArray[np.float32]: ...
    def step(
        self, action: npt.NDArray[np.float32]
    ) -> tuple[npt.NDArray[np.float32], float, bool, bool, list[tuple[str, float]]]: ...
    def episode_metrics(self) -> list[tuple[str, float]]: ...
    @property
    def agent(self) -> int: ...
    def top_view(self, width: int, height: int) -> npt.NDArray[np.uint8]: ...
    def agent_poses(self) -> list[tuple[tuple[float, float, float], float]]: ...

class VecConfrontation:
    def __init__(
        self,
        scenario: str,
        num_envs: int,
        config: str | None = None,
        site: str | PathLike | None = None,
        start_pool: int = 0,
        dt_autopilot: float | None = None,
        act_while_fusing: bool = False,
        risk_after_fusion_s: float = 0.0,
    ) -> None: ...
    def reset(self, seed: int) -> npt.NDArray[np.float32]: ...
    def step(
        self, actions: npt.NDArray[np.float32]
    ) -> tuple[
        npt.NDArray[np.float32],
        npt.NDArray[np.float64],
        npt.NDArray[np.bool_],
        npt.NDArray[np.bool_],
        npt.NDArray[np.float64],
    ]: ...
    def episode_metrics(self, index: int) -> list[tuple[str, float]]: ...
    @property
    def num_envs(self) -> int: ...

class Swarm:
    def __init__(self, scenario: str, config: str | None = None, site: str | PathLike | None = None) -> None: ...
    @property
    def n_agents(self) -> int: ...
    def reset(self, seed: int) -> npt.NDArray[np.float32]: ...
    def step(
        self, ids: list[int], actions: npt.NDArray[np.float32]
    ) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float64], list[int], float, bool]: ...
    def observations(self) -> npt.NDArray[np.float32]: ...
    def groups_and_time(self) -> tuple[list[int], float]: ...
    def top_view(self, width: int, height: int) -> npt.NDArray[np.uint8]: ...

class Site:
    def __init__(
        self, path: str | PathLike, show_collision_mesh: bool = False, renderer: Literal["auto", "gpu", "cpu"] = "auto"
    ) -> None: ...
    @property
    def path(self) -> str: ...
    def ray_cast(
        self, origins: npt.NDArray[np.float64], directions: npt.NDArray[np.float64], max_distance: float
    ) -> npt.NDArray[np.float64]: ...
    def ground_z(self, xy: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...
    def height_above_ground(self, points_: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...
    def line_of_sight(self, a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]: ...
    def render(
        self,
        cameras_json: str,
        background: tuple[float, float, float] = (0.0, 0.0, 0.0),
        near: float = 0.01,
        batch: int = 20,
    ) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.float32]]: ...

def simulate(
    scenario: str,
    seed: int | None = None,
    config: str | None = None,
    site: str | None = None,
    perception: str | None = None,
    conditions: str | None = None,
    channel: str | None = None,
    camera_size: str | None = None,
    perception_hz: float | None = None,
    policy: str | None = None,
    output: str | None = None,
    plots: bool = False,
    record_frames: bool = False,
    trajectories: bool = True,
    renderer: Literal["auto", "gpu", "cpu"] = "auto",
    detector: str | Callable[..., Any] | None = None,
) -> tuple[str, tuple[npt.NDArray[np.float64], list[str], npt.NDArray[np.int64], npt.NDArray[np.int64],
                      npt.NDArray[np.float64], npt.NDArray[np.float64]]]: ...
def validate(argv: list[str], verbose: int = 0) -> str: ...
def fly(args: str, output: str) -> str: ...
def colour_detector_onnx(
    width: int, height: int, stride: int = 4, colour: tuple[float, float, float] = (0.12, 0.12, 0.14),
    tolerance: float = 0.1, box_px: float = 8.0,
) -> bytes: ...
def episode_seed(seed: int, env: int, episode: int) -> int: ...
def builtin_scenarios() -> list[str]: ...
def scenario_config(scenario: str, config: str | None = None) -> str: ...
def config_fields(scenario: str) -> list[str]: ...
def metric_names(scenario: str) -> list[str]: ...
def evaluate_checks(scenario: str, runs: str, expect: str | None = None, name: str = "runs") -> str: ...
def spread(values: list[float]) -> str: ...

class Policy:
    def __init__(self, path: str | PathLike, scenario: str | None = None) -> None: ...
    @property
    def scenario(self) -> str: ...
    def act(self, observation: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]: ...
def private_runtime_dir() -> str | PathLike[str] | None: ...

_State = tuple[
    tuple[float, float, float],
    tuple[float, float, float],
    tuple[float, float, float, float],
    tuple[float, float, float],
    tuple[float, float, float, float],
]

def quadrotor_preset(name: str) -> str: ...
def quadrotor_open_loop(
    params_json: str,
    initial: _State,
    commands: list[tuple[float, float, float, float]],
    dt_cmd: float,
    dt_physics: float = 0.001,
) -> list[_State]: ...
def quadrotor_closed_loop(
    params_json: str,
    gains_json: str,
    initial: _State,
    points: list[
        tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float], float]
    ],
    dt_cmd: float,
    dt_physics: float = 0.001,
) -> list[_State]: ...
