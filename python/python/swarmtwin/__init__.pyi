from os import PathLike
from typing import Any, Callable

import numpy as np
import numpy.typing as npt

from . import envs as envs
from . import swarm_v0 as swarm_v0
from ._policy import Policy as Policy
from ._site import Site as Site

BUILTIN_SCENARIOS: tuple[str, ...]
OBS_DIM: int
UAV_OBS_DIM: int
REWARD_TERMS: list[str]
__version__: str

def scenario_config(scenario: str = "fission_fusion", config: dict | None = None) -> dict: ...
def simulate(
    scenario: str = "fission_fusion",
    seed: int | None = None,
    config: dict | None = None,
    site: str | PathLike | None = None,
    *,
    perception: str | None = None,
    conditions: str | None = None,
    channel: str | None = None,
    camera_size: str | None = None,
    perception_hz: float | None = None,
    policy: str | PathLike | None = None,
    output: str | PathLike | None = None,
    plots: bool = False,
    record_frames: bool = False,
    renderer: str = "auto",
    detector: str | Callable[[npt.NDArray[np.uint8], npt.NDArray[np.float32], list[dict[str, Any]]], Any] | None = None,
) -> dict[str, Any]: ...
def colour_detector_onnx(
    path: str | PathLike,
    width: int,
    height: int,
    *,
    stride: int = 4,
    colour: tuple[float, float, float] = (0.12, 0.12, 0.14),
    tolerance: float = 0.1,
    box_px: float = 8.0,
) -> str: ...
def validate(images: str | PathLike, output: str | PathLike, *, verbose: int = 0, **options: Any) -> dict[str, Any]: ...
