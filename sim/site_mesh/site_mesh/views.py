"""The rendered views `swarmtwin mesh` hands over: `SITE/mesh/views.json` plus one depth map and one colour image per
view in `SITE/mesh/views/`.

views.json:
    {"frame": {...}, "units": "m" | "arbitrary", "depth_trunc": float, "bounds": [[x, y, z], [x, y, z]] (optional),
     "views": [{"name", "kind": "train" | "nadir" | "oblique", "width", "height", "fx", "fy", "cx", "cy",
                "cam_from_world": 4x4 row-major, "depth": "views/<name>.npy", "rgb": "views/<name>.png"}]}

Intrinsics follow the site convention (pixel centres at i + 0.5), which is also what open3d's voxel-block grid
integrates with (it floors projected coordinates).
"""

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from .errors import MeshError


@dataclass
class View:
    name: str
    kind: str
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    cam_from_world: np.ndarray
    depth_path: Path
    rgb_path: Path

    def depth(self) -> np.ndarray:
        try:
            d = np.load(self.depth_path)
        except (OSError, ValueError) as e:
            raise MeshError("bad_depth", f"cannot read depth map {self.depth_path}: {e}",
                            "rerun `swarmtwin mesh SITE` to render the views again", str(self.depth_path)) from e
        if d.shape != (self.height, self.width) or d.dtype != np.float32:
            raise MeshError("bad_depth", f"{self.depth_path}: shape {d.shape} {d.dtype}, expected "
                            f"({self.height}, {self.width}) float32", "rerun `swarmtwin mesh SITE`",
                            str(self.depth_path))
        d = np.where(np.isfinite(d) & (d > 0), d, 0).astype(np.float32)
        return d

    def rgb(self) -> np.ndarray:
        try:
            im = np.asarray(Image.open(self.rgb_path).convert("RGB"))
        except OSError as e:
            raise MeshError("bad_rgb", f"cannot read {self.rgb_path}: {e}", "rerun `swarmtwin mesh SITE`",
                            str(self.rgb_path)) from e
        return np.ascontiguousarray(im)

    def centre(self) -> np.ndarray:
        r, t = self.cam_from_world[:3, :3], self.cam_from_world[:3, 3]
        return -r.T @ t

    def project(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pixel coordinates (site convention) and camera z of world points."""
        pc = pts @ self.cam_from_world[:3, :3].T + self.cam_from_world[:3, 3]
        z = pc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.fx * pc[:, 0] / z + self.cx
            v = self.fy * pc[:, 1] / z + self.cy
        return u, v, z


@dataclass
class ViewSet:
    path: Path
    frame: dict
    units: str
    depth_trunc: float
    views: list[View]
    bounds: np.ndarray | None = None


def load_views(site: Path) -> ViewSet:
    path = site / "mesh" / "views.json"
    hint = "run `swarmtwin mesh SITE` (it renders the views, then calls this stage)"
    try:
        doc = json.loads(path.read_text())
    except OSError as e:
        raise MeshError("no_views", f"cannot read {path}: {e}", hint, str(path)) from e
    except json.JSONDecodeError as e:
        raise MeshError("bad_views", f"{path} is not valid JSON: {e}", hint, str(path)) from e
    views = []
    for i, v in enumerate(doc.get("views", [])):
        try:
            m = np.array(v["cam_from_world"], dtype=np.float64).reshape(4, 4)
            views.append(View(
                name=str(v["name"]), kind=str(v.get("kind", "train")), width=int(v["width"]),
                height=int(v["height"]), fx=float(v["fx"]), fy=float(v["fy"]), cx=float(v["cx"]),
                cy=float(v["cy"]), cam_from_world=m, depth_path=path.parent / v["depth"],
                rgb_path=path.parent / v["rgb"],
            ))
        except (KeyError, TypeError, ValueError) as e:
            raise MeshError("bad_views", f"{path}: views[{i}] is malformed ({e})", hint, str(path)) from e
    if not views:
        raise MeshError("no_views", f"{path} lists no views", hint, str(path))
    bounds = None
    if doc.get("bounds") is not None:
        try:
            bounds = np.array(doc["bounds"], dtype=np.float64).reshape(2, 3)
        except (TypeError, ValueError) as e:
            raise MeshError("bad_views", f"{path}: bounds must be [[x, y, z], [x, y, z]] ({e})", hint,
                            str(path)) from e
    return ViewSet(path=path, frame=doc.get("frame", {}), units=str(doc.get("units", "m")),
                   depth_trunc=float(doc.get("depth_trunc", 1e3)), views=views, bounds=bounds)
