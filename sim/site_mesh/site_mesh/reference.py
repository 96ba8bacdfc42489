"""Scoring a mesh against a reference point cloud in another CRS (e.g. brighton_beach/model.laz, UTM 15N).

The cloud goes CRS -> WGS84 (pyproj) -> the site's local ENU (pycolmap's ellipsoid_to_enu, the formula the
georeference step used), never "UTM minus an offset". It is cropped to what the training photos see, a residual
offset (vertical datum, GPS bias) is removed by a translation-only ICP, and the mesh is scored:
accuracy_t = share of mesh surface samples within t of the reference, completeness_t = share of reference points
within t of the mesh, chamfer = mean of both mean distances.
"""

from pathlib import Path

import numpy as np
import open3d as o3d
import trimesh

from .errors import MeshError
from .survey import to_enu
from .views import ViewSet


def read_reference_enu(path: Path, frame: dict) -> np.ndarray:
    import laspy

    if frame.get("type") != "enu":
        raise MeshError("no_georeference", f"the site has no metric ENU frame ({frame.get('type')}), so {path} "
                        "cannot be placed in it", "reconstruct from photos with EXIF GPS, or drop --reference",
                        str(path))
    try:
        las = laspy.read(str(path))
    except Exception as e:  # laspy raises several types for bad files
        raise MeshError("bad_reference", f"cannot read the reference cloud {path}: {e}",
                        "give a .las/.laz file (laspy with the lazrs backend reads both)", str(path)) from e
    crs = las.header.parse_crs()
    if crs is None:
        raise MeshError("unknown_crs", f"{path} carries no coordinate reference system (no WKT/GeoTIFF VLR)",
                        "write the CRS into the file (e.g. `pdal translate --writers.las.a_srs=EPSG:32615`)",
                        str(path))
    pts = np.column_stack([np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)]).astype(np.float64)
    if len(pts) == 0:
        raise MeshError("bad_reference", f"{path} has no points", "give a non-empty cloud", str(path))
    return to_enu(pts, crs, frame, str(path))


def crop_to_views(points: np.ndarray, views: ViewSet) -> np.ndarray:
    """Reference points inside the image of at least one training view (in front of it)."""
    seen = np.zeros(len(points), dtype=bool)
    for v in views.views:
        if v.kind != "train":
            continue
        u, w, z = v.project(points)
        seen |= (z > 0) & (u >= 0) & (u < v.width) & (w >= 0) & (w < v.height)
    return points[seen]


def _scores(samples: np.ndarray, ref: np.ndarray, mesh: trimesh.Trimesh) -> dict:
    from scipy.spatial import cKDTree

    d_mesh_to_ref, _ = cKDTree(ref).query(samples, workers=-1)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, dtype=np.float32)),
                        o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.uint32)))
    d_ref_to_mesh = scene.compute_distance(o3d.core.Tensor(ref.astype(np.float32))).numpy()
    out = {}
    for t, key in ((0.5, "0_5m"), (1.0, "1m")):
        out[f"accuracy_{key}"] = float(np.mean(d_mesh_to_ref < t))
        out[f"completeness_{key}"] = float(np.mean(d_ref_to_mesh < t))
    out["chamfer_m"] = float(0.5 * (d_mesh_to_ref.mean() + d_ref_to_mesh.mean()))
    # Where the reference has points at all (within 1 m horizontally): a photogrammetry reference has none on water
    # or other textureless ground that the splats still cover, which the plain accuracy counts as error.
    d_xy, _ = cKDTree(ref[:, :2]).query(samples[:, :2], workers=-1)
    covered = d_xy < 1.0
    out["covered_share"] = float(covered.mean())
    for t, key in ((0.5, "0_5m"), (1.0, "1m")):
        out[f"accuracy_{key}_covered"] = float(np.mean(d_mesh_to_ref[covered] < t)) if covered.any() else 0.0
    out["median_mesh_to_reference_m"] = float(np.median(d_mesh_to_ref))
    out["median_reference_to_mesh_m"] = float(np.median(d_ref_to_mesh))
    return out


def align_translation(samples: np.ndarray, ref: np.ndarray, iters: int = 30) -> np.ndarray:
    """The residual offset between the mesh and the reference (vertical datum, GPS bias): translation-only ICP.

    Starts from the median height difference (datums differ by metres), then repeats: nearest reference point of
    each sample, keep pairs within a shrinking radius (5 m -> 1 m), shift by their median difference. Rotation and
    scale are the georeference's business and are left alone, so this cannot hide a tilted or mis-scaled model.
    """
    from scipy.spatial import cKDTree

    tree = cKDTree(ref)
    shift = np.array([0.0, 0.0, np.median(ref[:, 2]) - np.median(samples[:, 2])])
    for k in range(iters):
        radius = max(1.0, 5.0 * (1 - k / 10))
        d, idx = tree.query(samples + shift, distance_upper_bound=radius, workers=-1)
        ok = np.isfinite(d)
        if ok.sum() < 100:
            break
        step = np.median(ref[idx[ok]] - (samples[ok] + shift), axis=0)
        shift = shift + step
        if np.linalg.norm(step) < 1e-3 and radius <= 1.0:
            break
    return shift


def score(mesh: trimesh.Trimesh, path: Path, views: ViewSet, seed: int, progress,
          max_points: int = 300_000) -> dict:
    progress.progress("reference", 0, 4, f"reading {path.name}")
    ref_all = read_reference_enu(path, views.frame)
    progress.progress("reference", 1, 4, "cropping to the photos' view")
    ref = crop_to_views(ref_all, views)
    if len(ref) < 100:
        raise MeshError("reference_outside", f"only {len(ref)} of the {len(ref_all)} points of {path} lie in the "
                        "photos' field of view: is it the same site?", "check the cloud's CRS and the site", str(path))
    rng = np.random.default_rng(seed)
    if len(ref) > max_points:
        ref = ref[rng.choice(len(ref), max_points, replace=False)]
    samples, _ = trimesh.sample.sample_surface(mesh, min(max_points, 200_000), seed=seed)
    # Score the mesh where the photos see it, as the reference is (the virtual views reach a little beyond).
    samples = crop_to_views(np.asarray(samples), views)
    before = _scores(samples, ref, mesh)
    progress.progress("reference", 2, 4, "ICP (translation)")
    shift = align_translation(samples, ref)
    t = np.eye(4)
    t[:3, 3] = shift
    aligned = mesh.copy()
    aligned.apply_translation(shift)
    progress.progress("reference", 3, 4, "scoring")
    after = _scores(samples + shift, ref, aligned)
    out = dict(after)
    out.update({
        "path": str(path),
        "mesh_samples_in_view": int(len(samples)),
        "points_total": int(len(ref_all)),
        "points_in_view": int(len(ref)),
        "icp_translation_m": float(np.linalg.norm(t[:3, 3])),
        "icp_translation_enu_m": [float(x) for x in t[:3, 3]],
        "icp_transform": t.tolist(),
        "before_icp": before,
    })
    progress.progress("reference", 4, 4, "done")
    return out
