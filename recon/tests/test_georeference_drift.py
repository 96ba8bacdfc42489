"""A georeference that survives drifting GPS altitudes: the shipped brighton photos with their EXIF altitudes
rewritten to climb 100 m over the flight (the drone flew level) come back horizontal-only, with the horizontal fit
and the up direction of the clean run (about 2 min on 2 cores)."""

from pathlib import Path

import numpy as np
import pycolmap
import pytest
from PIL import Image

from drone_sfm.config import ReconOptions
from drone_sfm.exif import GPS_IFD, read_exif
from drone_sfm.pipeline import reconstruct

from conftest import Recorder

SHIPPED = Path(__file__).resolve().parents[2] / "datasets" / "brighton_beach" / "images"
OPTS = dict(max_image_size=800)


def drifted_copy(src: Path, dst: Path, climb_m: float) -> None:
    """Copy the photos, adding to each EXIF altitude `climb_m` times its fraction of the flight's duration."""
    dst.mkdir(parents=True)
    paths = sorted(src.glob("*.JPG"))
    times = [read_exif(Image.open(p)).timestamp for p in paths]
    t0, t1 = min(times), max(times)
    for p, t in zip(paths, times):
        img = Image.open(p)
        ex = img.getexif()
        gps = ex.get_ifd(GPS_IFD)
        gps[6] = float(gps[6]) + climb_m * (t - t0) / (t1 - t0)
        img.save(dst / p.name, exif=ex.tobytes(), quality=98)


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
