"""Put the model in the site frame.

With GPS: metric, gravity-aligned ENU (x east, y north, z up, metres) with a recorded geodetic origin. The camera
centres are aligned to the GPS positions by a RANSAC similarity; `gps_rmse_m` is the RMS distance between the
aligned centres and GPS. The origin is the mean GPS latitude/longitude, at the altitude of the ground (median height
of the sparse points), so the ground lies near z = 0.

GPS altitude is often the weak part: consumer drones write barometric or relative altitudes that drift during the
flight. When the full 3-D alignment leaves vertical residuals that are large and trend with capture time while the
horizontal ones are small, the georeference falls back to a horizontal-only similarity: up from gravity (the gimbal
pitch the drone recorded, else nadir-looking cameras, else the ground plane / camera up vectors as without GPS), then
scale, yaw and the east/north offset fitted to the GPS positions in the plane, and the height offset from the median
altitude (`georeference = "horizontal"`, with a warning).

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
    # Refine by least squares on the inliers: three sampled points tilt the normal by up to a few degrees.
    n, a = best
    inl = points[np.abs((points - a) @ n) < thr]
    if len(inl) >= 10:
        c = inl.mean(axis=0)
        _, _, vt = np.linalg.svd(inl - c, full_matrices=False)
        n2 = vt[2] / np.linalg.norm(vt[2])
        n, a = (n2 if np.dot(n2, n) >= 0 else -n2), c
    return n, a, best_n / len(points)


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


def estimate_gravity(rec, gimbal: dict[str, tuple[float, float | None]], seed: int) -> tuple[np.ndarray, str]:
    """World up from the cameras' attitude where the drone recorded it, else from nadir-looking cameras, else as
    `estimate_up`. The ground is not always level (a beach front slopes by ~3 degrees), a stabilised gimbal is.

    `gimbal` maps image name -> (pitch, roll) in degrees (pitch -90 looks straight down)."""
    downs = []
    for im in rec.images.values():
        g = gimbal.get(im.name)
        if not im.has_pose or g is None or g[0] is None or abs(g[1] or 0.0) > 5.0:
            continue
        t = np.radians(-g[0])  # angle of the optical axis below the horizon
        d_cam = np.array([0.0, np.cos(t), np.sin(t)])  # OpenCV camera axes: y down the image, z forward
        downs.append(im.cam_from_world().rotation.matrix().T @ d_cam)
    if len(downs) >= max(3, rec.num_reg_images() // 2):
        d = np.mean(downs, axis=0)
        return -d / np.linalg.norm(d), "gimbal"
    fwd = np.array([im.cam_from_world().rotation.matrix()[2, :] for im in rec.images.values() if im.has_pose])
    up, source = estimate_up(rec, seed)
    if len(fwd):
        m = fwd.mean(axis=0)
        if np.linalg.norm(m) > 0.9 and np.dot(-m / np.linalg.norm(m), up) > np.cos(np.radians(15)):
            return -m / np.linalg.norm(m), "nadir_cameras"
    return up, source


def align_arbitrary(rec, seed: int) -> dict:
    """No GPS: rotate so the estimated up is +z and centre the points at the origin. Scale stays arbitrary."""
    up, source = estimate_up(rec, seed)
    rot = _rotation_to_z(up)
    pts = _points(rec)
    centre = pts.mean(axis=0) if len(pts) else np.zeros(3)
    _apply(rec, 1.0, rot, -rot @ centre)
    return {"type": "arbitrary", "up_estimate": source}


def _umeyama_2d(src: np.ndarray, dst: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Least-squares 2-D similarity dst ~ s R src + t (Umeyama): (s, R 2x2, t)."""
    ms, md = src.mean(axis=0), dst.mean(axis=0)
    a, b = src - ms, dst - md
    u, sig, vt = np.linalg.svd(b.T @ a / len(src))
    d = np.diag([1.0, np.sign(np.linalg.det(u @ vt)) or 1.0])
    r = u @ d @ vt
    var = (a ** 2).sum() / len(src)
    scale = float(np.trace(np.diag(sig) @ d) / var) if var > 0 else 1.0
    return scale, r, md - scale * r @ ms


def _robust_2d(src: np.ndarray, dst: np.ndarray, thr: float, seed: int):
    """2-D similarity by RANSAC over point pairs (all pairs when few), refitted on the inliers."""
    n = len(src)
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    rng = np.random.default_rng(seed)
    if len(pairs) > 2000:
        pairs = [pairs[k] for k in rng.choice(len(pairs), 2000, replace=False)]
    best, best_in = None, -1
    for i, j in pairs:
        if np.linalg.norm(src[i] - src[j]) < 1e-9:
            continue
        fit = _umeyama_2d(src[[i, j]], dst[[i, j]])
        err = np.linalg.norm((fit[0] * (fit[1] @ src.T)).T + fit[2] - dst, axis=1)
        cnt = int((err < thr).sum())
        if cnt > best_in:
            best, best_in = fit, cnt
    if best is None:
        return None
    for _ in range(3):
        err = np.linalg.norm((best[0] * (best[1] @ src.T)).T + best[2] - dst, axis=1)
        inl = err < thr
        if inl.sum() < 2:
            break
        best = _umeyama_2d(src[inl], dst[inl])
    return best


def _trend(values: np.ndarray, times: np.ndarray) -> tuple[float, float]:
    """Linear fit of `values` against `times`: (change over the whole span, R^2)."""
    if len(values) < 3 or np.ptp(times) <= 0:
        return 0.0, 0.0
    slope, icpt = np.polyfit(times, values, 1)
    fit = slope * times + icpt
    ss = float(((values - values.mean()) ** 2).sum())
    r2 = 1.0 - float(((values - fit) ** 2).sum()) / ss if ss > 0 else 0.0
    return float(slope * np.ptp(times)), r2


def horizontal_similarity(rec, names: list[str], enu: np.ndarray, gimbal: dict, opts: ReconOptions):
    """The horizontal-only alignment as a Sim3d (model -> ENU) and the up source, or None: up from gravity, then
    scale, yaw and east/north offset from GPS, height from the median GPS altitude."""
    up, source = estimate_gravity(rec, gimbal, opts.seed)
    r0 = _rotation_to_z(up)
    centres = np.array([r0 @ rec.find_image_with_name(n).projection_center() for n in names])
    fit = _robust_2d(centres[:, :2], enu[:, :2], opts.gps_ransac_max_error_m, opts.seed)
    if fit is None:
        return None
    scale, r2, t2 = fit
    rot = np.eye(3)
    rot[:2, :2] = r2
    rot = rot @ r0
    tz = float(np.median(enu[:, 2]) - np.median(scale * centres[:, 2]))
    return pycolmap.Sim3d(float(scale), pycolmap.Rotation3d(rot), np.array([t2[0], t2[1], tz])), source


def _residuals(sim, rec, names: list[str], enu: np.ndarray) -> np.ndarray:
    m = sim.matrix()
    c = np.array([rec.find_image_with_name(n).projection_center() for n in names])
    return (m[:, :3] @ c.T).T + m[:, 3] - enu


def choose_georeference(rec, names, enu, times, gimbal: dict, opts: ReconOptions):
    """Full 3-D or horizontal-only alignment: returns (sim or None, mode, facts dict)."""
    ransac = pycolmap.RANSACOptions()
    ransac.max_error = opts.gps_ransac_max_error_m
    ransac.random_seed = opts.seed
    full = pycolmap.align_reconstruction_to_locations(rec, names, enu, 3, ransac)
    facts: dict = {}
    if full is not None:
        res = _residuals(full, rec, names, enu)
        facts["full"] = {"rmse_m": float(np.sqrt((res ** 2).sum(axis=1).mean())),
                         "horizontal_rmse_m": float(np.sqrt((res[:, :2] ** 2).sum(axis=1).mean())),
                         "vertical_rmse_m": float(np.sqrt((res[:, 2] ** 2).mean()))}
        if facts["full"]["rmse_m"] <= opts.gps_ransac_max_error_m:
            return full, "full", facts
    horiz = horizontal_similarity(rec, names, enu, gimbal, opts)
    if horiz is None:
        return full, "full", facts
    hsim, up_source = horiz
    res = _residuals(hsim, rec, names, enu)
    h_rmse = float(np.sqrt((res[:, :2] ** 2).sum(axis=1).mean()))
    v = -res[:, 2]  # GPS altitude minus the camera height
    drift, r2 = _trend(v, times)
    facts["horizontal"] = {"horizontal_rmse_m": h_rmse, "vertical_rmse_m": float(np.sqrt(((v - np.median(v)) ** 2).mean())),
                           "altitude_trend_m": drift, "altitude_trend_r2": r2, "up_estimate": up_source}
    drifting = (abs(drift) > 3.0 * opts.gps_ransac_max_error_m and r2 >= opts.altitude_drift_min_r2
                and h_rmse <= opts.gps_ransac_max_error_m)
    if drifting or full is None:
        return hsim, "horizontal", facts
    return full, "full", facts


def align_gps(rec, images, opts: ReconOptions, progress) -> tuple[dict, float | None, list[dict]]:
    """Align to GPS. Returns (frame dict, gps_rmse_m, per-image outliers); falls back to `align_arbitrary`.

    The frame dict carries `georeference` ("full" | "horizontal") and the horizontal and vertical RMSE apart."""
    by_name = {im.name: im for im in images}
    reg = [im for im in rec.images.values() if im.has_pose and by_name.get(im.name) and by_name[im.name].exif.has_gps]
    if len(reg) < 3:
        progress.warn(f"only {len(reg)} registered images carry GPS; the frame stays arbitrary (no metric scale)")
        return align_arbitrary(rec, opts.seed), None, []
    gps_images = [by_name[im.name] for im in reg]
    enu, origin = gps_enu(gps_images)
    names = [im.name for im in reg]
    if all(g.exif.timestamp is not None for g in gps_images):
        times = np.array([g.exif.timestamp for g in gps_images], dtype=np.float64)
    else:
        times = np.argsort(np.argsort(names)).astype(np.float64)  # capture order unknown: name order
    gimbal = {im.name: (im.exif.gimbal_pitch_deg, im.exif.gimbal_roll_deg) for im in images}
    sim, mode, facts = choose_georeference(rec, names, enu, times, gimbal, opts)
    if sim is None:
        progress.warn("camera centres could not be aligned to GPS (too few consistent positions); "
                      "the frame stays arbitrary")
        return align_arbitrary(rec, opts.seed), None, []
    rec.transform(sim)
    if mode == "full":
        _fix_roll_on_line(rec, enu, progress)
    else:
        h = facts["horizontal"]
        progress.warn(f"the GPS altitudes drift by {h['altitude_trend_m']:+.0f} m over the flight while the "
                      f"horizontal positions fit to {h['horizontal_rmse_m']:.2f} m: georeferenced horizontally "
                      f"only (up from {h['up_estimate']}, height from the median altitude)")
    # Lift the origin to ground level: the median height of the points.
    pts = _points(rec)
    ground = float(np.median(pts[:, 2])) if len(pts) else 0.0
    _apply(rec, 1.0, np.eye(3), np.array([0.0, 0.0, -ground]))
    lat0, lon0, alt0 = origin
    origin = (lat0, lon0, alt0 + ground)
    enu[:, 2] -= ground
    centres = np.array([rec.find_image_with_name(im.name).projection_center() for im in reg])
    d = centres - enu
    res = np.linalg.norm(d, axis=1)
    h_res = np.linalg.norm(d[:, :2], axis=1)
    rmse = float(np.sqrt(np.mean(res ** 2)))
    # Horizontal mode: the altitudes are not trusted, so outliers are judged in the plane.
    judged = res if mode == "full" else h_res
    outliers = [{"image": im.name, "error_m": float(e)} for im, e in zip(reg, judged)
                if e > opts.gps_ransac_max_error_m]
    if outliers:
        progress.warn(f"{len(outliers)} images sit more than {opts.gps_ransac_max_error_m} m from their GPS "
                      "position" + (" (bad GPS altitude?)" if mode == "full" else "") + ": "
                      + ", ".join(o["image"] for o in outliers[:5]))
    frame = {"type": "enu", "origin_lat": origin[0], "origin_lon": origin[1], "origin_alt": origin[2],
             "georeference": mode,
             "gps_rmse_horizontal_m": float(np.sqrt(np.mean(h_res ** 2))),
             "gps_rmse_vertical_m": float(np.sqrt(np.mean(d[:, 2] ** 2))),
             "alignment": facts}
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
