"""The ``simulate`` and ``validate`` jobs: argument conversion around the library functions the CLI calls."""

from __future__ import annotations

import json
import os
from typing import Any, Callable

import numpy as np

from . import _native


def config_json(config: dict | None) -> str | None:
    """Config overrides as the JSON text the extension takes (``{section: {field: value}}`` or dotted keys)."""
    if config is None:
        return None
    if not isinstance(config, dict):
        raise ValueError(f"config must be a dict of config sections or dotted keys, not {type(config).__name__}")
    try:
        return json.dumps(config)
    except TypeError as e:
        raise ValueError(f"config: {e}") from None


def _path(p: str | os.PathLike | None) -> str | None:
    return None if p is None else os.fspath(p)


def simulate(
    scenario: str = "fission_fusion",
    seed: int | None = None,
    config: dict | None = None,
    site: str | os.PathLike | None = None,
    *,
    perception: str | None = None,
    conditions: str | None = None,
    channel: str | None = None,
    camera_size: str | None = None,
    perception_hz: float | None = None,
    policy: str | os.PathLike | None = None,
    output: str | os.PathLike | None = None,
    plots: bool = False,
    record_frames: bool = False,
    renderer: str = "auto",
    detector: str | Callable[..., Any] | None = None,
) -> dict[str, Any]:
    """Fly ``scenario`` for its duration, as ``swarmtwin simulate`` does, and return its metrics.

    Args:
        scenario: a built-in scenario (``swarmtwin.BUILTIN_SCENARIOS``) or a scenario ``.toml`` file.
        seed: the run's seed (default: the scenario's).
        config: config overrides, ``{"fission": {"n_sub": 5}}`` or ``{"fission.n_sub": 5}``.
        site: a site folder (``--site``): its collision mesh and heightfield, its splats for camera perception.
        perception: ``"ground-truth"`` or ``"camera"`` (needs a site with splats).
        conditions: ``"clear"``, ``"fog"`` or ``"dusk"`` for camera perception.
        channel: ``"paper"`` or ``"realistic"``.
        camera_size: ``"WIDTHxHEIGHT"`` of the UAV cameras.
        perception_hz: camera ticks per simulated second.
        policy: a trained confrontation policy folder (``swarmtwin train-policy``).
        output: also write the run folder there (``metrics.json``, ``timeline.csv``, ``trajectories.csv``, plots
            with ``plots=True``), as the CLI does.
        record_frames: with camera perception and ``output``, write every camera frame.
        renderer: what renders the camera frames: ``"auto"`` (the wgpu passes on a GPU, the native CPU renderer
            on a CPU adapter such as lavapipe, or without one), ``"gpu"`` or ``"cpu"``.
        detector: camera perception's detector: ``"change"`` (against the empty-site render: an oracle upper
            bound), ``"egomotion"`` (no map), ``"onnx:PATH"`` (a YOLOv5/v8-style model), or a callable
            ``f(rgb, depth, cameras) -> boxes`` called once per perception tick with every UAV's frame: ``rgb``
            uint8 ``[N, H, W, 3]``, ``depth`` float32 ``[N, H, W]`` (metres along each pixel's ray, 0 for the sky),
            ``cameras`` N dicts (``uav``, ``t``, ``width``, ``height``, ``fx``, ``fy``, ``cx``, ``cy``,
            ``rotation`` and ``translation`` of camera-from-world in OpenCV axes, ``centre`` in scene ENU); it
            returns N lists of boxes ``[x0, y0, x1, y1]`` in pixels, each optionally with a score and a class. An
            exception it raises stops the run and is raised here as itself, with the tick in its notes.

    Returns:
        The metrics (``metrics.json``'s keys) with ``"trajectories"``: a dict of numpy arrays ``t``, ``kind``
        (``"uav"``, ``"disturbance"``, ``"track"``), ``id``, ``group``, ``position`` [M, 3] and ``velocity``
        [M, 3] (scene ENU).

    Raises ``ValueError`` for bad input (the CLI's message) and ``KeyboardInterrupt`` promptly on Ctrl-C.
    """
    if seed is not None and (not isinstance(seed, (int, np.integer)) or seed < 0):
        raise ValueError(f"seed must be a non-negative integer, not {seed!r}")
    metrics, (t, kind, ids, group, pos, vel) = _native.simulate(
        os.fspath(scenario),
        None if seed is None else int(seed),
        config_json(config),
        _path(site),
        perception,
        conditions,
        channel,
        camera_size,
        perception_hz,
        _path(policy),
        _path(output),
        plots,
        record_frames,
        True,
        renderer,
        detector,
    )
    out = json.loads(metrics)
    out["trajectories"] = {
        "t": t,
        "kind": np.asarray(kind),
        "id": ids,
        "group": group,
        "position": pos,
        "velocity": vel,
    }
    return out


def validate(
    images: str | os.PathLike,
    output: str | os.PathLike,
    *,
    verbose: int = 0,
    **options: Any,
) -> dict[str, Any]:
    """The main job, as ``swarmtwin validate IMAGES -o OUTPUT``: build the site (reused when built), fly the
    swarm with ground-truth and camera perception and the realistic channel, write ``report.json`` and
    ``report.html``; returns the report.

    ``options`` are the CLI's flags with ``_`` for ``-``: ``scenario="fission_fusion"``,
    ``conditions=["clear", "fog"]``, ``camera_size="128x72"``, ``perception_hz=0.25``, ``rerun=True``,
    ``seed=0``, ``renderer="cpu"``, ... (``swarmtwin validate --help`` lists them). ``True`` passes a switch, a list joins with commas.
    """
    argv = [os.fspath(images), "-o", os.fspath(output)]
    for k, v in options.items():
        flag = "--" + k.replace("_", "-")
        if v is None or v is False:
            continue
        if v is True:
            argv.append(flag)
        elif isinstance(v, (list, tuple)):
            argv += [flag, ",".join(str(x) for x in v)]
        else:
            argv += [flag, os.fspath(v) if isinstance(v, os.PathLike) else str(v)]
    return json.loads(_native.validate(argv, verbose))


def colour_detector_onnx(
    path: str | os.PathLike,
    width: int,
    height: int,
    *,
    stride: int = 4,
    colour: tuple[float, float, float] = (0.12, 0.12, 0.14),
    tolerance: float = 0.1,
    box_px: float = 8.0,
) -> str:
    """Write a fixed-weight ONNX detector (YOLOv8 layout, one class) to ``path`` and return the path.

    Each ``stride x stride`` cell of a ``width x height`` RGB input (0..1) scores ``max(0, 1 - d / tolerance)``,
    ``d`` the smallest largest-channel distance of one of its pixels to ``colour`` (the aircraft's default
    colour), as a ``box_px`` square at the cell's centre. A model whose outputs are known: use it to check the
    ``onnx:`` path (``simulate(detector="onnx:" + path)``) before bringing your own.
    """
    data = _native.colour_detector_onnx(int(width), int(height), int(stride), tuple(colour), float(tolerance), float(box_px))
    p = os.fspath(path)
    with open(p, "wb") as f:
        f.write(data)
    return p
