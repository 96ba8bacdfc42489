"""Synthetic survey products of known geometry, for the tests (written in code, never downloaded): a 40 m square of
ground at 150 m in UTM zone 15N (EPSG:32615, near the brighton survey) with a 6 x 6 x 4 m box on it, as a LAS cloud
and as a GeoTIFF DEM (sloping 10 % up to the east) with an orthophoto."""

from pathlib import Path

import numpy as np

CRS = "EPSG:32615"
E0, N0, Z0 = 565_000.0, 5_187_000.0, 150.0
SIZE = 40.0
BOX = ((2.0, 1.0), (8.0, 7.0), 4.0)  # (east, north) min, max about (E0, N0); height
GROUND_RGB = (60, 160, 70)
BOX_RGB = (220, 40, 30)


def _in_box(de: np.ndarray, dn: np.ndarray) -> np.ndarray:
    (e0, n0), (e1, n1), _ = BOX
    return (de >= e0) & (de <= e1) & (dn >= n0) & (dn <= n1)


def write_las(path: Path, step: float = 0.25, with_crs: bool = True, rgb: bool = True, empty: bool = False,
              half: float = SIZE / 2, dz: float = 0.0) -> Path:
    """The ground and the box's top as a LAS 1.4 cloud, every `step` metres, over the square of half side `half`
    about (E0, N0), all of it `dz` higher (a datum offset)."""
    import laspy
    import pyproj

    g = np.arange(-half, half + 1e-9, step)
    de, dn = (a.ravel() for a in np.meshgrid(g, g, indexing="ij"))
    top = _in_box(de, dn)
    z = np.where(top, Z0 + BOX[2], Z0) + dz
    if empty:
        de, dn, z, top = de[:0], dn[:0], z[:0], top[:0]
    header = laspy.LasHeader(point_format=7 if rgb else 6, version="1.4")
    header.offsets = [E0, N0, Z0]
    header.scales = [0.001, 0.001, 0.001]
    if with_crs:
        header.add_crs(pyproj.CRS.from_user_input(CRS))
    las = laspy.LasData(header)
    las.x, las.y, las.z = E0 + de, N0 + dn, z
    if rgb:
        col = np.where(top[:, None], BOX_RGB, GROUND_RGB).astype(np.uint16) * 256
        las.red, las.green, las.blue = col[:, 0], col[:, 1], col[:, 2]
    las.write(str(path))
    return path


def dem_height(de: np.ndarray, dn: np.ndarray) -> np.ndarray:
    """The DEM's surface: a 10 % slope up to the east, with the box on it."""
    return Z0 + 0.1 * de + np.where(_in_box(de, dn), BOX[2], 0.0)


def write_dem(dem: Path, ortho: Path | None = None, res: float = 0.5, nodata_corner: bool = True) -> Path:
    """The sloping ground and the box as a float32 GeoTIFF (north up, pixel centres on the grid), a nodata corner;
    with `ortho`, an RGB GeoTIFF at half the pixel size: the box red, the ground green."""
    import rasterio
    from rasterio.transform import from_origin

    n = int(SIZE / res)
    centres = -SIZE / 2 + (np.arange(n) + 0.5) * res
    de, dn = np.meshgrid(centres, centres[::-1])  # rows run north to south
    z = dem_height(de, dn).astype(np.float32)
    if nodata_corner:
        z[:4, :4] = -9999.0
    t = from_origin(E0 - SIZE / 2, N0 + SIZE / 2, res, res)
    with rasterio.open(dem, "w", driver="GTiff", width=n, height=n, count=1, dtype="float32", crs=CRS,
                       transform=t, nodata=-9999.0) as f:
        f.write(z, 1)
    if ortho is not None:
        m = 2 * n
        c = -SIZE / 2 + (np.arange(m) + 0.5) * res / 2
        oe, on = np.meshgrid(c, c[::-1])
        rgb = np.where(_in_box(oe, on)[None], np.array(BOX_RGB)[:, None, None],
                       np.array(GROUND_RGB)[:, None, None]).astype(np.uint8)
        with rasterio.open(ortho, "w", driver="GTiff", width=m, height=m, count=3, dtype="uint8", crs=CRS,
                           transform=from_origin(E0 - SIZE / 2, N0 + SIZE / 2, res / 2, res / 2)) as f:
            f.write(rgb)
    return dem


def textured_scene():
    """The ground square and the box (top and sides) in local metres, x east, y north, z up, about the square's
    centre; textured from a 16 x 4 image: the ground's UVs on its green left half, the box's on its red right half."""
    import trimesh
    from PIL import Image

    h, k = SIZE / 2, 20  # the ground as 20 x 20 squares of 2 m (a tileset's region crops whole triangles)
    g = np.linspace(-h, h, k + 1)
    gx, gy = np.meshgrid(g, g, indexing="ij")
    verts = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)])
    idx = np.arange(gx.size).reshape(k + 1, k + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    ground = trimesh.Trimesh(verts, np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])]),
                             process=False)
    (e0, n0), (e1, n1), top = BOX
    box = trimesh.creation.box(bounds=[[e0, n0, 0.0], [e1, n1, top]])
    box.update_faces(box.face_normals[:, 2] > -0.5)  # no bottom face
    box.remove_unreferenced_vertices()
    m = trimesh.util.concatenate([ground, box])
    uv = np.vstack([np.full((len(ground.vertices), 2), (0.25, 0.5)), np.full((len(box.vertices), 2), (0.75, 0.5))])
    img = Image.fromarray(np.repeat(np.array([[GROUND_RGB] * 8 + [BOX_RGB] * 8], dtype=np.uint8), 4, axis=0))
    m.visual = trimesh.visual.TextureVisuals(uv=uv, image=img)
    return m


def write_mesh(path: Path) -> Path:
    """The textured scene as OBJ (+ MTL and PNG beside it) or GLB (y up, as glTF has it), by `path`'s suffix."""
    m = textured_scene()
    if path.suffix == ".glb":
        m.apply_transform(np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]], dtype=np.float64))
    m.export(path)
    return path


GROUND_FACES = 800  # of `textured_scene`; the box's 10 follow
TILES_ORIGIN = (46.8426, -91.994, 150.0)  # lat, lon, ellipsoidal height of the tileset's local frame


def enu_to_ecef(lat: float, lon: float, h: float) -> np.ndarray:
    """The 4 x 4 transform from ENU metres about (lat, lon, h) to ECEF (the WGS84 ellipsoid)."""
    import pyproj

    x, y, z = pyproj.Transformer.from_crs("EPSG:4979", "EPSG:4978", always_xy=True).transform(lon, lat, h)
    phi, lam = np.radians(lat), np.radians(lon)
    e = [-np.sin(lam), np.cos(lam), 0.0]
    n = [-np.sin(phi) * np.cos(lam), -np.sin(phi) * np.sin(lam), np.cos(phi)]
    u = [np.cos(phi) * np.cos(lam), np.cos(phi) * np.sin(lam), np.sin(phi)]
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = e, n, u, (x, y, z)
    return m


def _glb(m) -> bytes:
    """A z-up mesh as glTF binary, y up as glTF has it."""
    m = m.copy()
    m.apply_transform(np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]], dtype=np.float64))
    return m.export(file_type="glb")


def _b3dm(glb: bytes, rtc) -> bytes:
    import json
    import struct

    ft = json.dumps({"BATCH_LENGTH": 0, "RTC_CENTER": list(rtc)}).encode()
    ft += b" " * (-(28 + len(ft)) % 8)
    return b"b3dm" + struct.pack("<6I", 1, 28 + len(ft) + len(glb), len(ft), 0, 0, 0) + ft + glb


def write_rtc_glb(path: Path) -> Path:
    """The textured scene as one glb georeferenced by the `CESIUM_RTC` extension: drawn in ENU about `TILES_ORIGIN`,
    its vertices taken to ECEF, stored as offsets from the ECEF point of that origin (the extension's `center`),
    y up as glTF has it."""
    import json
    import struct

    m = textured_scene()
    to_ecef = enu_to_ecef(*TILES_ORIGIN)
    centre = to_ecef[:3, 3].copy()
    offsets = to_ecef.copy()
    offsets[:3, 3] = 0.0  # the rotation to ECEF axes; the translation is the extension's centre
    m.apply_transform(offsets)
    glb = _glb(m)
    length, _ = struct.unpack_from("<I4s", glb, 12)
    doc = json.loads(glb[20:20 + length])
    doc.setdefault("extensions", {})["CESIUM_RTC"] = {"center": centre.tolist()}
    doc.setdefault("extensionsUsed", []).append("CESIUM_RTC")
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    rest = glb[20 + length:]
    body = struct.pack("<I4s", len(text), b"JSON") + text + rest
    path.write_bytes(b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body)
    return path


def write_tileset(folder: Path) -> Path:
    """The textured scene as a 3D Tiles tileset about `TILES_ORIGIN`: a root (geometric error 10) whose content is
    the bare ground (glb, 3D Tiles 1.1) and, to REPLACE it, two leaves (error 0): the ground (glb) and the box
    (b3dm, 3D Tiles 1.0, its vertices about its centre and RTC_CENTER at the centre)."""
    import json

    import trimesh

    folder.mkdir(parents=True, exist_ok=True)
    scene = textured_scene()
    ground = scene.submesh([np.arange(GROUND_FACES)], append=True)
    box = scene.submesh([np.arange(GROUND_FACES, len(scene.faces))], append=True)
    (e0, n0), (e1, n1), _ = BOX
    centre = (0.5 * (e0 + e1), 0.5 * (n0 + n1), 0.0)
    box.apply_translation([-c for c in centre])
    (folder / "ground.glb").write_bytes(_glb(ground))
    (folder / "coarse.glb").write_bytes(_glb(ground))
    (folder / "box.b3dm").write_bytes(_b3dm(_glb(box), centre))
    sphere = {"sphere": [0, 0, 0, 30]}
    ts = {"asset": {"version": "1.1"}, "geometricError": 50,
          "root": {"transform": enu_to_ecef(*TILES_ORIGIN).T.ravel().tolist(), "boundingVolume": sphere,
                   "geometricError": 10, "refine": "REPLACE", "content": {"uri": "coarse.glb"},
                   "children": [{"boundingVolume": sphere, "geometricError": 0, "content": {"uri": "ground.glb"}},
                                {"boundingVolume": sphere, "geometricError": 0, "content": {"uri": "box.b3dm"}}]}}
    path = folder / "tileset.json"
    path.write_text(json.dumps(ts))
    assert trimesh  # the meshes above are trimesh's
    return path


def write_georeferenced_obj(folder: Path, enu_origin: tuple[float, float] | None = None) -> Path:
    """The textured scene as a photogrammetry export: OBJ vertices as offsets, and `metadata.xml` beside it (the
    ContextCapture convention) naming the SRS and the offsets' origin: EPSG:32615 at (E0, N0, Z0), or with
    `enu_origin` (lat, lon) an `ENU:lat,lon` SRS with the origin at height Z0."""
    folder.mkdir(parents=True, exist_ok=True)
    path = write_mesh(folder / "scene.obj")
    if enu_origin is None:
        srs, origin = CRS, f"{E0},{N0},{Z0}"
    else:
        srs, origin = f"ENU:{enu_origin[0]},{enu_origin[1]}", f"0,0,{Z0}"
    (folder / "metadata.xml").write_text(f"<?xml version='1.0'?>\n<ModelMetadata version=\"1\">\n  <SRS>{srs}</SRS>\n"
                                         f"  <SRSOrigin>{origin}</SRSOrigin>\n</ModelMetadata>\n")
    return path
