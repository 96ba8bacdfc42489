"""Sites from survey products (`swarmtwin import-site`): a LAS/LAZ point cloud, a GeoTIFF elevation model with an
optional orthophoto draped on it, or a textured mesh (OBJ, glTF, PLY), placed in a local metric ENU frame through
their CRS.

Every coordinate goes source CRS -> WGS84 longitude/latitude (pyproj) -> local ENU about the site's origin
(pycolmap's `ellipsoid_to_enu`, the formula the photo georeference uses), never "UTM minus an offset". Heights are
the source's z as given: a CRS without a vertical component carries no datum to convert, so the import says so in
its report and the origin's altitude is the source's own median height.

Outputs, in SITE/import/ (each written under a temporary name, then renamed):
- `samples.ply`: the surface samples in ENU: x y z (float), red green blue (uchar), nx ny nz (float; zero for a
  cloud, whose points have no orientation), `spacing` (float, the sample's footprint edge, metres) and `opacity`
  (float 0..1, a multiplier: below 1 across the seam of a composite site);
- `surface.ply` / `surface.glb`: the collision surface, a 2.5-D grid mesh over the samples' top surface;
- `survey.json`: the frame, the source, the counts.
"""

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import MeshError
from .georef import read_metadata_xml
from .pipeline import _atomic


@dataclass
class ImportOptions:
    pointcloud: Path | None = None
    dem: Path | None = None
    mesh: Path | None = None
    up: str | None = None
    tiles: Path | None = None
    region: tuple[float, float, float, float] | None = None
    max_error: float | None = None
    around: Path | None = None
    blend_m: float = 3.0
    ortho: Path | None = None
    crs: str | None = None
    origin: tuple[float, float, float] | None = None
    cell_m: float = 0.5
    max_points: int = 50_000
    max_triangles: int = 200_000
    fill_m: float = 2.0
    seed: int = 0

    def validate(self) -> None:
        if sum(x is not None for x in (self.pointcloud, self.dem, self.mesh, self.tiles)) != 1:
            raise MeshError("bad_option", "give one source: --pointcloud FILE.las|.laz, --dem FILE.tif, --mesh "
                            "FILE.obj|.glb|.gltf|.ply or --tiles tileset.json",
                            "e.g. swarmtwin import-site --pointcloud model.laz -o SITE")
        if (self.region is not None or self.max_error is not None) and self.tiles is None:
            raise MeshError("bad_option", "--region and --max-error choose the tiles of a --tiles tileset",
                            "drop them, or give --tiles")
        if self.region is not None:
            w, s_, e, n = self.region
            if not (-180 <= w < e <= 180 and -90 <= s_ < n <= 90):
                raise MeshError("bad_option", f"--region {self.region}: give west,south,east,north in degrees with "
                                "west < east and south < north", "e.g. --region -92.0,46.84,-91.99,46.85")
        if self.around is not None and self.origin is not None:
            raise MeshError("bad_option", "--around puts the surround in the inner site's frame; --origin would "
                            "move it", "drop --origin")
        if not (np.isfinite(self.blend_m) and self.blend_m >= 0):
            raise MeshError("bad_option", f"--blend-m {self.blend_m} must be a length >= 0", "e.g. 3")
        if self.max_error is not None and not (np.isfinite(self.max_error) and self.max_error > 0):
            raise MeshError("bad_option", f"--max-error {self.max_error} must be a positive length (m)",
                            "e.g. --max-error 1")
        if self.up not in (None, "y", "z"):
            raise MeshError("bad_option", f"--up {self.up!r}: a mesh's up axis is y or z", "e.g. --up z")
        if self.up is not None and self.mesh is None:
            raise MeshError("bad_option", "--up is the up axis of a --mesh", "drop it, or give --mesh")
        if self.ortho is not None and self.dem is None:
            raise MeshError("bad_option", "--ortho drapes imagery on a --dem", "add --dem FILE.tif", str(self.ortho))
        for name in ("cell_m", "fill_m"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise MeshError("bad_option", f"--{name.replace('_', '-')} {v} must be a positive length",
                                "e.g. 0.5")
        if self.max_points < 100:
            raise MeshError("bad_option", f"--max-points {self.max_points} is below 100", "default 1000000")
        if self.max_triangles < 100:
            raise MeshError("bad_option", f"--max-triangles {self.max_triangles} is below 100", "default 200000")


def parse_crs(text: str, path: str):
    import pyproj

    try:
        return pyproj.CRS.from_user_input(text)
    except pyproj.exceptions.CRSError as e:
        raise MeshError("unknown_crs", f"--crs {text!r} is not a coordinate reference system: {e}",
                        "give one like EPSG:32615", path) from e


def crs_to_lonlat(xy: np.ndarray, crs, path: str) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal coordinates in `crs` -> WGS84 longitude, latitude (degrees)."""
    import pyproj

    try:
        t = pyproj.Transformer.from_crs(crs, pyproj.CRS.from_epsg(4326), always_xy=True)
    except pyproj.exceptions.CRSError as e:
        raise MeshError("unknown_crs", f"{path}: cannot transform its CRS ({crs.name}) to WGS84: {e}",
                        "reproject the source to a standard CRS first", path) from e
    lon, lat = t.transform(xy[:, 0], xy[:, 1])
    lon, lat = np.asarray(lon, dtype=np.float64), np.asarray(lat, dtype=np.float64)
    ok = np.isfinite(lon) & np.isfinite(lat) & (np.abs(lat) <= 90.0) & (np.abs(lon) <= 180.0)
    if not ok.all():
        raise MeshError("unknown_crs", f"{path}: its coordinates do not transform from {crs.name} to WGS84 "
                        "(wrong CRS for these numbers?)", "check the CRS, or give the right one with --crs", path)
    return lon, lat


def lonlat_to_enu(lon: np.ndarray, lat: np.ndarray, h: np.ndarray, origin) -> np.ndarray:
    """WGS84 longitude, latitude and height -> ENU metres about `origin` (lat, lon, alt)."""
    import pycolmap

    lla = np.column_stack([lat, lon, h])
    enu = pycolmap.GPSTransform(pycolmap.GPSTransformEllipsoid.WGS84).ellipsoid_to_enu(
        lla, float(origin[0]), float(origin[1]), float(origin[2]))
    return np.asarray(enu, dtype=np.float64)


def to_enu(xyz: np.ndarray, crs, frame: dict, path: str) -> np.ndarray:
    """Points in `crs` (x, y horizontal, z height) -> the site's ENU frame (`frame` as in site.toml)."""
    lon, lat = crs_to_lonlat(xyz[:, :2], crs, path)
    return lonlat_to_enu(lon, lat, xyz[:, 2], (frame["origin_lat"], frame["origin_lon"], frame["origin_alt"]))


def _vertical_note(crs) -> str:
    if crs.is_compound or any(a.direction == "up" for a in crs.axis_info):
        return f"z in the source's vertical reference ({crs.name}), taken as height above the ellipsoid"
    return (f"{crs.name} has no vertical component: z is taken as height above the WGS84 ellipsoid as given "
            "(no geoid applied)")


def _crs_fields(crs) -> dict:
    if crs is None:
        return {"crs": "local", "crs_name": "local metres east, north and up of the origin",
                "vertical": "z is metres up from the origin's altitude"}
    return {"crs": crs.to_string(), "crs_name": crs.name, "vertical": _vertical_note(crs)}


@dataclass
class Samples:
    """Surface samples in the source CRS (before the frame is chosen)."""
    xyz: np.ndarray          # (n, 3) float64, source CRS
    rgb: np.ndarray          # (n, 3) uint8
    normals: np.ndarray      # (n, 3) float32, ENU (zero: unknown)
    spacing: np.ndarray      # (n,) float32, metres
    crs: object
    kind: str
    source: dict
    opacity: np.ndarray | None = None  # (n,) float32 multiplier in 0..1 (the seam's blend); None: 1

    def subset(self, idx: np.ndarray, **changes) -> "Samples":
        """The samples at `idx` (indices or a mask), with `changes` to other fields."""
        fields = {"xyz": self.xyz[idx], "rgb": self.rgb[idx], "normals": self.normals[idx],
                  "spacing": self.spacing[idx], "crs": self.crs, "kind": self.kind, "source": self.source,
                  "opacity": None if self.opacity is None else self.opacity[idx]}
        return Samples(**{**fields, **changes})


def read_pointcloud(path: Path, crs_text: str | None, max_points: int, seed: int, progress) -> Samples:
    import laspy

    p = str(path)
    if not path.is_file():
        raise MeshError("missing_source", f"{path} does not exist", "give the path of a .las or .laz file", p)
    try:
        las = laspy.read(p)
    except Exception as e:  # laspy raises several types for bad files
        raise MeshError("bad_source", f"cannot read the point cloud {path}: {e}",
                        "give a .las/.laz file (laspy with the lazrs backend reads both)", p) from e
    n = len(las.points)
    if n == 0:
        raise MeshError("bad_source", f"{path} has no points", "give a non-empty cloud", p)
    crs = parse_crs(crs_text, p) if crs_text else las.header.parse_crs()
    if crs is None:
        raise MeshError("unknown_crs", f"{path} carries no coordinate reference system (no WKT/GeoTIFF VLR)",
                        "give it with --crs EPSG:n, or write it into the file", p)
    xyz = np.column_stack([np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)]).astype(np.float64)
    finite = np.isfinite(xyz).all(axis=1)
    names = set(las.point_format.dimension_names)
    has_rgb = {"red", "green", "blue"} <= names
    if has_rgb:
        rgb16 = np.column_stack([np.asarray(las.red), np.asarray(las.green), np.asarray(las.blue)])
        # LAS stores 16-bit colour; some writers put 8-bit values in it.
        rgb = (rgb16 // 256 if rgb16.max() > 255 else rgb16).astype(np.uint8)
    else:
        progress.warn(f"{path} has no RGB: the splats are grey")
        rgb = np.full((n, 3), 160, dtype=np.uint8)
    keep = np.flatnonzero(finite)
    xyz, rgb = xyz[keep], rgb[keep]
    lo, hi = xyz[:, :2].min(axis=0), xyz[:, :2].max(axis=0)
    area = max(float(np.prod(hi - lo)), 1e-6)
    spacing = np.full(len(xyz), np.sqrt(area / len(xyz)), dtype=np.float32)
    return Samples(xyz, rgb, np.zeros((len(xyz), 3), np.float32), spacing, crs, "pointcloud",
                   {"path": p, "points_in_file": int(n), "points_used": int(len(xyz)), "rgb": has_rgb,
                    "dropped_not_finite": int((~finite).sum())})


def thin(enu: np.ndarray, max_points: int, seed: int) -> np.ndarray:
    """Indices of at most about `max_points` of `enu`, one per cell of a voxel grid sized to that count (even
    coverage, unlike a random pick, which leaves gaps and clumps); a seeded shuffle picks each cell's point."""
    if len(enu) <= max_points:
        return np.arange(len(enu))
    order = np.random.default_rng(seed).permutation(len(enu))
    pts = enu[order]
    lo = pts.min(axis=0)
    ext = np.maximum(pts.max(axis=0) - lo, 1e-6)
    cell = float(np.sqrt(ext[0] * ext[1] / max_points))
    for _ in range(8):
        keys = np.floor((pts - lo) / cell).astype(np.int64)
        _, first = np.unique(keys, axis=0, return_index=True)
        if len(first) <= max_points * 1.05:
            break
        cell *= float(np.sqrt(len(first) / max_points)) * 1.02
    return np.sort(order[first])


def read_dem(path: Path, ortho: Path | None, crs_text: str | None, max_points: int, progress) -> Samples:
    import rasterio

    p = str(path)
    if not path.is_file():
        raise MeshError("missing_source", f"{path} does not exist", "give the path of a GeoTIFF elevation model", p)
    try:
        src = rasterio.open(p)
        z = src.read(1, masked=True).astype(np.float64)
    except Exception as e:
        raise MeshError("bad_source", f"cannot read the elevation model {path}: {e}", "give a GeoTIFF", p) from e
    crs = parse_crs(crs_text, p) if crs_text else (parse_crs(src.crs.to_wkt(), p) if src.crs else None)
    if crs is None:
        raise MeshError("unknown_crs", f"{path} carries no coordinate reference system",
                        "give it with --crs EPSG:n", p)
    valid = ~np.ma.getmaskarray(z) & np.isfinite(z.filled(np.nan))
    if not valid.any():
        raise MeshError("bad_source", f"{path} has no valid elevation (all nodata)", "give a DEM with data", p)
    stride = max(1, int(np.ceil(np.sqrt(valid.sum() / max_points))))
    rows, cols = np.nonzero(valid[::stride, ::stride])
    rows, cols = rows * stride, cols * stride
    xs, ys = rasterio.transform.xy(src.transform, rows, cols, offset="center")
    xyz = np.column_stack([np.asarray(xs), np.asarray(ys), z.data[rows, cols]]).astype(np.float64)
    res = float(np.mean(np.abs(src.res))) * stride
    rgb = np.full((len(xyz), 3), 160, dtype=np.uint8)
    info = {"path": p, "size": [int(src.width), int(src.height)], "resolution": [float(r) for r in src.res],
            "stride": stride, "samples": int(len(xyz))}
    if ortho is not None:
        rgb = drape(ortho, xyz, crs)
        info["ortho"] = str(ortho)
    else:
        progress.warn("no --ortho: the DEM's splats are grey")
    # Normals from the grid's gradient (ENU-aligned within a small site: east = +x of a projected CRS).
    grid = np.full(valid.shape, np.nan)
    grid[valid] = z.data[valid]
    dzdr, dzdc = np.gradient(grid, abs(src.res[1]), abs(src.res[0]))
    gx = np.nan_to_num(dzdc[rows, cols])
    gy = -np.nan_to_num(dzdr[rows, cols])  # rows run north to south
    nrm = np.column_stack([-gx, -gy, np.ones(len(gx))])
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    spacing = np.full(len(xyz), res, dtype=np.float32)
    return Samples(xyz, rgb, nrm.astype(np.float32), spacing, crs, "dem", info)


MESH_SUFFIXES = (".obj", ".glb", ".gltf", ".ply")


def read_mesh(path: Path, crs_text: str | None, origin, up: str | None, max_points: int, seed: int, progress):
    """A textured or vertex-coloured mesh (OBJ, glTF/GLB, PLY; a scene is flattened with its node transforms).
    Its georeference, in this order: `--crs` (vertices as x easting, y northing, z height); a `metadata.xml`
    beside it (ContextCapture's SRS and origin); a glTF's `CESIUM_RTC` centre (its z-up vertices are ECEF offsets
    from it; ENU about `--origin`, else about the content's centre); else local metres east, north and up of
    `--origin`. Without any of them it is refused. glTF is y-up by its specification; OBJ and PLY are taken as z-up
    unless `--up y`. Returns the samples (source CRS, or ENU when
    local) and the mesh in the same coordinates, z up."""
    import trimesh

    p = str(path)
    if not path.is_file():
        raise MeshError("missing_source", f"{path} does not exist", "give the path of an OBJ, glTF/GLB or PLY mesh", p)
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise MeshError("bad_source", f"{path}: a mesh is read from {', '.join(MESH_SUFFIXES)}",
                        "export the mesh as OBJ or glTF", p)
    meta = read_metadata_xml(path) if crs_text is None and origin is None else None
    rtc = None
    if crs_text is None and meta is None and path.suffix.lower() in (".glb", ".gltf"):
        from .tiles import gltf_rtc_center

        with open(path, "rb") as f:  # the header and JSON chunk only: the buffers are trimesh's to read
            head = f.read(20)
            head += f.read(int.from_bytes(head[12:16], "little")) if head[:4] == b"glTF" else f.read()
        rtc = gltf_rtc_center(head, p)
    if crs_text is None and origin is None and meta is None and rtc is None:
        raise MeshError("no_georeference", f"{path} is a mesh without a georeference we can read (no metadata.xml "
                        "beside it, no CESIUM_RTC in a glTF)", "give --crs EPSG:n (its vertices in that CRS) or --origin LAT,LON,ALT (its "
                        "vertices in metres east, north and up of that point)", p)
    try:
        m = trimesh.load(p, force="mesh", process=False)
    except Exception as e:
        raise MeshError("bad_source", f"cannot read the mesh {path}: {e}", "give an OBJ, glTF/GLB or PLY mesh", p) from e
    if not isinstance(m, trimesh.Trimesh) or len(m.faces) == 0:
        raise MeshError("bad_source", f"{path} has no triangles", "give a surface mesh", p)
    axis = up or ("y" if path.suffix.lower() in (".glb", ".gltf") else "z")
    if axis == "y":  # (x, y up, z toward the viewer) -> (x east, y north, z up)
        m.apply_transform(np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=np.float64))
    if not np.isfinite(m.vertices).all():
        raise MeshError("bad_source", f"{path} has vertices that are not finite", "repair the mesh", p)
    file_origin = None
    if meta is not None:
        srs, offset, file_origin = meta
        m.apply_translation(offset)
        crs_text = srs
    if rtc is not None:
        # Offsets from an ECEF point: to WGS84, then to ENU about --origin or the content's centre.
        from .tiles import ecef_to_lonlath

        lon, lat, h = ecef_to_lonlath(np.asarray(m.vertices) + rtc)
        file_origin = origin or (float(0.5 * (lat.min() + lat.max())), float(0.5 * (lon.min() + lon.max())),
                                 float(np.median(h)))
        m.vertices = lonlat_to_enu(lon, lat, h, file_origin)
    area = float(m.area)
    n = int(min(max_points, max(100, area / 0.01)))  # at least 10 cm spacing where the budget allows
    pts, rgb, normals, colour = sample_mesh(m, n, seed, p, progress)
    spacing = np.full(n, np.sqrt(area / n), dtype=np.float32)
    crs = parse_crs(crs_text, p) if crs_text else None
    info = {"path": p, "up": axis, "triangles_in_file": int(len(m.faces)), "area_m2": area, "samples": n,
            "colour": colour,
            "coordinates": crs.name if crs is not None else "local metres east, north, up of the origin",
            **({"rtc_center_ecef": rtc.tolist()} if rtc is not None else {}),
            "georeference": (str(path.parent / "metadata.xml") if meta is not None
                             else "the glTF's CESIUM_RTC centre (ECEF)" if rtc is not None else "the options")}
    if file_origin is not None:
        info["origin_from_file"] = list(file_origin)
    return Samples(np.asarray(pts, dtype=np.float64), rgb, normals, spacing, crs, "mesh", info), m


def sample_mesh(m, n: int, seed: int, path: str, progress):
    """`n` surface samples uniform by area: positions, colours (from the texture at their UV, or the vertex colours;
    grey without either), their faces' normals, and where the colours came from (`texture`, `vertex` or `none`)."""
    import trimesh

    if hasattr(m.visual, "material") and hasattr(m.visual.material, "to_simple"):
        m.visual.material = m.visual.material.to_simple()  # glTF's PBR material: its base colour texture
    kind = getattr(m.visual, "kind", None)
    if kind == "texture" and getattr(m.visual.material, "image", None) is None:
        kind = None
    source = kind if kind in ("texture", "vertex") else "none"
    pts, face, col = trimesh.sample.sample_surface(m, n, sample_color=source != "none", seed=seed)
    if source != "none" and col is not None:
        rgb = np.asarray(col)[:, :3].astype(np.uint8)
    else:
        progress.warn(f"{path} has neither a texture nor vertex colours: its splats are grey")
        rgb = np.full((n, 3), 160, dtype=np.uint8)
        source = "none"
    return np.asarray(pts, dtype=np.float64), rgb, np.asarray(m.face_normals)[face].astype(np.float32), source


def drape(ortho: Path, xyz: np.ndarray, crs) -> np.ndarray:
    """The orthophoto's colour at each sample (nearest pixel), through the orthophoto's own CRS."""
    import pyproj
    import rasterio

    p = str(ortho)
    if not ortho.is_file():
        raise MeshError("missing_source", f"{ortho} does not exist", "give the orthophoto GeoTIFF", p)
    try:
        src = rasterio.open(p)
        img = src.read()
    except Exception as e:
        raise MeshError("bad_source", f"cannot read the orthophoto {ortho}: {e}", "give a GeoTIFF", p) from e
    if src.crs is None:
        raise MeshError("unknown_crs", f"{ortho} carries no coordinate reference system",
                        "write its CRS into the file", p)
    ocrs = pyproj.CRS.from_wkt(src.crs.to_wkt())
    x, y = xyz[:, 0], xyz[:, 1]
    if not ocrs.equals(crs):
        x, y = pyproj.Transformer.from_crs(crs, ocrs, always_xy=True).transform(x, y)
    r, c = rasterio.transform.rowcol(src.transform, np.asarray(x), np.asarray(y))
    r, c = np.asarray(r), np.asarray(c)
    inside = (r >= 0) & (r < src.height) & (c >= 0) & (c < src.width)
    bands = img[:3] if img.shape[0] >= 3 else np.repeat(img[:1], 3, axis=0)
    if bands.dtype != np.uint8:
        top = float(np.percentile(bands, 99.5)) or 1.0
        bands = np.clip(bands.astype(np.float64) / top * 255.0, 0, 255).astype(np.uint8)
    out = np.full((len(xyz), 3), 160, dtype=np.uint8)
    out[inside] = bands[:, r[inside], c[inside]].T
    return out


def surface_grid(enu: np.ndarray, cell: float, fill_m: float, despike: bool = True):
    """The top surface over the samples as a 2.5-D grid: per cell the highest sample, spikes removed with `despike`
    (a 3x3 median where a cell stands more than 3 cells' width above it: a cloud's stray points; a DEM is a surface
    already and keeps its posts), holes up to `fill_m` filled from the nearest cell.
    Returns (z grid with NaN where unknown, x0, y0)."""
    from scipy import ndimage

    lo = enu[:, :2].min(axis=0)
    ij = np.floor((enu[:, :2] - lo) / cell).astype(np.int64)
    nx, ny = int(ij[:, 0].max()) + 1, int(ij[:, 1].max()) + 1
    z = np.full(nx * ny, -np.inf)
    np.maximum.at(z, ij[:, 0] * ny + ij[:, 1], enu[:, 2])
    z = z.reshape(nx, ny)
    known = np.isfinite(z)
    med = ndimage.median_filter(np.where(known, z, np.nan), size=3, mode="nearest")
    spike = known & np.isfinite(med) & (z - med > 3 * cell) & despike
    z[spike] = med[spike]
    dist, (ii, jj) = ndimage.distance_transform_edt(~known, return_indices=True)
    filled = np.where(known, z, z[ii, jj])
    filled[dist * cell > fill_m] = np.nan
    return filled, float(lo[0]), float(lo[1])


def grid_mesh(z: np.ndarray, x0: float, y0: float, cell: float):
    """Two triangles per grid quad whose four corners are known (cell centres as vertices), counter-clockwise
    seen from above (normals up)."""
    import trimesh

    nx, ny = z.shape
    idx = np.full(z.shape, -1, dtype=np.int64)
    known = np.isfinite(z)
    idx[known] = np.arange(known.sum())
    i, j = np.nonzero(known)
    verts = np.column_stack([x0 + (i + 0.5) * cell, y0 + (j + 0.5) * cell, z[known]])
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    quad = (a >= 0) & (b >= 0) & (c >= 0) & (d >= 0)
    faces = np.concatenate([np.column_stack([a[quad], b[quad], c[quad]]),
                            np.column_stack([a[quad], c[quad], d[quad]])])
    return trimesh.Trimesh(verts, faces, process=False)


def write_samples(path: Path, enu: np.ndarray, s: Samples) -> None:
    n = len(enu)
    dt = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1"),
                   ("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4"), ("spacing", "<f4"), ("opacity", "<f4")])
    rec = np.empty(n, dtype=dt)
    rec["opacity"] = s.opacity if s.opacity is not None else 1.0
    for k, name in enumerate("xyz"):
        rec[name] = enu[:, k]
    for k, name in enumerate(("red", "green", "blue")):
        rec[name] = s.rgb[:, k]
    for k, name in enumerate(("nx", "ny", "nz")):
        rec[name] = s.normals[:, k]
    rec["spacing"] = s.spacing
    props = "".join(f"property {'uchar' if dt.fields[name][0].kind == 'u' else 'float'} {name}\n" for name in dt.names)
    header = ("ply\nformat binary_little_endian 1.0\ncomment swarmtwin import-site surface samples, site ENU metres\n"
              f"element vertex {n}\n{props}end_header\n")
    _atomic(path, lambda tmp: tmp.write_bytes(header.encode() + rec.tobytes()))


def import_site(site: Path, opts: ImportOptions, progress) -> Path:
    from .clean import remove_bad_triangles, simplify

    opts.validate()
    t0 = time.monotonic()
    out = site / "import"
    out.mkdir(parents=True, exist_ok=True)
    progress.step("read", "start", str(opts.pointcloud or opts.dem or opts.mesh or opts.tiles), total=1)
    surface = None
    origin = opts.origin
    inner = None
    if opts.around is not None:
        inner = read_inner_site(opts.around)
        f = inner["frame"]
        origin = opts.origin = (float(f["origin_lat"]), float(f["origin_lon"]), float(f["origin_alt"]))
    if opts.tiles is not None:
        from .tiles import read_tiles

        s, surface, origin = read_tiles(opts.tiles, opts.region, opts.max_error, opts.origin, opts.max_points,
                                        opts.seed, progress)
    elif opts.pointcloud is not None:
        s = read_pointcloud(opts.pointcloud, opts.crs, opts.max_points, opts.seed, progress)
    elif opts.dem is not None:
        s = read_dem(opts.dem, opts.ortho, opts.crs, opts.max_points, progress)
    else:
        s, surface = read_mesh(opts.mesh, opts.crs, opts.origin, opts.up, opts.max_points,
                               opts.seed, progress)
    progress.step("read", "done", f"{len(s.xyz)} samples in {s.crs.name if s.crs else 'local metres'}")
    t_read = time.monotonic() - t0

    progress.step("frame", "start", "source CRS -> WGS84 -> local ENU", total=1)
    if s.crs is None:
        # A local mesh, or tiles already taken to ENU: the samples are in the frame about the origin.
        if origin is None:
            origin = tuple(s.source["origin_from_file"])
        enu = s.xyz
    else:
        lon, lat = crs_to_lonlat(s.xyz[:, :2], s.crs, s.source["path"])
        if opts.origin is not None:
            origin = opts.origin
        else:
            origin = (float(0.5 * (lat.min() + lat.max())), float(0.5 * (lon.min() + lon.max())),
                      float(np.median(s.xyz[:, 2])))
        enu = lonlat_to_enu(lon, lat, s.xyz[:, 2], origin)
    if not (-90 <= origin[0] <= 90 and -180 <= origin[1] <= 180 and np.isfinite(origin[2])):
        raise MeshError("bad_option", f"--origin {origin} is not a latitude, longitude and altitude",
                        "e.g. --origin 46.8426,-91.9940,152.0")
    if surface is not None and s.crs is not None:
        v = np.asarray(surface.vertices)
        vlon, vlat = crs_to_lonlat(v[:, :2], s.crs, s.source["path"])
        surface.vertices = lonlat_to_enu(vlon, vlat, v[:, 2], origin)
    progress.step("frame", "done", f"origin {origin[0]:.6f}, {origin[1]:.6f}, {origin[2]:.2f} m")

    t1 = time.monotonic()
    if surface is None:
        progress.step("surface", "start", f"grid {opts.cell_m:g} m", total=1)
        z, x0, y0 = surface_grid(enu, opts.cell_m, opts.fill_m, despike=s.kind != "dem")
        mesh = grid_mesh(z, x0, y0, opts.cell_m)
        grid = {"grid": list(z.shape), "known_cells": int(np.isfinite(z).sum())}
        if len(mesh.faces) == 0:
            raise MeshError("bad_source", f"the samples make no surface at --cell-m {opts.cell_m:g}: too sparse",
                            "give a larger --cell-m or --fill-m")
    else:
        # A mesh is its own collision surface (walls and overhangs kept), without its texture.
        progress.step("surface", "start", "the mesh itself", total=1)
        import trimesh

        mesh = trimesh.Trimesh(np.asarray(surface.vertices), np.asarray(surface.faces), process=False)
        grid = {}
    raw = len(mesh.faces)
    remove_bad_triangles(mesh)
    mesh = simplify(mesh, opts.max_triangles)
    composite = None
    if inner is not None:
        progress.step("composite", "start", f"inside {opts.around}", total=1)
        enu, mesh, s, composite = compose(inner, enu, mesh, s, opts.blend_m)
        progress.step("composite", "done", f"ICP shift {np.linalg.norm(composite['icp_translation_m']):.2f} m")
    if s.kind == "pointcloud" and len(enu) > opts.max_points:
        # The surface came from every point; the splats from an even subset (the renderer's budget).
        pick = thin(enu, opts.max_points, opts.seed)
        thinned = np.sqrt(len(enu) / len(pick))  # the spacing grows as the points thin out
        enu = enu[pick]
        s = s.subset(pick, spacing=s.spacing[pick] * np.float32(thinned),
                     source={**s.source, "splat_points": int(len(pick))})
    _atomic(out / "surface.ply", lambda tmp: mesh.export(tmp, file_type="ply"))
    _atomic(out / "surface.glb", lambda tmp: mesh.export(tmp, file_type="glb"))
    write_samples(out / "samples.ply", enu, s)
    progress.step("surface", "done", f"{len(mesh.faces)} triangles")
    report = {
        "frame": {"type": "enu", "origin_lat": origin[0], "origin_lon": origin[1], "origin_alt": origin[2]},
        "source": {"kind": s.kind, **_crs_fields(s.crs), **s.source},
        "samples": int(len(enu)),
        "enu_bounds": {"min": enu.min(axis=0).tolist(), "max": enu.max(axis=0).tolist()},
        "surface": {"cell_m": opts.cell_m, "fill_m": opts.fill_m, **grid, "raw_triangles": int(raw),
                    "triangles": int(len(mesh.faces)), "vertices": int(len(mesh.vertices))},
        "seconds": {"read": t_read, "surface": time.monotonic() - t1, "total": time.monotonic() - t0},
    }
    if composite is not None:
        report["composite"] = composite
    path = out / "survey.json"
    _atomic(path, lambda tmp: tmp.write_text(json.dumps(report, indent=2)))
    return path


def rasterize(cloud: Path, dem: Path, ortho: Path, res: float = 0.5) -> dict:
    """A DSM and an orthophoto GeoTIFF from a LAS/LAZ cloud, in the cloud's own CRS, as a survey office would hand
    them over (`python -m site_mesh rasterize`): per `res` cell the highest point's height and colour; empty cells
    nodata (DEM) and black (orthophoto)."""
    import laspy
    import rasterio
    from rasterio.transform import from_origin

    las = laspy.read(str(cloud))
    crs = las.header.parse_crs()
    if crs is None:
        raise MeshError("unknown_crs", f"{cloud} carries no CRS", "write the CRS into the file", str(cloud))
    x, y, z = np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)
    rgb = np.column_stack([np.asarray(las.red), np.asarray(las.green), np.asarray(las.blue)])
    rgb = (rgb // 256 if rgb.max() > 255 else rgb).astype(np.uint8)
    x0, y1 = np.floor(x.min() / res) * res, np.ceil(y.max() / res) * res
    c = ((x - x0) / res).astype(np.int64)
    r = ((y1 - y) / res).astype(np.int64)
    w, h = int(c.max()) + 1, int(r.max()) + 1
    order = np.argsort(z, kind="stable")  # the highest point of a cell is written last
    top = np.full((h, w), -9999.0, dtype=np.float32)
    top[r[order], c[order]] = z[order]
    img = np.zeros((3, h, w), dtype=np.uint8)
    img[:, r[order], c[order]] = rgb[order].T
    t = from_origin(x0, y1, res, res)
    wkt = crs.to_wkt()
    for path, data, kw in ((dem, top[None], {"dtype": "float32", "nodata": -9999.0}),
                           (ortho, img, {"dtype": "uint8"})):
        tmp = path.with_name(path.name + ".tmp.tif")
        with rasterio.open(tmp, "w", driver="GTiff", width=w, height=h, count=data.shape[0], crs=wkt, transform=t,
                           compress="deflate", **kw) as f:
            f.write(data)
        os.replace(tmp, path)
    return {"width": w, "height": h, "res": res, "cells_with_data": int((top > -9999).sum()), "crs": crs.to_string()}


def read_inner_site(site: Path) -> dict:
    """The site a surround is built around: its frame (ENU required), collision mesh and splats."""
    import tomllib

    import trimesh

    p = str(site)
    manifest = site / "site.toml"
    if not manifest.is_file():
        raise MeshError("bad_option", f"--around {site}: no site.toml there", "give a finished site (swarmtwin mesh "
                        "or import-site)", p)
    m = tomllib.loads(manifest.read_text())
    frame = m.get("frame", {})
    if frame.get("type") != "enu":
        raise MeshError("no_georeference", f"--around {site}: the site has no metric ENU frame, so a surround "
                        "cannot be placed around it", "reconstruct it from photos with EXIF GPS", p)
    mesh = trimesh.load(site / m["files"]["collision_mesh"], force="mesh", process=False)
    return {"dir": site, "frame": frame, "mesh": mesh, "files": m["files"]}


def footprint(points: np.ndarray, cell: float):
    """Where a site covers the ground: its points rasterised at `cell`, closed by two cells (gaps between
    triangles' vertices) and filled; returns (mask, x0, y0)."""
    from scipy import ndimage

    lo = points[:, :2].min(axis=0) - 4 * cell
    ij = np.floor((points[:, :2] - lo) / cell).astype(np.int64)
    shape = tuple(ij.max(axis=0) + 5)
    mask = np.zeros(shape, dtype=bool)
    mask[ij[:, 0], ij[:, 1]] = True
    mask = ndimage.binary_closing(mask, iterations=2)
    return ndimage.binary_fill_holes(mask), float(lo[0]), float(lo[1])


def compose(inner: dict, enu: np.ndarray, surface, s: "Samples", blend_m: float):
    """A surround around a site, in the site's frame: the surround shifted onto the site by a translation-only ICP
    where both have surface, the surround's samples and triangles dropped inside the site's footprint, its samples
    faded in over `blend_m` outside it (the seam), and the site's own collision mesh joined to the surround's."""
    import trimesh
    from scipy import ndimage

    from .reference import align_translation

    inner_v = np.asarray(inner["mesh"].vertices)
    cell = 1.0
    mask, x0, y0 = footprint(inner_v, cell)
    dist_out = ndimage.distance_transform_edt(~mask) * cell  # metres outside the footprint, 0 inside

    def outside(xy: np.ndarray) -> np.ndarray:
        ij = np.floor((xy - [x0, y0]) / cell).astype(np.int64)
        ok = (ij[:, 0] >= 0) & (ij[:, 0] < mask.shape[0]) & (ij[:, 1] >= 0) & (ij[:, 1] < mask.shape[1])
        d = np.full(len(xy), np.inf)
        d[ok] = dist_out[ij[ok, 0], ij[ok, 1]]
        return d

    overlap = outside(enu[:, :2]) == 0
    if overlap.sum() < 100:
        raise MeshError("bad_source", f"the surround covers too little of {inner['dir']} ({int(overlap.sum())} "
                        "samples inside its footprint) to align the two", "give a surround that contains the site")
    rng = np.random.default_rng(0)
    pick = np.flatnonzero(overlap)
    pick = pick[rng.permutation(len(pick))[:200_000]]
    shift = align_translation(enu[pick], inner_v)
    enu = enu + shift
    # How well the two agree where both cover, after the shift: the surround's samples' distance to the site's
    # collision surface (sampled densely).
    from scipy.spatial import cKDTree

    dense, _ = trimesh.sample.sample_surface(inner["mesh"], 1_000_000, seed=0)
    d_in, _ = cKDTree(dense).query(enu[pick], workers=-1)
    surface.apply_translation(shift)
    d = outside(enu[:, :2])
    keep = d > 0
    fade = np.clip(d[keep] / blend_m, 0.0, 1.0) if blend_m > 0 else np.ones(int(keep.sum()))
    s = s.subset(keep, opacity=fade.astype(np.float32))
    centroids = np.asarray(surface.triangles_center)
    faces = outside(centroids[:, :2]) > 0
    surface.update_faces(faces)
    surface.remove_unreferenced_vertices()
    joined = trimesh.util.concatenate([trimesh.Trimesh(inner_v, np.asarray(inner["mesh"].faces), process=False),
                                       trimesh.Trimesh(np.asarray(surface.vertices), np.asarray(surface.faces),
                                                       process=False)])
    report = {"around": str(inner["dir"]), "icp_translation_m": [float(x) for x in shift],
              "overlap_samples": int(overlap.sum()), "footprint_m2": float(mask.sum() * cell * cell),
              "surround_samples_dropped": int((~keep).sum()), "surround_triangles_dropped": int((~faces).sum()),
              "blend_m": blend_m, "inner_triangles": int(len(inner["mesh"].faces)),
              "accuracy_0_5m": float((d_in <= 0.5).mean()), "accuracy_1m": float((d_in <= 1.0).mean()),
              "median_distance_m": float(np.median(d_in))}
    return enu[keep], joined, s, report
