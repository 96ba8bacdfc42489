"""Synthetic sites of known geometry: a ground plane with two boxes, depth maps ray-cast from known cameras."""

import json
from pathlib import Path

import numpy as np
import open3d as o3d
import pytest
import trimesh
from PIL import Image


def scene_mesh() -> trimesh.Trimesh:
    ground = trimesh.creation.box(extents=(60.0, 60.0, 1.0))
    ground.apply_translation((0.0, 0.0, -0.5))
    a = trimesh.creation.box(extents=(8.0, 6.0, 5.0))
    a.apply_translation((6.0, 4.0, 2.5))
    b = trimesh.creation.box(extents=(4.0, 4.0, 9.0))
    b.apply_translation((-8.0, -6.0, 4.5))
    return trimesh.util.concatenate([ground, a, b])


def look_at(centre, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """COLMAP camera-from-world (OpenCV axes: x right, y down, z forward)."""
    c, t, up = (np.asarray(v, dtype=np.float64) for v in (centre, target, up))
    z = t - c
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-6:
        x = np.cross(z, (0.0, 1.0, 0.0))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    r = np.stack([x, y, z])
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = -r @ c
    return m


def render_depth(mesh: trimesh.Trimesh, cfw: np.ndarray, w: int, h: int, f: float) -> np.ndarray:
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(mesh.vertices.astype(np.float32)),
                        o3d.core.Tensor(mesh.faces.astype(np.uint32)))
    i, j = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    d_cam = np.stack([(i - w / 2) / f, (j - h / 2) / f, np.ones_like(i)], axis=-1).reshape(-1, 3)
    r = cfw[:3, :3]
    origin = -r.T @ cfw[:3, 3]
    d_world = d_cam @ r
    rays = np.concatenate([np.broadcast_to(origin, d_world.shape), d_world], axis=1).astype(np.float32)
    t = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()
    depth = np.where(np.isfinite(t), t, 0.0).astype(np.float32)  # t along d_cam (z = 1) is camera z
    return depth.reshape(h, w)


def write_site(site: Path, mesh: trimesh.Trimesh, cameras, w=160, h=120, f=110.0, empty=False) -> Path:
    views_dir = site / "mesh" / "views"
    views_dir.mkdir(parents=True, exist_ok=True)
    views = []
    for k, cfw in enumerate(cameras):
        name = f"v{k:03d}"
        depth = np.zeros((h, w), np.float32) if empty else render_depth(mesh, cfw, w, h, f)
        np.save(views_dir / f"{name}.npy", depth)
        shade = np.clip(depth / max(depth.max(), 1e-6), 0, 1)
        rgb = (np.stack([shade, 0.5 * np.ones_like(shade), 1 - shade], -1) * 255).astype(np.uint8)
        Image.fromarray(rgb).save(views_dir / f"{name}.png")
        views.append({"name": name, "kind": "train", "width": w, "height": h, "fx": f, "fy": f, "cx": w / 2,
                      "cy": h / 2, "cam_from_world": cfw.tolist(), "depth": f"views/{name}.npy",
                      "rgb": f"views/{name}.png"})
    doc = {"frame": {"type": "arbitrary"}, "units": "m", "depth_trunc": 200.0, "views": views}
    (site / "mesh" / "views.json").write_text(json.dumps(doc))
    return site


def survey_cameras():
    cams = []
    for x in np.linspace(-18, 18, 4):
        for y in np.linspace(-18, 18, 4):
            cams.append(look_at((x, y, 30.0), (x * 0.6, y * 0.6 + 0.01, 0.0)))
    for a in np.linspace(0, 2 * np.pi, 8, endpoint=False):
        cams.append(look_at((25 * np.cos(a), 25 * np.sin(a), 15.0), (0.0, 0.0, 2.0)))
    return cams


@pytest.fixture
def synthetic_site(tmp_path):
    mesh = scene_mesh()
    return write_site(tmp_path / "site", mesh, survey_cameras()), mesh
