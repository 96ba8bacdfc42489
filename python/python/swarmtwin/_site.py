"""A reconstructed site from Python: queries on its collision mesh, renders of its splats."""

from __future__ import annotations

import json
import os
from typing import Any, Iterable

import numpy as np

from . import _native


def _rows(a: Any, cols: int, what: str) -> np.ndarray:
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim == 1 and arr.shape[0] == cols:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != cols:
        raise ValueError(f"{what}: expected shape (N, {cols}), got {arr.shape}")
    return np.ascontiguousarray(arr)


class Site:
    """A site folder built by ``swarmtwin mesh`` (``SITE/site.toml``): its collision mesh and heightfield
    (parry3d), and its trained splats for :meth:`render`. Scene frame: metric ENU, metres.

    ``renderer``: ``"auto"`` (the wgpu passes on a GPU; the native CPU renderer on a CPU adapter such as lavapipe,
    or without one), ``"gpu"`` or ``"cpu"``; the frames agree to f32 rounding.

    Raises ``ValueError`` with the CLI's message when the folder has no ``site.toml`` (run ``swarmtwin mesh``),
    or for an unknown ``renderer``.
    """

    def __init__(
        self, path: str | os.PathLike, show_collision_mesh: bool = False, renderer: str = "auto"
    ) -> None:
        self._native = _native.Site(os.fspath(path), show_collision_mesh, renderer)

    @property
    def path(self) -> str:
        return os.fspath(self._native.path)

    def ray_cast(self, origins: Any, directions: Any, max_distance: float = 1000.0) -> np.ndarray:
        """Distance from each origin along its direction (normalised here) to the first hit of the collision
        mesh or ground, up to ``max_distance``; ``inf`` where nothing is hit. ``origins``, ``directions``: [N, 3]."""
        return self._native.ray_cast(
            _rows(origins, 3, "origins"), _rows(directions, 3, "directions"), float(max_distance)
        )

    def ground_z(self, xy: Any) -> np.ndarray:
        """Height of the top surface (terrain, roofs, canopy) under each ``(x, y)`` ([N, 2])."""
        return self._native.ground_z(_rows(xy, 2, "xy"))

    def height_above_ground(self, points: Any) -> np.ndarray:
        """Each point's height above :meth:`ground_z` ([N, 3] in, [N] out)."""
        return self._native.height_above_ground(_rows(points, 3, "points"))

    def line_of_sight(self, a: Any, b: Any) -> np.ndarray:
        """Whether nothing blocks the straight line from each ``a`` to its ``b`` ([N, 3] each, [N] bool out)."""
        return self._native.line_of_sight(_rows(a, 3, "a"), _rows(b, 3, "b"))

    def render(
        self,
        cameras: Iterable[dict] | str | os.PathLike,
        background: tuple[float, float, float] = (0.0, 0.0, 0.0),
        near: float = 0.01,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Render the site's splats (and its collision mesh with ``show_collision_mesh``) on the site's
        ``renderer``, as ``swarmtwin render`` does.

        ``cameras``: a ``CAMERAS.json`` path, or a list of its entries, e.g.
        ``{"width": 256, "height": 144, "fov_deg": 90, "position": [x, y, z], "look_at": [x, y, z]}`` or
        ``{"width", "height", "fx", "fy", "cx", "cy", "cam_from_world": {"rotation_wxyz", "translation"}}``
        (COLMAP's camera-from-world, OpenCV axes). All cameras of one call have one size.

        Returns ``(rgb, depth)``: uint8 [N, H, W, 3] and float32 [N, H, W] (expected camera-z depth in metres,
        AirSim's DepthPlanar; 0 where nothing was hit).
        """
        if isinstance(cameras, (str, os.PathLike)):
            with open(cameras, encoding="utf-8") as f:
                text = f.read()
        else:
            text = json.dumps({"cameras": list(cameras)})
        return self._native.render(text, tuple(float(c) for c in background), float(near))
