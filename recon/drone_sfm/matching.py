"""Feature matching with an automatic choice of matcher.

`auto` rules (first that applies):
1. an ordered sequence (a street walk or video: the GPS track is a line walked in name order, or the capture
   times are evenly spaced under 2 s apart) -> `sequential`;
2. at most `exhaustive_max_images` images -> `exhaustive` (all pairs; best for small sets);
3. most images carry GPS -> `spatial` (GPS neighbours);
4. otherwise -> `sequential` when the capture times are ordered, else `exhaustive`.

Resume: COLMAP skips pairs whose matches are already in the database.
"""

from pathlib import Path

import numpy as np
import pycolmap

from .config import ReconOptions
from .georeference import gps_enu
from .images import InputImage


def choose_matcher(images: list[InputImage], opts: ReconOptions) -> tuple[str, str]:
    """(matcher, reason) for `opts.matcher`; `auto` follows the module rules."""
    if opts.matcher != "auto":
        return opts.matcher, "set by the user"
    n = len(images)
    with_gps = [im for im in images if im.exif.has_gps]
    gps_frac = len(with_gps) / n
    if gps_frac >= 0.8 and n >= 5:
        xyz = gps_enu(with_gps)[0]
        if is_walked_line(xyz):
            return "sequential", "the GPS track is a line walked in name order (forward motion)"
    times = [im.exif.timestamp for im in images]
    if n >= 5 and all(t is not None for t in times):
        dt = np.diff(np.array(times))
        if np.all(dt >= 0) and 0 < np.median(dt) < 2.0 and np.std(dt) < 0.5 * max(np.median(dt), 1e-3):
            return "sequential", "capture times are evenly spaced (video frames)"
    if n <= opts.exhaustive_max_images:
        return "exhaustive", f"{n} images <= exhaustive_max_images ({opts.exhaustive_max_images})"
    if gps_frac >= opts.gps_min_fraction:
        return "spatial", f"{len(with_gps)}/{n} images carry GPS"
    if all(t is not None for t in times) and np.all(np.diff(np.array(times)) >= 0):
        return "sequential", "capture times increase with the file names"
    return "exhaustive", "no GPS and no ordering found (may be slow for large sets)"


def is_walked_line(xyz: np.ndarray) -> bool:
    """True for a track that is long and thin (principal axes ratio < 0.25) and walked in order:
    consecutive positions advance along the main axis nearly monotonically."""
    if len(xyz) < 5:
        return False
    c = xyz[:, :2] - xyz[:, :2].mean(axis=0)
    _, s, vt = np.linalg.svd(c, full_matrices=False)
    if s[0] < 1e-6 or s[1] / s[0] >= 0.25:
        return False
    along = c @ vt[0]
    steps = np.diff(along)
    if np.abs(steps).sum() < 1e-9:
        return False
    monotone = abs(steps.sum()) / np.abs(steps).sum()
    return monotone > 0.8


def match(db_path: Path, matcher: str, opts: ReconOptions, progress) -> None:
    progress.step("match", "start", matcher)
    m = pycolmap.FeatureMatchingOptions()
    m.num_threads = opts.num_threads
    ver = pycolmap.TwoViewGeometryOptions()
    ver.ransac.random_seed = opts.seed if opts.seed >= 0 else -1
    dev = pycolmap.Device.cpu
    if matcher == "exhaustive":
        pycolmap.match_exhaustive(str(db_path), matching_options=m,
                                  pairing_options=pycolmap.ExhaustivePairingOptions(), verification_options=ver,
                                  device=dev)
    elif matcher == "sequential":
        po = pycolmap.SequentialPairingOptions()
        po.overlap = opts.sequential_overlap
        pycolmap.match_sequential(str(db_path), matching_options=m, pairing_options=po, verification_options=ver,
                                  device=dev)
    elif matcher == "spatial":
        po = pycolmap.SpatialPairingOptions()
        po.max_num_neighbors = opts.spatial_max_neighbors
        po.max_distance = opts.spatial_max_distance_m
        pycolmap.match_spatial(str(db_path), matching_options=m, pairing_options=po, verification_options=ver,
                               device=dev)
    else:  # validated in ReconOptions
        raise ValueError(matcher)
    progress.step("match", "done", matcher)


def pair_statistics(db_path: Path, min_inliers: int = 15) -> dict:
    """How the images are connected: pairs matched, pairs verified with >= min_inliers, images in no such pair."""
    db = pycolmap.Database.open(str(db_path))
    try:
        n_images = db.num_images()
        pair_ids, geoms = db.read_two_view_geometries()
        names = {im.image_id: im.name for im in db.read_all_images()}
        matched = db.num_matched_image_pairs()
    finally:
        db.close()
    good = 0
    connected = set()
    inliers = []
    for pid, g in zip(pair_ids, geoms):
        k = len(g.inlier_matches)
        inliers.append(k)
        if k >= min_inliers:
            good += 1
            i2 = pid % 2147483647
            i1 = (pid - i2) // 2147483647
            connected.update((i1, i2))
    isolated = sorted(name for iid, name in names.items() if iid not in connected)
    return {
        "images": n_images,
        "pairs_matched": int(matched),
        "pairs_verified": int(good),
        "min_inliers": min_inliers,
        "max_inliers": int(max(inliers)) if inliers else 0,
        "isolated_images": isolated,
    }
