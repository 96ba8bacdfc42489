"""Put the model in the site frame.

With GPS: metric, gravity-aligned ENU (x east, y north, z up, metres) with a recorded geodetic origin. The camera
centres are aligned to the GPS positions by a RANSAC similarity; `gps_rmse_m` is the RMS distance between the
aligned centres and GPS. The origin is the mean GPS latitude/longitude, at the altitude of the ground (median height
of the sparse points), so the ground lies near z = 0.

Without GPS: the scale stays arbitrary; up is the normal of the dominant (ground) plane of the points when the
cameras look down onto it or stand upright above it, else the mean of the cameras' up vectors; the model is rotated
so that up is +z.
"""

import numpy as np
import pycolmap

from .config import ReconOptions


def gps_enu(images, origin: tuple[float, float, float] | None = None) -> tuple[np.ndarray, tuple[float, float, float]]:
    """ENU metres of the images' GPS positions, relative to `origin` (default: their mean lat/lon/alt)."""
    lla = np.array([[im.exif.lat, im.exif.lon, im.exif.alt or 0.0] for im in images], dtype=np.float64)
    if origin is None:
        origin = (float(lla[:, 0].mean()), float(lla[:, 1].mean()), float(lla[:, 2].mean()))
    enu = pycolmap.GPSTransform(pycolmap.GPSTransformEllipsoid.WGS84).ellipsoid_to_enu(lla, *origin)
    return np.asarray(enu), origin


def _apply(rec, scale: float, rot: np.ndarray, trans: np.ndarray) -> None:
    rec.transform(pycolmap.Sim3d(float(scale), pycolmap.Rotation3d(rot), np.asarray(trans, dtype=np.float64)))


def camera_up_vectors(rec) -> np.ndarray:
    """World-frame 'up' of each registered camera: −y of the OpenCV camera axes (image rows grow downwards)."""
    ups = []
    for im in rec.images.values():
        if im.has_pose:
            r = im.cam_from_world().rotation.matrix()
            ups.append(-r[1, :])
    return np.array(ups)


def _rotation_to_z(up: np.ndarray) -> np.ndarray:
    up = up / np.linalg.norm(up)
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(up, z)
    c = float(np.dot(up, z))
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx * (1.0 / (1.0 + c))


def _points(rec) -> np.ndarray:
    return np.array([p.xyz for p in rec.points3D.values()]) if rec.num_points3D() else np.zeros((0, 3))


def dominant_plane(points: np.ndarray, seed: int, iters: int = 400):
    """RANSAC plane through the most points: (unit normal, a point on it, inlier fraction), or None."""
    if len(points) < 30:
        return None
    rng = np.random.default_rng(seed)
    scale = np.median(np.linalg.norm(points - np.median(points, axis=0), axis=1)) + 1e-12
    thr = 0.02 * scale
    best, best_n = None, 0
    for _ in range(iters):
        a, b, c = points[rng.choice(len(points), 3, replace=False)]
        n = np.cross(b - a, c - a)
        if np.linalg.norm(n) < 1e-12:
            continue
        n /= np.linalg.norm(n)
        cnt = int((np.abs((points - a) @ n) < thr).sum())
        if cnt > best_n:
            best, best_n = (n, a), cnt
    if best is None:
        return None
    return best[0], best[1], best_n / len(points)


def estimate_up(rec, seed: int) -> tuple[np.ndarray, str]:
    """World up without GPS: the dominant (ground) plane's normal on the cameras' side when the cameras look down
    onto it (aerial survey) or stand upright above it (a table, a street); else the mean camera up vector."""
    ups = camera_up_vectors(rec)
    u_cam = ups.mean(axis=0) if len(ups) else np.zeros(3)
    fwd = np.array([im.cam_from_world().rotation.matrix()[2, :] for im in rec.images.values() if im.has_pose])
    centres = np.array([im.projection_center() for im in rec.images.values() if im.has_pose])
    plane = dominant_plane(_points(rec), seed)
    if plane is not None and plane[2] >= 0.2:
        n, p0, _ = plane
        if np.mean((centres - p0) @ n) < 0:
            n = -n  # the cameras are above the ground
        looks_down = len(fwd) and np.mean(fwd @ n) < -0.5
        upright = np.linalg.norm(u_cam) > 1e-6 and np.dot(n, u_cam / np.linalg.norm(u_cam)) > np.cos(np.radians(30))
        if looks_down or upright:
            return n, "ground_plane"
    if np.linalg.norm(u_cam) > 1e-6:
        return u_cam / np.linalg.norm(u_cam), "camera_up"
    return np.array([0.0, 0.0, 1.0]), "none"


def align_arbitrary(rec, seed: int) -> dict:
    """No GPS: rotate so the estimated up is +z and centre the points at the origin. Scale stays arbitrary."""
    up, source = estimate_up(rec, seed)
    rot = _rotation_to_z(up)
    pts = _points(rec)
    centre = pts.mean(axis=0) if len(pts) else np.zeros(3)
    _apply(rec, 1.0, rot, -rot @ centre)
    return {"type": "arbitrary", "up_estimate": source}


def align_gps(rec, images, opts: ReconOptions, progress) -> tuple[dict, float | None, list[dict]]:
    """Align to GPS. Returns (frame dict, gps_rmse_m, per-image outliers); falls back to `align_arbitrary`."""
    by_name = {im.name: im for im in images}
    reg = [im for im in rec.images.values() if im.has_pose and by_name.get(im.name) and by_name[im.name].exif.has_gps]
    if len(reg) < 3:
        progress.warn(f"only {len(reg)} registered images carry GPS; the frame stays arbitrary (no metric scale)")
        return align_arbitrary(rec, opts.seed), None, []
    gps_images = [by_name[im.name] for im in reg]
    enu, origin = gps_enu(gps_images)
    ransac = pycolmap.RANSACOptions()
    ransac.max_error = opts.gps_ransac_max_error_m
    ransac.random_seed = opts.seed
    sim = pycolmap.align_reconstruction_to_locations(rec, [im.name for im in reg], enu, 3, ransac)
    if sim is None:
        progress.warn("camera centres could not be aligned to GPS (too few consistent positions); "
                      "the frame stays arbitrary")
        return align_arbitrary(rec, opts.seed), None, []
    rec.transform(sim)
    _fix_roll_on_line(rec, enu, progress)
    # Lift the origin to ground level: the median height of the points.
    pts = _points(rec)
    ground = float(np.median(pts[:, 2])) if len(pts) else 0.0
    _apply(rec, 1.0, np.eye(3), np.array([0.0, 0.0, -ground]))
    lat0, lon0, alt0 = origin
    origin = (lat0, lon0, alt0 + ground)
    enu[:, 2] -= ground
    centres = np.array([rec.find_image_with_name(im.name).projection_center() for im in reg])
    res = np.linalg.norm(centres - enu, axis=1)
    rmse = float(np.sqrt(np.mean(res ** 2)))
    outliers = [{"image": im.name, "error_m": float(e)} for im, e in zip(reg, res)
                if e > opts.gps_ransac_max_error_m]
    if outliers:
        progress.warn(f"{len(outliers)} images sit more than {opts.gps_ransac_max_error_m} m from their GPS "
                      "position (bad GPS altitude?): " + ", ".join(o["image"] for o in outliers[:5]))
    frame = {"type": "enu", "origin_lat": origin[0], "origin_lon": origin[1], "origin_alt": origin[2]}
    return frame, rmse, outliers


def _fix_roll_on_line(rec, enu: np.ndarray, progress) -> None:
    """GPS along a line leaves the roll about that line free: fix it with the cameras' up vectors."""
    c = enu - enu.mean(axis=0)
    _, s, vt = np.linalg.svd(c, full_matrices=False)
    if s[0] < 1e-9 or s[1] / s[0] > 0.1:
        return
    axis = vt[0] / np.linalg.norm(vt[0])
    up = camera_up_vectors(rec).mean(axis=0)
    # Rotate about `axis` so that the component of `up` orthogonal to the axis points to +z as far as it can.
    u = up - axis * np.dot(up, axis)
    z = np.array([0.0, 0.0, 1.0]) - axis * axis[2]
    if np.linalg.norm(u) < 1e-9 or np.linalg.norm(z) < 1e-9:
        return
    u, z = u / np.linalg.norm(u), z / np.linalg.norm(z)
    ang = np.arctan2(np.dot(np.cross(u, z), axis), np.dot(u, z))
    kx = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    rot = np.eye(3) + np.sin(ang) * kx + (1 - np.cos(ang)) * kx @ kx
    centre = enu.mean(axis=0)
    _apply(rec, 1.0, rot, centre - rot @ centre)
    progress.info(f"GPS track is nearly a line; roll about it fixed from the camera up vectors ({np.degrees(ang):.1f}°)")
