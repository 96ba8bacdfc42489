"""Sites from survey products: the synthetic LAS cloud and DEM of `site_mesh.fixtures` through `import_site`, the
frame checked against distances that the CRS fixes, and every bad input's error."""

import json

import numpy as np
import pytest
import trimesh

from drone_sfm.progress import Progress
from site_mesh import fixtures as fx
from site_mesh.errors import MeshError
from site_mesh.survey import ImportOptions, import_site, lonlat_to_enu


def read_samples(path):
    header, body = path.read_bytes().split(b"end_header\n", 1)
    assert b"property float spacing" in header
    dt = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1"),
                   ("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4"), ("spacing", "<f4"), ("opacity", "<f4")])
    return np.frombuffer(body, dtype=dt)


def box_centre_enu(report):
    """Where the box's centre should land in ENU, through pyproj and the ENU formula independently of the import."""
    import pyproj

    (e0, n0), (e1, n1), _ = fx.BOX
    t = pyproj.Transformer.from_crs(fx.CRS, "EPSG:4326", always_xy=True)
    lon, lat = t.transform(fx.E0 + 0.5 * (e0 + e1), fx.N0 + 0.5 * (n0 + n1))
    f = report["frame"]
    return lonlat_to_enu(np.array([lon]), np.array([lat]), np.array([fx.Z0]),
                         (f["origin_lat"], f["origin_lon"], f["origin_alt"]))[0]


def test_a_cloud_comes_back_as_its_ground_and_box(tmp_path):
    las = fx.write_las(tmp_path / "cloud.las")
    report = json.loads(import_site(tmp_path / "site", ImportOptions(pointcloud=las), Progress("text")).read_text())
    assert report["source"]["crs"] == "EPSG:32615" and "no vertical component" in report["source"]["vertical"]
    # The origin: the cloud's centre at its median height (the ground).
    assert report["frame"]["origin_alt"] == pytest.approx(fx.Z0)
    s = read_samples(tmp_path / "site/import/samples.ply")
    assert len(s) == report["samples"] == 161 * 161
    xyz = np.column_stack([s["x"], s["y"], s["z"]])
    # The UTM square's east edge in ENU: 40 m long (UTM's scale factor here is within 4e-4 of 1), and turned from
    # east by the meridian convergence, atan(tan(lon - lon_0) sin(lat)) with zone 15's lon_0 = -93 degrees:
    # "UTM minus an offset" would miss both.
    f = report["frame"]
    edge = xyz[160 * 161] - xyz[0]  # from (-20, -20) to (+20, -20) about (E0, N0)
    assert np.linalg.norm(edge[:2]) == pytest.approx(fx.SIZE, rel=1e-3)
    gamma = np.degrees(np.arctan(np.tan(np.radians(f["origin_lon"] + 93.0)) * np.sin(np.radians(f["origin_lat"]))))
    assert np.degrees(np.arctan2(edge[1], edge[0])) == pytest.approx(-gamma, abs=0.01)
    red = s["red"] > 200
    assert red.sum() == 25 * 25 and np.all(s["green"][red] == fx.BOX_RGB[1])
    # The box's top, 4 m up, where pyproj and the ENU formula put it.
    c = box_centre_enu(report)
    top = xyz[red]
    assert np.allclose(top[:, :2].mean(axis=0), c[:2], atol=0.02)
    assert np.allclose(top[:, 2], fx.BOX[2], atol=0.01)
    m = trimesh.load(tmp_path / "site/import/surface.ply")
    v = np.asarray(m.vertices)
    near = lambda p: v[np.linalg.norm(v[:, :2] - p, axis=1) < 1.0][:, 2]
    assert np.allclose(near(c[:2]), 4.0, atol=0.01), "the box's top"
    assert np.allclose(near(c[:2] - [8.0, 0.0]), 0.0, atol=0.01), "the ground beside it"
    assert np.all(m.face_normals[:, 2] > -1e-6), "the surface faces up"


def test_a_dem_with_an_orthophoto_gives_flat_coloured_samples(tmp_path):
    dem = fx.write_dem(tmp_path / "dem.tif", tmp_path / "ortho.tif")
    report = json.loads(import_site(tmp_path / "site", ImportOptions(dem=dem, ortho=tmp_path / "ortho.tif"),
                                    Progress("text")).read_text())
    s = read_samples(tmp_path / "site/import/samples.ply")
    assert len(s) == 80 * 80 - 16, "the nodata corner is left out"
    assert np.allclose(s["spacing"], 0.5)
    red = s["red"] > 200
    assert 140 <= red.sum() <= 150  # 12 x 12 box cells, give or take the edges
    # Normals: the 10 % slope east, away from the box's edges.
    n = np.column_stack([s["nx"], s["ny"], s["nz"]])[~red]
    mid = np.median(n, axis=0)
    assert mid == pytest.approx(np.array([-0.1, 0.0, 1.0]) / np.sqrt(1.01), abs=1e-3)
    # Heights: the slope through the ENU frame.
    x, z = s["x"][~red], s["z"][~red]
    slope = np.polyfit(x, z, 1)[0]
    assert slope == pytest.approx(0.1, abs=2e-3)
    assert report["source"]["kind"] == "dem" and report["source"]["ortho"].endswith("ortho.tif")


def test_a_cloud_without_a_crs_needs_one(tmp_path):
    las = fx.write_las(tmp_path / "nocrs.las", with_crs=False)
    with pytest.raises(MeshError) as e:
        import_site(tmp_path / "site", ImportOptions(pointcloud=las), Progress("text"))
    assert e.value.code == "unknown_crs" and "--crs" in e.value.hint
    report = json.loads(import_site(tmp_path / "site", ImportOptions(pointcloud=las, crs="EPSG:32615"),
                                    Progress("text")).read_text())
    assert report["source"]["crs"] == "EPSG:32615"


@pytest.mark.parametrize("case", ["empty", "garbage", "missing", "both", "none", "bad_crs", "bad_cell", "wrong_crs"])
def test_bad_input_names_the_file_and_the_fix(tmp_path, case):
    las = fx.write_las(tmp_path / "cloud.las")
    opts = {
        "empty": lambda: ImportOptions(pointcloud=fx.write_las(tmp_path / "empty.las", empty=True)),
        "garbage": lambda: ImportOptions(pointcloud=_garbage(tmp_path / "bad.las")),
        "missing": lambda: ImportOptions(pointcloud=tmp_path / "nope.las"),
        "both": lambda: ImportOptions(pointcloud=las, dem=tmp_path / "d.tif"),
        "none": lambda: ImportOptions(),
        "bad_crs": lambda: ImportOptions(pointcloud=las, crs="EPSG:nonsense"),
        "bad_cell": lambda: ImportOptions(pointcloud=las, cell_m=0.0),
        # Geographic degrees read as if UTM metres: the numbers do not transform.
        "wrong_crs": lambda: ImportOptions(pointcloud=las, crs="EPSG:4326"),
    }[case]()
    with pytest.raises(MeshError) as e:
        import_site(tmp_path / "site", opts, Progress("text"))
    assert e.value.hint, e.value
    if case in ("empty", "garbage", "missing", "bad_crs", "wrong_crs"):
        assert str(opts.pointcloud) in str(e.value) or e.value.path == str(opts.pointcloud)
    assert not (tmp_path / "site/import/survey.json").exists(), "nothing that looks finished"


def _garbage(path):
    path.write_bytes(b"LASF" + b"\0" * 50)
    return path


@pytest.mark.parametrize("suffix", [".obj", ".glb"])
def test_a_textured_mesh_comes_back_with_its_colours_and_walls(tmp_path, suffix):
    mesh = fx.write_mesh(tmp_path / f"scene{suffix}")
    origin = (46.8, -92.0, 150.0)
    report = json.loads(import_site(tmp_path / "site", ImportOptions(mesh=mesh, origin=origin),
                                    Progress("text")).read_text())
    assert report["source"]["up"] == ("y" if suffix == ".glb" else "z")
    assert report["source"]["colour"] == "texture" and report["source"]["crs"] == "local"
    assert report["frame"]["origin_alt"] == 150.0
    s = read_samples(tmp_path / "site/import/samples.ply")
    xyz = np.column_stack([s["x"], s["y"], s["z"]])
    red = s["red"] > 200
    # The box's top and four walls are 132 of the 1,732 m² sampled.
    assert red.mean() == pytest.approx(132 / 1732, abs=0.01)
    (e0, n0), (e1, n1), top = fx.BOX
    assert np.all((xyz[red, 0] >= e0 - 1e-3) & (xyz[red, 0] <= e1 + 1e-3) & (xyz[red, 2] <= top + 1e-3))
    assert np.allclose(xyz[~red, 2], 0.0, atol=1e-4), "the ground, z up"
    n = np.column_stack([s["nx"], s["ny"], s["nz"]])
    walls = red & (np.abs(n[:, 2]) < 0.1)
    assert 0.6 < walls.sum() / red.sum() < 0.85, "walls are sampled with their sideways normals (96 of 132 m²)"
    # The collision surface is the mesh itself, walls and all.
    m = trimesh.load(tmp_path / "site/import/surface.ply")
    assert len(m.faces) == fx.GROUND_FACES + 10
    assert np.allclose(m.bounds, [[-20, -20, 0], [20, 20, 4]], atol=1e-4)


def test_a_mesh_needs_a_georeference(tmp_path):
    mesh = fx.write_mesh(tmp_path / "scene.obj")
    with pytest.raises(MeshError) as e:
        import_site(tmp_path / "site", ImportOptions(mesh=mesh), Progress("text"))
    assert e.value.code == "no_georeference" and "--origin" in e.value.hint and "--crs" in e.value.hint


def test_a_tileset_comes_back_where_its_transforms_put_it(tmp_path):
    ts = fx.write_tileset(tmp_path / "tiles")
    report = json.loads(import_site(tmp_path / "site", ImportOptions(tiles=ts, origin=fx.TILES_ORIGIN),
                                    Progress("text")).read_text())
    assert report["source"]["tiles"] == 2, "the two leaves replace the root"
    s = read_samples(tmp_path / "site/import/samples.ply")
    xyz = np.column_stack([s["x"], s["y"], s["z"]])
    red = s["red"] > 200
    (e0, n0), (e1, n1), top = fx.BOX
    # The b3dm's RTC_CENTER and the root's ENU -> ECEF transform put the box back where it was drawn.
    assert xyz[red, 0].min() == pytest.approx(e0, abs=0.05) and xyz[red, 0].max() == pytest.approx(e1, abs=0.05)
    assert xyz[red, 1].min() == pytest.approx(n0, abs=0.05) and xyz[red, 1].max() == pytest.approx(n1, abs=0.05)
    assert xyz[red, 2].max() == pytest.approx(top, abs=0.01)
    assert np.abs(xyz[~red, 2]).max() < 0.01, "the ground, flat in ENU"
    # Coarser: the root's bare ground only.
    coarse = json.loads(import_site(tmp_path / "coarse", ImportOptions(tiles=ts, origin=fx.TILES_ORIGIN,
                                                                       max_error=20.0),
                                    Progress("text")).read_text())
    assert coarse["source"]["tiles"] == 1
    assert not (read_samples(tmp_path / "coarse/import/samples.ply")["red"] > 200).any()
    # A region west of the box's west wall: no box.
    lat, lon, _ = fx.TILES_ORIGIN
    east = lon + 1.5 / (111_320 * np.cos(np.radians(lat)))  # 1.5 m east of the origin
    part = json.loads(import_site(tmp_path / "part", ImportOptions(tiles=ts, origin=fx.TILES_ORIGIN,
                                                                   region=(lon - 0.001, lat - 0.001, east, lat + 0.001)),
                                  Progress("text")).read_text())
    p = read_samples(tmp_path / "part/import/samples.ply")
    assert not (p["red"] > 200).any() and p["x"].max() <= 1.5 + 1e-3
    assert part["source"]["region"][2] == pytest.approx(east)


def test_a_surround_must_cover_the_site_it_goes_around(tmp_path):
    # An inner "site": its frame and a collision mesh 1 km east of the surround.
    inner = tmp_path / "inner"
    inner.mkdir()
    (inner / "site.toml").write_text('[frame]\ntype = "enu"\norigin_lat = 46.8\norigin_lon = -92.0\n'
                                     'origin_alt = 150.0\n[files]\ncollision_mesh = "collision.ply"\n')
    trimesh.creation.box(bounds=[[1000, 0, 0], [1010, 10, 1]]).export(inner / "collision.ply")
    las = fx.write_las(tmp_path / "cloud.las")
    with pytest.raises(MeshError) as e:
        import_site(tmp_path / "site", ImportOptions(pointcloud=las, around=inner), Progress("text"))
    assert "too little" in str(e.value) and "contains the site" in e.value.hint
    (inner / "site.toml").write_text('[frame]\ntype = "arbitrary"\n[files]\ncollision_mesh = "collision.ply"\n')
    with pytest.raises(MeshError) as e:
        import_site(tmp_path / "site", ImportOptions(pointcloud=las, around=inner), Progress("text"))
    assert e.value.code == "no_georeference"


@pytest.mark.parametrize("srs", ["epsg", "enu"])
def test_a_mesh_reads_its_georeference_from_metadata_xml(tmp_path, srs):
    import pyproj

    lon, lat = pyproj.Transformer.from_crs(fx.CRS, "EPSG:4326", always_xy=True).transform(fx.E0, fx.N0)
    mesh = fx.write_georeferenced_obj(tmp_path / "export", None if srs == "epsg" else (lat, lon))
    report = json.loads(import_site(tmp_path / "site", ImportOptions(mesh=mesh), Progress("text")).read_text())
    assert report["source"]["georeference"].endswith("metadata.xml")
    s = read_samples(tmp_path / "site/import/samples.ply")
    red = s["red"] > 200
    top = np.column_stack([s["x"], s["y"], s["z"]])[red]
    # Where the cloud fixture's box lands through the same CRS (or, in ENU, where it was drawn).
    c = box_centre_enu(report) if srs == "epsg" else np.array([5.0, 4.0, 0.0])
    assert np.allclose(top[:, :2].mean(axis=0), c[:2], atol=0.1)
    assert top[:, 2].max() == pytest.approx(fx.BOX[2], abs=0.01)


def test_a_gltf_reads_its_georeference_from_cesium_rtc(tmp_path):
    glb = fx.write_rtc_glb(tmp_path / "scene.glb")
    (e0, n0), (e1, n1), top = fx.BOX
    # About the origin it was drawn at, the box comes back where it was drawn.
    at = json.loads(import_site(tmp_path / "site", ImportOptions(mesh=glb, origin=fx.TILES_ORIGIN),
                                Progress("text")).read_text())
    assert at["source"]["georeference"].startswith("the glTF's CESIUM_RTC")
    s = read_samples(tmp_path / "site/import/samples.ply")
    xyz = np.column_stack([s["x"], s["y"], s["z"]])
    red = s["red"] > 200
    assert xyz[red, 0].min() == pytest.approx(e0, abs=0.05) and xyz[red, 0].max() == pytest.approx(e1, abs=0.05)
    assert xyz[red, 1].min() == pytest.approx(n0, abs=0.05) and xyz[red, 1].max() == pytest.approx(n1, abs=0.05)
    assert xyz[red, 2].max() == pytest.approx(top, abs=0.01)
    assert np.abs(xyz[~red, 2]).max() < 0.01, "the ground, flat in ENU"
    # Without --origin: the frame is the content's centre at its median height, which is where it was drawn.
    own = json.loads(import_site(tmp_path / "own", ImportOptions(mesh=glb), Progress("text")).read_text())
    lat, lon, h = fx.TILES_ORIGIN
    f = own["frame"]
    assert f["origin_lat"] == pytest.approx(lat, abs=1e-7) and f["origin_lon"] == pytest.approx(lon, abs=1e-7)
    assert f["origin_alt"] == pytest.approx(h, abs=0.01)
