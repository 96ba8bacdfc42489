"""A small 3D Tiles reader (`swarmtwin import-site --tiles tileset.json`): 3D Tiles 1.0 (b3dm content) and 1.1
(glb content), with each tile's `transform` chained down the tree, the glTF's y-up turned to the tileset's z-up as
the specification says, and b3dm's `RTC_CENTER` (and a glTF's own `CESIUM_RTC` centre) added. Coordinates come out in ECEF (EPSG:4978), the tileset's frame.

Which tiles: with `refine: REPLACE`, a tile's content is taken when its `geometricError` is at most `max_error` (or
it has no children: without `max_error`, the finest level), and nothing below it; with `refine: ADD` every tile's
content down to that level. `region` (west, south, east, north in degrees) keeps only the triangles inside it, so a
part of a large tileset can be flown.
"""

import io
import json
import struct
from pathlib import Path

import numpy as np

from .errors import MeshError

# glTF is y-up; 3D Tiles z-up: (x, y, z) -> (x, -z, y).
Y_UP_TO_Z_UP = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=np.float64)


def _matrix(tile: dict) -> np.ndarray:
    t = tile.get("transform")
    if t is None:
        return np.eye(4)
    if len(t) != 16:
        raise ValueError(f"a tile's transform has {len(t)} numbers, not 16")
    return np.asarray(t, dtype=np.float64).reshape(4, 4).T  # column-major in the file


def read_b3dm(data: bytes, path: str):
    """A b3dm tile's glb and its RTC_CENTER (or zeros)."""
    if len(data) < 28 or data[:4] != b"b3dm":
        raise MeshError("bad_source", f"{path} is not a b3dm tile (no b3dm header)", "check the tileset", path)
    _, _, ft_json, ft_bin, bt_json, bt_bin = struct.unpack_from("<6I", data, 4)
    rtc = np.zeros(3)
    if ft_json:
        ft = json.loads(data[28:28 + ft_json].decode("utf-8").strip() or "{}")
        if "RTC_CENTER" in ft:
            rtc = np.asarray(ft["RTC_CENTER"], dtype=np.float64)
    start = 28 + ft_json + ft_bin + bt_json + bt_bin
    return data[start:], rtc


def gltf_rtc_center(data: bytes, path: str) -> np.ndarray | None:
    """The `CESIUM_RTC` extension's `center` of a glTF (binary, or JSON text): the ECEF point (EPSG:4978) its
    z-up positions are offsets from, as Cesium and older 3D Tiles exporters write it. None without the extension."""
    try:
        if data[:4] == b"glTF":
            length, kind = struct.unpack_from("<I4s", data, 12)
            if kind != b"JSON":
                return None
            doc = json.loads(data[20:20 + length].decode("utf-8"))
        else:
            doc = json.loads(data.decode("utf-8"))
    except (ValueError, struct.error, UnicodeDecodeError) as e:
        raise MeshError("bad_source", f"{path}: its glTF JSON cannot be read: {e}", "re-export the glTF", path) from e
    rtc = (doc.get("extensions") or {}).get("CESIUM_RTC")
    if rtc is None:
        return None
    c = np.asarray(rtc.get("center", []), dtype=np.float64)
    if c.shape != (3,) or not np.isfinite(c).all():
        raise MeshError("bad_source", f"{path}: its CESIUM_RTC center is not three numbers (ECEF metres)",
                        "repair the glTF's extensions.CESIUM_RTC.center", path)
    return c


def load_content(path: Path):
    """A tile's content as one trimesh in the tile's frame (z up), its texture kept."""
    import trimesh

    p = str(path)
    if not path.is_file():
        raise MeshError("missing_source", f"{path} is named by the tileset but does not exist",
                        "copy the whole tileset folder", p)
    data = path.read_bytes()
    rtc = np.zeros(3)
    if path.suffix.lower() == ".b3dm":
        data, rtc = read_b3dm(data, p)
    elif path.suffix.lower() != ".glb":
        raise MeshError("bad_source", f"{path}: only b3dm and glb tile content is read (not {path.suffix})",
                        "convert the tileset's content to glb", p)
    inner = gltf_rtc_center(data, p)  # a glTF's own RTC centre, added to the b3dm's
    if inner is not None:
        rtc = rtc + inner
    try:
        m = trimesh.load(io.BytesIO(data), file_type="glb", force="mesh", process=False)
    except Exception as e:
        raise MeshError("bad_source", f"cannot read the glTF in {path}: {e}", "check the tileset", p) from e
    if hasattr(m.visual, "material") and hasattr(m.visual.material, "to_simple"):
        m.visual.material = m.visual.material.to_simple()
    m.apply_transform(Y_UP_TO_Z_UP)
    m.apply_translation(rtc)
    return m


def select(tileset: Path, max_error: float | None):
    """The tiles to take: (content path, transform to ECEF), depth first."""
    p = str(tileset)
    try:
        ts = json.loads(tileset.read_text())
        root = ts["root"]
    except (OSError, ValueError, KeyError) as e:
        raise MeshError("bad_source", f"cannot read the tileset {tileset}: {e}",
                        "give a 3D Tiles tileset.json (with a root tile)", p) from e
    out = []

    def visit(tile: dict, parent: np.ndarray, base: Path, refine: str):
        m = parent @ _matrix(tile)
        refine = str(tile.get("refine", refine)).upper()
        content = tile.get("content") or {}
        uri = content.get("uri") or content.get("url")
        children = tile.get("children") or []
        # Fine enough: within --max-error, or (without one) the finest level, a leaf.
        fine_enough = not children or (max_error is not None and float(tile.get("geometricError", 0.0)) <= max_error)
        if uri and (fine_enough or refine == "ADD"):
            target = base / uri
            if target.suffix.lower() == ".json":  # an external tileset
                visit(json.loads(target.read_text())["root"], m, target.parent, refine)
            else:
                out.append((target, m))
        if not fine_enough:
            for c in children:
                visit(c, m, base, refine)

    try:
        visit(root, np.eye(4), tileset.parent, "REPLACE")
    except (ValueError, KeyError) as e:
        raise MeshError("bad_source", f"{tileset}: {e}", "check the tileset's tiles", p) from e
    if not out:
        raise MeshError("bad_source", f"{tileset} has no tile content to take", "check --max-error", p)
    return out


def ecef_to_lonlath(xyz: np.ndarray):
    """ECEF metres (EPSG:4978) -> WGS84 longitude, latitude (degrees) and ellipsoidal height (EPSG:4979)."""
    import pyproj

    t = pyproj.Transformer.from_crs("EPSG:4978", "EPSG:4979", always_xy=True)
    lon, lat, h = t.transform(xyz[:, 0], xyz[:, 1], xyz[:, 2])
    return np.asarray(lon), np.asarray(lat), np.asarray(h)


def read_tiles(tileset: Path, region, max_error, origin, max_points: int, seed: int, progress):
    """The selected tiles in the site's ENU frame: (samples, surface, origin). The origin defaults to the content's
    centre at its median ellipsoidal height."""
    import trimesh

    from .survey import Samples, lonlat_to_enu, sample_mesh

    p = str(tileset)
    if not tileset.is_file():
        raise MeshError("missing_source", f"{tileset} does not exist", "give the tileset.json of a 3D Tiles set", p)
    chosen = select(tileset, max_error)
    progress.step("tiles", "start", f"{len(chosen)} tiles", total=len(chosen))
    meshes = []
    for k, (path, m) in enumerate(chosen):
        mesh = load_content(path)
        mesh.apply_transform(m)
        lon, lat, h = ecef_to_lonlath(np.asarray(mesh.vertices))
        if region is not None:
            w, s_, e, n = region
            inside = (lon >= w) & (lon <= e) & (lat >= s_) & (lat <= n)
            keep = inside[mesh.faces].all(axis=1)
            if not keep.any():
                continue
            mesh.update_faces(keep)
            used = np.unique(mesh.faces)
            lon, lat, h = lon[used], lat[used], h[used]
            mesh.remove_unreferenced_vertices()
        meshes.append((path, mesh, lon, lat, h))
        progress.progress("tiles", k + 1, len(chosen))
    if not meshes:
        raise MeshError("bad_source", f"no tile of {tileset} has content inside --region {region}",
                        "widen --region (west,south,east,north in degrees)", p)
    all_lon = np.concatenate([x[2] for x in meshes])
    all_lat = np.concatenate([x[3] for x in meshes])
    all_h = np.concatenate([x[4] for x in meshes])
    if origin is None:
        origin = (float(0.5 * (all_lat.min() + all_lat.max())), float(0.5 * (all_lon.min() + all_lon.max())),
                  float(np.median(all_h)))
    area = sum(float(x[1].area) for x in meshes)
    total = int(min(max_points, max(100, area / 0.01)))
    pts, rgb, nrm, surf = [], [], [], []
    for k, (path, mesh, lon, lat, h) in enumerate(meshes):
        mesh.vertices = lonlat_to_enu(lon, lat, h, origin)
        n = max(1, int(round(total * float(mesh.area) / area)))
        a, b, c, _ = sample_mesh(mesh, n, seed + k, str(path), progress)
        pts.append(a)
        rgb.append(b)
        nrm.append(c)
        surf.append(trimesh.Trimesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), process=False))
    pts = np.concatenate(pts)
    info = {"path": p, "tiles": len(meshes), "tiles_selected": len(chosen), "max_error": max_error,
            "region": list(region) if region is not None else None, "area_m2": area, "samples": int(len(pts)),
            "coordinates": "ECEF (EPSG:4978) through each tile's transform"}
    samples = Samples(pts, np.concatenate(rgb), np.concatenate(nrm).astype(np.float32),
                      np.full(len(pts), np.sqrt(area / len(pts)), dtype=np.float32), None, "tiles", info)
    return samples, trimesh.util.concatenate(surf), origin
