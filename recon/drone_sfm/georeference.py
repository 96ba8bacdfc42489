"""Put the model in the site frame.

With GPS: metric, gravity-aligned ENU (x east, y north, z up, metres) with a recorded geodetic origin. The camera
centres are aligned to the GPS positions by a similarity fitted as well as the GPS allows (`robust_similarity`): the
GPS noise is estimated from the residuals themselves (consumer receivers scatter by metres to tens of metres, RTK by
centimetres), positions beyond the 99 % radius of that noise are outliers (never a radius below
`gps_ransac_max_error_m`), the fit is least squares over the inliers, and it is never worse than plain least squares
over all images. `gps_rmse_m` is the RMS distance between the aligned centres and GPS. The origin is the mean GPS
latitude/longitude, at the altitude of the ground (median height of the sparse points), so the ground lies near z = 0.

GPS altitude is often the weak part: consumer drones write barometric or relative altitudes that drift during the
flight. When the GPS altitude minus the camera height trends with capture time (a change over the flight well above
the altitude noise around the trend, with R^2 >= `altitude_drift_min_r2`), whatever the horizontal noise, the
georeference is horizontal-only: up from gravity (the gimbal pitch the drone recorded, else nadir-looking cameras,
else the ground plane / camera up vectors as without GPS), then scale, yaw and the east/north offset fitted to the GPS
positions in the plane, and the height offset from the median altitude (`georeference = "horizontal"`, with a
warning).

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


def _sim3(scale: float, rot: np.ndarray, trans: np.ndarray):
    """x -> scale * rot @ x + trans as a pycolmap Sim3d."""
    return pycolmap.Sim3d(float(scale), pycolmap.Rotation3d(rot), np.asarray(trans, dtype=np.float64))


def _apply(rec, scale: float, rot: np.ndarray, trans: np.ndarray) -> None:
    rec.transform(_sim3(scale, rot, trans))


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


# sqrt of the chi-square quantiles: the median and the 99th percentile of the norm of a D-dimensional residual
# whose axes are independent N(0, sigma^2), in units of sigma (D = 1, 2, 3).
_MEDIAN_NORM = {1: 0.6745, 2: 1.1774, 3: 1.5382}
_INLIER_NORM = {1: 2.5758, 2: 3.0349, 3: 3.3682}
# A refined (outlier-free) fit is taken over least squares of all positions only when its clipped RMS residual is
# at most this fraction of least squares' own.
ROBUST_GAIN = 0.9


def _umeyama(src: np.ndarray, dst: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Least-squares similarity dst ~ s R src + t in 2 or 3 dimensions (Umeyama): (s, R, t)."""
    ms, md = src.mean(axis=0), dst.mean(axis=0)
    a, b = src - ms, dst - md
    u, sig, vt = np.linalg.svd(b.T @ a / len(src))
    d = np.ones(src.shape[1])
    d[-1] = np.sign(np.linalg.det(u @ vt)) or 1.0
    r = u @ np.diag(d) @ vt
    var = (a ** 2).sum() / len(src)
    scale = float((sig * d).sum() / var) if var > 0 else 1.0
    return scale, r, md - scale * r @ ms


def _apply_fit(fit, src: np.ndarray) -> np.ndarray:
    s, r, t = fit
    return (s * (r @ src.T)).T + t


def noise_sigma(residuals: np.ndarray) -> float:
    """Robust per-axis standard deviation of GPS noise from residual vectors (N x D): the median residual norm over
    its expectation under Gaussian noise, so a minority of gross outliers does not inflate it."""
    res = residuals.reshape(len(residuals), -1)
    return float(np.median(np.linalg.norm(res, axis=1)) / _MEDIAN_NORM[res.shape[1]]) if len(res) else 0.0


def _inlier_radius(sigma: float, dims: int, floor: float) -> float:
    """The 99 % radius of D-dimensional noise of per-axis `sigma`, never below `floor`."""
    return max(_INLIER_NORM[dims] * sigma, floor)


def _ransac_pairs(src: np.ndarray, dst: np.ndarray, thr: float, seed: int):
    """A similarity from the point pair that most positions agree with (within `thr`): a start that gross outliers
    cannot drag, as least squares over all can be."""
    n = len(src)
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    rng = np.random.default_rng(seed)
    if len(pairs) > 2000:
        pairs = [pairs[k] for k in rng.choice(len(pairs), 2000, replace=False)]
    best, best_in = None, -1
    for i, j in pairs:
        if np.linalg.norm(src[i] - src[j]) < 1e-9:
            continue
        fit = _umeyama(src[[i, j]], dst[[i, j]])
        cnt = int((np.linalg.norm(_apply_fit(fit, src) - dst, axis=1) < thr).sum())
        if cnt > best_in:
            best, best_in = fit, cnt
    return best


def robust_similarity(src: np.ndarray, dst: np.ndarray, min_threshold: float, seed: int) -> dict:
    """Similarity dst ~ s R src + t (2-D or 3-D) as good as the GPS allows.

    Candidates: least squares over all positions, and a RANSAC start over point pairs. Each is refined by
    iterating: estimate the GPS noise sigma from the residuals (`noise_sigma`), call inliers the positions within
    the 99 % radius of that noise (never tighter than `min_threshold`), refit by least squares on them, until the
    inliers no longer change. The candidates (and plain least squares over all, so the result is never worse than
    it) are scored alike, by the mean of the squared residuals clipped at the final threshold (MSAC); least squares
    over all is kept unless a refined fit scores clearly better (`ROBUST_GAIN`). Returns the fit, sigma,
    threshold, the inlier mask and each candidate's score."""
    dims = src.shape[1]
    ls_all = _umeyama(src, dst)

    def refine(fit):
        inl = None
        for _ in range(20):
            res = _apply_fit(fit, src) - dst
            sigma = noise_sigma(res if inl is None else res[inl])
            new = np.linalg.norm(res, axis=1) < _inlier_radius(sigma, dims, min_threshold)
            if new.sum() < 3 or (inl is not None and np.array_equal(new, inl)):
                break
            inl = new
            fit = _umeyama(src[inl], dst[inl])
        return fit

    starts = {"least_squares_all": ls_all, "refined_least_squares": refine(ls_all)}
    pair = _ransac_pairs(src, dst, min_threshold, seed) if len(src) >= 3 else None
    if pair is not None:
        starts["refined_ransac"] = refine(pair)
    # One threshold for all candidates: from the noise left by the refined least-squares fit on its inliers.
    res0 = _apply_fit(starts["refined_least_squares"], src) - dst
    inl0 = np.linalg.norm(res0, axis=1) < _inlier_radius(noise_sigma(res0), dims, min_threshold)
    sigma = noise_sigma(res0[inl0] if inl0.sum() >= 3 else res0)
    thr = _inlier_radius(sigma, dims, min_threshold)
    scores = {}
    for name, fit in starts.items():
        r2 = (np.linalg.norm(_apply_fit(fit, src) - dst, axis=1)) ** 2
        scores[name] = float(np.sqrt(np.minimum(r2, thr ** 2).mean()))
    # Least squares is the efficient fit when the scatter is noise: a refined fit replaces it only when it explains
    # the positions clearly better (gross outliers), not for the last percent.
    best = min(scores, key=lambda k: scores[k])
    if scores[best] > ROBUST_GAIN * scores["least_squares_all"]:
        best = "least_squares_all"
    fit = starts[best]
    res = _apply_fit(fit, src) - dst
    inliers = np.linalg.norm(res, axis=1) < thr
    return {"fit": fit, "sigma": noise_sigma(res[inliers] if inliers.sum() >= 3 else res), "threshold": thr,
            "inliers": inliers, "chosen": best, "scores": scores}


def _trend(values: np.ndarray, times: np.ndarray) -> tuple[float, float, float]:
    """Linear fit of `values` against `times`: (change over the whole span, R^2, robust sigma of the residual)."""
    if len(values) < 3 or np.ptp(times) <= 0:
        return 0.0, 0.0, noise_sigma((values - np.median(values))[:, None]) if len(values) else 0.0
    slope, icpt = np.polyfit(times, values, 1)
    fit = slope * times + icpt
    ss = float(((values - values.mean()) ** 2).sum())
    r2 = 1.0 - float(((values - fit) ** 2).sum()) / ss if ss > 0 else 0.0
    return float(slope * np.ptp(times)), r2, noise_sigma((values - fit)[:, None])


def horizontal_similarity(rec, names: list[str], enu: np.ndarray, gimbal: dict, opts: ReconOptions):
    """The horizontal-only alignment: (Sim3d model -> ENU, up source, the plane fit of `robust_similarity`), or
    None: up from gravity, then scale, yaw and east/north offset from GPS, height from the median GPS altitude."""
    up, source = estimate_gravity(rec, gimbal, opts.seed)
    r0 = _rotation_to_z(up)
    centres = np.array([r0 @ rec.find_image_with_name(n).projection_center() for n in names])
    if len(centres) < 3 or np.ptp(centres[:, :2], axis=0).max() < 1e-9:
        return None
    plane = robust_similarity(centres[:, :2], enu[:, :2], opts.gps_ransac_max_error_m, opts.seed)
    scale, r2, t2 = plane["fit"]
    rot = np.eye(3)
    rot[:2, :2] = r2
    rot = rot @ r0
    tz = float(np.median(enu[:, 2]) - np.median(scale * centres[:, 2]))
    return _sim3(scale, rot, np.array([t2[0], t2[1], tz])), source, plane


def _residuals(sim, rec, names: list[str], enu: np.ndarray) -> np.ndarray:
    m = sim.matrix()
    c = np.array([rec.find_image_with_name(n).projection_center() for n in names])
    return (m[:, :3] @ c.T).T + m[:, 3] - enu


def _rmse(res: np.ndarray) -> float:
    return float(np.sqrt((res ** 2).sum(axis=1).mean())) if len(res) else 0.0


def choose_georeference(rec, names, enu, times, gimbal: dict, opts: ReconOptions):
    """Full 3-D or horizontal-only alignment: returns (sim or None, mode, facts dict).

    Both are fitted by `robust_similarity` (thresholds from the GPS noise estimated on the data). The horizontal
    one is taken when the GPS altitude minus the camera height trends with capture time (R^2 >=
    `altitude_drift_min_r2`, and a change over the flight of more than 3 x the altitude noise left around the
    trend, or 3 x `gps_ransac_max_error_m` when that is larger): whatever the horizontal noise."""
    facts: dict = {}
    centres = np.array([rec.find_image_with_name(n).projection_center() for n in names])
    full, full_fit = None, None
    if len(names) >= 3 and np.ptp(centres, axis=0).max() > 1e-9:
        full_fit = robust_similarity(centres, enu, opts.gps_ransac_max_error_m, opts.seed)
        s, r, t = full_fit["fit"]
        full = _sim3(s, r, t)
        res = _residuals(full, rec, names, enu)
        facts["full"] = {"rmse_m": _rmse(res), "horizontal_rmse_m": _rmse(res[:, :2]),
                         "vertical_rmse_m": _rmse(res[:, 2:]), "noise_m": full_fit["sigma"],
                         "inlier_threshold_m": full_fit["threshold"], "inliers": int(full_fit["inliers"].sum()),
                         "fit": full_fit["chosen"], "scores_m": full_fit["scores"]}
    horiz = horizontal_similarity(rec, names, enu, gimbal, opts)
    if horiz is None:
        return full, "full", facts
    hsim, up_source, plane = horiz
    res = _residuals(hsim, rec, names, enu)
    v = -res[:, 2]  # GPS altitude minus the camera height
    drift, r2, v_sigma = _trend(v, times)
    facts["horizontal"] = {"horizontal_rmse_m": _rmse(res[:, :2]),
                           "vertical_rmse_m": float(np.sqrt(((v - np.median(v)) ** 2).mean())),
                           "noise_m": plane["sigma"], "inlier_threshold_m": plane["threshold"],
                           "inliers": int(plane["inliers"].sum()), "fit": plane["chosen"], "scores_m": plane["scores"],
                           "altitude_trend_m": drift, "altitude_trend_r2": r2, "altitude_noise_m": v_sigma,
                           "up_estimate": up_source}
    significant = max(3.0 * v_sigma, 3.0 * opts.gps_ransac_max_error_m)
    drifting = abs(drift) > significant and r2 >= opts.altitude_drift_min_r2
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
        progress.warn(f"the GPS altitudes drift by {h['altitude_trend_m']:+.0f} m over the flight (R^2 "
                      f"{h['altitude_trend_r2']:.2f}) while the horizontal positions fit to "
                      f"{h['horizontal_rmse_m']:.2f} m: georeferenced horizontally only (up from {h['up_estimate']}, "
                      "height from the median altitude)")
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
    rmse = _rmse(d)
    # Outliers: beyond the inlier radius of the noise estimated for the chosen fit; in horizontal mode the
    # altitudes are not trusted, so they are judged in the plane.
    fit = facts[mode]
    judged = res if mode == "full" else h_res
    thr = fit["inlier_threshold_m"]
    inliers = judged < thr
    outliers = [{"image": im.name, "error_m": float(e)} for im, e in zip(reg, judged) if e >= thr]
    if outliers:
        progress.warn(f"{len(outliers)} of {len(reg)} images sit more than {thr:.1f} m (the 99 % radius of the GPS "
                      "noise estimated from the fit) from their GPS position"
                      + (" (bad GPS altitude?)" if mode == "full" else "") + ": "
                      + ", ".join(o["image"] for o in outliers[:5]))
    if mode == "full":
        noise_h, noise_v = noise_sigma(d[inliers, :2]), noise_sigma(d[inliers, 2:])
    else:
        noise_h, noise_v = fit["noise_m"], fit["altitude_noise_m"]
    progress.info(f"GPS noise estimated from the fit: {noise_h:.2f} m horizontally, {noise_v:.2f} m vertically "
                  f"(per axis); {int(inliers.sum())}/{len(reg)} images within {thr:.1f} m")
    frame = {"type": "enu", "origin_lat": origin[0], "origin_lon": origin[1], "origin_alt": origin[2],
             "georeference": mode,
             "gps_rmse_horizontal_m": _rmse(d[:, :2]),
             "gps_rmse_vertical_m": _rmse(d[:, 2:]),
             "gps_noise_horizontal_m": noise_h,
             "gps_noise_vertical_m": noise_v,
             "gps_inliers": int(inliers.sum()),
             "gps_inlier_threshold_m": thr,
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
