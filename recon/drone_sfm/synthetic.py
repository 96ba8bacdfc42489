"""Synthetic photo sets with known poses, for tests and demos.

A textured ground plane (z = 0) with box "buildings", ray-cast from pinhole cameras of a nadir/oblique survey grid.
Images are JPEGs with EXIF (make/model, 35 mm focal length, optional GPS), and `ground_truth.json` records the
intrinsics, the camera-from-world poses (COLMAP convention, world = ENU metres) and the geodetic origin.
"""

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image

GPS_IFD = 0x8825


@dataclass
class SurveySpec:
    rows: int = 4
    cols: int = 4
    spacing_m: float = 6.0
    altitude_m: float = 25.0
    tilt_deg: float = 10.0
    width: int = 480
    height: int = 360
    focal_px: float = 400.0
    seed: int = 1
    origin: tuple = (47.3769, 8.5417, 400.0)  # lat, lon, alt of the ENU origin
    gps: bool = True
    make: str = "SWARMTWIN"
    model: str = "SYNTH-CAM"
    boxes: list = field(default_factory=lambda: [
        ((-6.0, -4.0, 0.0), (-1.0, 2.0, 6.0)),
        ((3.0, 2.0, 0.0), (8.0, 6.0, 4.0)),
        ((2.0, -9.0, 0.0), (5.0, -5.0, 8.0)),
    ])


def _texture(rng: np.random.Generator, size: int = 1024) -> np.ndarray:
    """Multi-scale colour noise (rich in corners, so SIFT finds distinct features everywhere)."""
    tex = np.zeros((size, size, 3))
    for cells, amp in ((8, 0.5), (32, 0.3), (128, 0.2), (512, 0.15)):
        g = rng.random((cells, cells, 3))
        rep = size // cells
        tex += amp * np.kron(g, np.ones((rep, rep, 1)))
    tex -= tex.min()
    tex /= tex.max()
    return tex


def _sample(tex: np.ndarray, u: np.ndarray, v: np.ndarray, metres_per_tex: float = 40.0) -> np.ndarray:
    n = tex.shape[0]
    x = (u / metres_per_tex % 1.0) * (n - 1)
    y = (v / metres_per_tex % 1.0) * (n - 1)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    x1, y1 = np.minimum(x0 + 1, n - 1), np.minimum(y0 + 1, n - 1)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]
    return (tex[y0, x0] * (1 - fx) * (1 - fy) + tex[y0, x1] * fx * (1 - fy)
            + tex[y1, x0] * (1 - fx) * fy + tex[y1, x1] * fx * fy)


def _rot(axis: str, deg: float) -> np.ndarray:
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def survey_poses(spec: SurveySpec, rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray]]:
    """(R_world_from_cam, centre) per image, serpentine order. Camera axes: OpenCV (x right, y down, z forward)."""
    nadir = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])  # columns: cam x = east, y = south, z = down
    poses = []
    for r in range(spec.rows):
        cols = range(spec.cols) if r % 2 == 0 else reversed(range(spec.cols))
        for c in cols:
            centre = np.array([(c - (spec.cols - 1) / 2) * spec.spacing_m, (r - (spec.rows - 1) / 2) * spec.spacing_m,
                               spec.altitude_m + rng.normal(0, 0.5)])
            tilt = _rot("x", rng.uniform(-spec.tilt_deg, spec.tilt_deg)) @ _rot("y", rng.uniform(-spec.tilt_deg,
                                                                                                spec.tilt_deg))
            yaw = _rot("z", rng.uniform(-15, 15))
            poses.append((yaw @ tilt @ nadir, centre))
    return poses


def render(spec: SurveySpec, tex: np.ndarray, r_wc: np.ndarray, centre: np.ndarray) -> np.ndarray:
    w, h, f = spec.width, spec.height, spec.focal_px
    u, v = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    d_cam = np.stack([(u - w / 2) / f, (v - h / 2) / f, np.ones_like(u)], axis=-1)
    d = d_cam @ r_wc.T
    t_best = np.where(d[..., 2] < -1e-9, -centre[2] / np.minimum(d[..., 2], -1e-9), np.inf)
    p = centre + d * t_best[..., None]
    colour = _sample(tex, p[..., 0], p[..., 1])
    for k, (lo, hi) in enumerate(spec.boxes):
        lo, hi = np.array(lo), np.array(hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (lo - centre) / d
            t2 = (hi - centre) / d
        tmin = np.nanmax(np.minimum(t1, t2), axis=-1)
        tmax = np.nanmin(np.maximum(t1, t2), axis=-1)
        hit = (tmax >= tmin) & (tmin > 0) & (tmin < t_best)
        if not hit.any():
            continue
        face = np.argmax(np.minimum(t1, t2), axis=-1)
        q = centre + d * tmin[..., None]
        # Texture coordinates: the two coordinates along the face, offset per box and face.
        uu = np.where(face == 0, q[..., 1], q[..., 0]) + 13.0 * k
        vv = np.where(face == 2, q[..., 1], q[..., 2]) + 7.0 * face + 3.0 * k
        shade = np.choose(face, [0.8, 0.65, 1.0])[..., None]
        c = _sample(tex, uu, vv) * shade
        colour = np.where(hit[..., None], c, colour)
        t_best = np.where(hit, tmin, t_best)
    return (np.clip(colour, 0, 1) * 255).astype(np.uint8)


def _dms(deg: float):
    deg = abs(deg)
    d = int(deg)
    m = int((deg - d) * 60)
    s = (deg - d - m / 60) * 3600
    return (float(d), float(m), round(s, 6))


def exif_bytes(spec: SurveySpec, lla: np.ndarray | None) -> bytes:
    ex = Image.Exif()
    ex[0x010F] = spec.make
    ex[0x0110] = spec.model
    eifd = ex.get_ifd(0x8769)
    eifd[0xA405] = int(round(spec.focal_px * 36.0 / max(spec.width, spec.height)))  # 35 mm equivalent focal
    eifd[0x920A] = 4.0
    if lla is not None:
        lat, lon, alt = lla
        ex[GPS_IFD] = {0: b"\x02\x03\x00\x00", 1: "N" if lat >= 0 else "S", 2: _dms(lat),
                       3: "E" if lon >= 0 else "W", 4: _dms(lon), 5: 0, 6: float(round(alt, 3))}
    return ex.tobytes()


def make_survey(out: Path, spec: SurveySpec | None = None) -> dict:
    """Render the survey into `out/images` and write `out/ground_truth.json`; returns the ground truth."""
    import pycolmap

    spec = spec or SurveySpec()
    rng = np.random.default_rng(spec.seed)
    tex = _texture(rng)
    img_dir = out / "images"
    img_dir.mkdir(parents=True, exist_ok=True)
    poses = survey_poses(spec, rng)
    centres = np.array([c for _, c in poses])
    lla = pycolmap.GPSTransform(pycolmap.GPSTransformEllipsoid.WGS84).enu_to_ellipsoid(centres, *spec.origin)
    gt = {"origin": list(spec.origin), "width": spec.width, "height": spec.height, "focal_px": spec.focal_px,
          "images": {}}
    for k, ((r_wc, c), g) in enumerate(zip(poses, lla)):
        name = f"IMG_{k:04d}.JPG"
        pix = render(spec, tex, r_wc, c)
        Image.fromarray(pix).save(img_dir / name, quality=95, exif=exif_bytes(spec, g if spec.gps else None))
        r_cw = r_wc.T
        gt["images"][name] = {"R_cam_from_world": r_cw.tolist(), "t_cam_from_world": (-r_cw @ c).tolist(),
                              "centre_enu": c.tolist(), "gps_lla": [float(x) for x in g]}
    (out / "ground_truth.json").write_text(json.dumps(gt, indent=1))
    return gt
