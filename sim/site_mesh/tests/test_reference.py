"""Scoring against a reference cloud in another CRS: a synthetic site's true surface, written as a UTM LAS file with
a known vertical datum offset, must score near-perfect after the translation-only ICP recovers the offset."""

import json

import laspy
import numpy as np
import pycolmap
import pyproj
import pytest
import trimesh

from drone_sfm.progress import Progress
from site_mesh.errors import MeshError
from site_mesh.pipeline import BuildOptions, build

from conftest import scene_mesh, survey_cameras, write_site

ORIGIN = (46.8426, -91.994, 150.0)  # lat, lon, alt of the synthetic site's ENU origin


def _enu_site(tmp_path):
    site = write_site(tmp_path / "site", scene_mesh(), survey_cameras())
    views = json.loads((site / "mesh" / "views.json").read_text())
    views["frame"] = {"type": "enu", "origin_lat": ORIGIN[0], "origin_lon": ORIGIN[1], "origin_alt": ORIGIN[2]}
    (site / "mesh" / "views.json").write_text(json.dumps(views))
    return site


def _write_las(path, enu: np.ndarray, crs) -> None:
    lla = pycolmap.GPSTransform(pycolmap.GPSTransformEllipsoid.WGS84).enu_to_ellipsoid(enu, *ORIGIN)
    lla = np.asarray(lla)
    header = laspy.LasHeader(point_format=3, version="1.2")
    header.scales = np.array([0.001, 0.001, 0.001])
    if crs is not None:
        to_utm = pyproj.Transformer.from_crs(pyproj.CRS.from_epsg(4326), crs, always_xy=True)
        x, y = to_utm.transform(lla[:, 1], lla[:, 0])
        header.add_crs(crs)
    else:
        x, y = lla[:, 1] * 1e5, lla[:, 0] * 1e5
    header.offsets = np.array([np.min(x), np.min(y), np.min(lla[:, 2])])
    las = laspy.LasData(header)
    las.x, las.y, las.z = x, y, lla[:, 2]
    las.write(str(path))


def test_reference_in_utm_scores_and_recovers_the_datum_offset(tmp_path):
    site = _enu_site(tmp_path)
    # Like a photogrammetry cloud: only surfaces a camera above can see (no slab bottom or sides, no box bottoms).
    m = scene_mesh()
    visible = (m.triangles_center[:, 2] > -0.01) & (m.face_normals[:, 2] > -0.5)
    m.update_faces(visible)
    truth_pts, _ = trimesh.sample.sample_surface(m, 60_000, seed=3)
    offset = np.array([0.0, 0.0, 2.5])  # e.g. an orthometric vs ellipsoidal height datum
    ref = tmp_path / "ref.laz"
    _write_las(ref, np.asarray(truth_pts) + offset, pyproj.CRS.from_epsg(32615))
    report = json.loads(build(site, BuildOptions(voxel_m=0.25, max_triangles=60_000, reference=ref),
                              Progress("text")).read_text())
    r = report["reference"]
    assert r["before_icp"]["accuracy_0_5m"] < 0.2
    assert abs(r["icp_translation_enu_m"][2] - 2.5) < 0.05, r["icp_translation_enu_m"]
    assert np.hypot(*r["icp_translation_enu_m"][:2]) < 0.05
    # Completeness misses what only one view saw (the survey edge) and the ground under the boxes.
    assert r["accuracy_0_5m"] > 0.95 and r["completeness_1m"] > 0.85, r
    assert r["chamfer_m"] < 0.4, r


def test_reference_without_crs_is_refused(tmp_path):
    site = _enu_site(tmp_path)
    ref = tmp_path / "nocrs.las"
    _write_las(ref, np.random.default_rng(0).uniform(-5, 5, (500, 3)), None)
    with pytest.raises(MeshError) as e:
        build(site, BuildOptions(voxel_m=0.3, reference=ref), Progress("text"))
    assert e.value.code == "unknown_crs" and "nocrs.las" in e.value.message


def test_reference_needs_a_georeferenced_site(tmp_path):
    site = write_site(tmp_path / "site", scene_mesh(), survey_cameras())
    with pytest.raises(MeshError) as e:
        build(site, BuildOptions(voxel_m=0.3, reference=tmp_path / "x.laz"), Progress("text"))
    assert e.value.code == "no_georeference"
