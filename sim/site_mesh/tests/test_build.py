import json

import numpy as np
import open3d as o3d
import pytest
import trimesh

from drone_sfm.progress import Progress
from site_mesh.errors import MeshError
from site_mesh.pipeline import BuildOptions, build

from conftest import scene_mesh, survey_cameras, write_site


def _distance_to(mesh: trimesh.Trimesh, pts: np.ndarray) -> np.ndarray:
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(mesh.vertices.astype(np.float32)),
                        o3d.core.Tensor(mesh.faces.astype(np.uint32)))
    return scene.compute_distance(o3d.core.Tensor(pts.astype(np.float32))).numpy()


def test_known_geometry_comes_back(synthetic_site):
    site, truth = synthetic_site
    voxel = 0.25
    report_path = build(site, BuildOptions(voxel_m=voxel, max_triangles=60_000), Progress("text"))
    report = json.loads(report_path.read_text())
    out = trimesh.load(site / "collision.ply", force="mesh")
    assert 0 < len(out.faces) <= 60_000
    assert report["triangles"] == len(out.faces)
    # Every surface sample of the result lies on the true geometry (the tolerance is stated in voxels).
    samples, _ = trimesh.sample.sample_surface(out, 20_000, seed=1)
    d = _distance_to(truth, np.asarray(samples))
    assert np.median(d) < 0.25 * voxel, np.median(d)
    assert np.percentile(d, 95) < 1.0 * voxel, np.percentile(d, 95)
    # The box tops are there (completeness where the cameras see): points on them are close to the result.
    tops = np.array([[6.0 + dx, 4.0 + dy, 5.0] for dx in (-3, 0, 3) for dy in (-2, 0, 2)]
                    + [[-8.0 + dx, -6.0 + dy, 9.0] for dx in (-1, 0, 1) for dy in (-1, 0, 1)])
    assert _distance_to(out, tops).max() < 2 * voxel
    # The glTF file is there and loads with its colours.
    glb = trimesh.load(site / "collision.glb", force="mesh")
    assert len(glb.faces) == len(out.faces)


def test_budget_and_floaters(tmp_path):
    truth = scene_mesh()
    floater = trimesh.creation.icosphere(radius=0.4)
    floater.apply_translation((0.0, 12.0, 14.0))
    site = write_site(tmp_path / "s", trimesh.util.concatenate([truth, floater]), survey_cameras())
    build(site, BuildOptions(voxel_m=0.3, max_triangles=5_000, min_component=0.02), Progress("text"))
    out = trimesh.load(site / "collision.ply", force="mesh")
    assert len(out.faces) <= 5_000
    # The small blob in the air is dropped as a floater.
    assert not np.any(np.linalg.norm(out.vertices - [0.0, 12.0, 14.0], axis=1) < 1.0)
    report = json.loads((site / "mesh" / "fusion.json").read_text())
    assert report["cleanup"]["components"] > report["cleanup"]["components_kept"]


def test_empty_depth_says_why(tmp_path):
    site = write_site(tmp_path / "s", scene_mesh(), survey_cameras()[:3], empty=True)
    with pytest.raises(MeshError) as e:
        build(site, BuildOptions(voxel_m=0.3), Progress("text"))
    assert e.value.code == "empty_fusion" and "depth map is empty" in e.value.message
    assert not (site / "collision.ply").exists()


def test_missing_and_bad_views(tmp_path):
    with pytest.raises(MeshError) as e:
        build(tmp_path, BuildOptions(voxel_m=0.3), Progress("text"))
    assert e.value.code == "no_views" and "swarmtwin mesh" in e.value.hint
    (tmp_path / "mesh").mkdir()
    (tmp_path / "mesh" / "views.json").write_text("{not json")
    with pytest.raises(MeshError) as e:
        build(tmp_path, BuildOptions(voxel_m=0.3), Progress("text"))
    assert e.value.code == "bad_views"
    with pytest.raises(MeshError) as e:
        build(tmp_path, BuildOptions(voxel_m=-1), Progress("text"))
    assert e.value.code == "bad_option" and "--voxel-m" in e.value.message
