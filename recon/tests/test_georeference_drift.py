"""A georeference that survives consumer GPS: the shipped brighton photos with their EXIF altitudes rewritten to climb
100 m over the flight (the drone flew level) come back horizontal-only, with the horizontal fit and the up direction
of the clean run; with 10 m of horizontal scatter (RMS) written into their positions as well, the frame is still
recovered (about 3 min on 2 cores)."""

from pathlib import Path

import numpy as np
import pycolmap
import pytest
from PIL import Image

from drone_sfm.config import ReconOptions
from drone_sfm.exif import GPS_IFD, read_exif
from drone_sfm.georeference import _umeyama
from drone_sfm.pipeline import reconstruct

from conftest import Recorder

SHIPPED = Path(__file__).resolve().parents[2] / "datasets" / "brighton_beach" / "images"
OPTS = dict(max_image_size=800)


def _shift_dms(dms, ref: str, metres: float, metres_per_degree: float):
    """A degrees/minutes/seconds EXIF coordinate moved by `metres` north or east."""
    value = float(dms[0]) + float(dms[1]) / 60.0 + float(dms[2]) / 3600.0
    value += (-1.0 if ref.strip("\x00").upper() in ("S", "W") else 1.0) * metres / metres_per_degree
    deg = int(value)
    minutes = int((value - deg) * 60.0)
    return (float(deg), float(minutes), (value - deg - minutes / 60.0) * 3600.0)


def drifted_copy(src: Path, dst: Path, climb_m: float, horizontal_rms_m: float = 0.0, seed: int = 7) -> np.ndarray:
    """Copy the photos, adding to each EXIF altitude `climb_m` times its fraction of the flight's duration and to
    its position Gaussian scatter of `horizontal_rms_m` RMS (per axis: that over sqrt 2), drawn from `seed`.
    Returns the east/north offsets written (N x 2)."""
    dst.mkdir(parents=True)
    paths = sorted(src.glob("*.JPG"))
    times = [read_exif(Image.open(p)).timestamp for p in paths]
    t0, t1 = min(times), max(times)
    rng = np.random.default_rng(seed)
    offsets = []
    for p, t in zip(paths, times):
        img = Image.open(p)
        ex = img.getexif()
        gps = ex.get_ifd(GPS_IFD)
        gps[6] = float(gps[6]) + climb_m * (t - t0) / (t1 - t0)
        if horizontal_rms_m > 0:
            north, east = rng.normal(0.0, horizontal_rms_m / np.sqrt(2.0), 2)
            offsets.append((east, north))
            lat = float(gps[2][0])
            gps[2] = _shift_dms(gps[2], str(gps.get(1, "N")), north, 111_320.0)
            gps[4] = _shift_dms(gps[4], str(gps.get(3, "E")), east, 111_320.0 * np.cos(np.radians(lat)))
        img.save(dst / p.name, exif=ex.tobytes(), quality=98)
    return np.array(offsets).reshape(-1, 2)


def _world_up_in_cameras(site: Path) -> dict[str, np.ndarray]:
    rec = pycolmap.Reconstruction(str(site / "sparse/0"))
    return {im.name: im.cam_from_world().rotation.matrix()[:, 2] for im in rec.images.values()}


@pytest.fixture(scope="module")
def clean_and_drifted(tmp_path_factory):
    if not SHIPPED.is_dir():
        pytest.fail(f"the shipped dataset is expected at {SHIPPED}")
    tmp = tmp_path_factory.mktemp("drift")
    drifted_copy(SHIPPED, tmp / "drift_images", 100.0)
    clean = reconstruct(SHIPPED, tmp / "clean", ReconOptions(**OPTS), Recorder())
    rec = Recorder()
    drift = reconstruct(tmp / "drift_images", tmp / "drift", ReconOptions(**OPTS), rec)
    return (tmp / "clean", clean), (tmp / "drift", drift, rec)


@pytest.fixture(scope="module")
def noisy(clean_and_drifted, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("noisy")
    offsets = drifted_copy(SHIPPED, tmp / "images", 100.0, horizontal_rms_m=10.0)
    return tmp / "site", reconstruct(tmp / "images", tmp / "site", ReconOptions(**OPTS), Recorder()), offsets


def _centres_enu(site: Path, frame: dict, origin: dict) -> dict[str, np.ndarray]:
    """Camera centres in the ENU frame of `origin` (another run's frame), from `site` in its own `frame`."""
    rec = pycolmap.Reconstruction(str(site / "sparse/0"))
    gps = pycolmap.GPSTransform(pycolmap.GPSTransformEllipsoid.WGS84)
    lla = np.array([[frame["origin_lat"], frame["origin_lon"], frame["origin_alt"]]])
    shift = np.asarray(gps.ellipsoid_to_enu(lla, origin["origin_lat"], origin["origin_lon"], origin["origin_alt"]))[0]
    return {im.name: im.projection_center() + shift for im in rec.images.values()}


def test_clean_survey_keeps_the_full_georeference(clean_and_drifted):
    (_, clean), _ = clean_and_drifted
    assert clean["frame"]["georeference"] == "full"
    assert clean["gps_rmse_m"] <= 0.5


def test_drifting_altitude_falls_back_to_horizontal(clean_and_drifted):
    (clean_site, clean), (drift_site, drift, rec) = clean_and_drifted
    f = drift["frame"]
    assert f["type"] == "enu" and f["georeference"] == "horizontal"
    assert f["gps_rmse_horizontal_m"] <= 0.5
    assert f["gps_rmse_vertical_m"] > 10.0
    assert any("drift" in w and "horizontally" in w for w in rec.warnings())
    assert drift["gps_outliers"] == []
    up_clean, up_drift = _world_up_in_cameras(clean_site), _world_up_in_cameras(drift_site)
    angles = [np.degrees(np.arccos(np.clip(up_clean[n] @ up_drift[n], -1, 1))) for n in up_clean]
    assert max(angles) < 1.0, angles


def test_consumer_gps_scatter_and_drift_still_give_the_frame(clean_and_drifted, noisy):
    """10 m of horizontal scatter and a 100 m climb: horizontal-only, the noise estimated near what was written, no
    image flagged, up within 1 degree, and scale and position as close as the GPS allows. 18 positions over a 90 m
    strip with 7.1 m of scatter per axis leave errors no fit can see: the mean of the scatter shifts the frame (2.4 m
    expected; this draw's: 4.7 m) and its correlation with the positions scales it (5 % expected): so the frame must
    match, within 0.5 m and 0.5 %, the least-squares fit of the clean run's centres to the scattered positions."""
    (clean_site, clean), _ = clean_and_drifted
    noisy_site, report, written = noisy
    f = report["frame"]
    assert f["georeference"] == "horizontal", f
    assert 4.0 < f["gps_noise_horizontal_m"] < 12.0, f["gps_noise_horizontal_m"]
    assert report["gps_outliers"] == [], report["gps_outliers"]
    a = _centres_enu(clean_site, clean["frame"], clean["frame"])
    b = _centres_enu(noisy_site, f, clean["frame"])
    names = sorted(set(a) & set(b))
    pa, pb = np.array([a[n] for n in names]), np.array([b[n] for n in names])
    assert len(names) == len(written)
    # The best any fit can do: the clean centres (0.4 m from their GPS) fitted to the scattered positions.
    scale, rot, shift = _umeyama(pa[:, :2], pa[:, :2] + written)
    ideal = (scale * (rot @ pa[:, :2].T)).T + shift
    offset = pb[:, :2].mean(axis=0) - ideal.mean(axis=0)
    assert np.linalg.norm(offset) < 0.5, (offset, pb[:, :2].mean(axis=0) - pa[:, :2].mean(axis=0))
    spread = lambda p: np.sqrt(((p - p.mean(axis=0)) ** 2).sum(axis=1).mean())
    assert abs(spread(pb[:, :2]) / spread(ideal) - 1.0) < 0.005, (spread(pb[:, :2]) / spread(pa[:, :2]), scale)
    up_clean, up_noisy = _world_up_in_cameras(clean_site), _world_up_in_cameras(noisy_site)
    angles = [np.degrees(np.arccos(np.clip(up_clean[n] @ up_noisy[n], -1, 1))) for n in names]
    assert max(angles) < 1.0, angles
