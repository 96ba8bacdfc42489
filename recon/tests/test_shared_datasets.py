"""The real photo sets in ../shared/datasets, with the automatic choices and no flags (about 2.5 min on 2 cores)."""

from pathlib import Path

import pytest

from drone_sfm.config import ReconOptions
from drone_sfm.pipeline import reconstruct

from conftest import Recorder

SHARED = Path(__file__).resolve().parents[2].parent / "shared" / "datasets"


def _run(name, tmp_path):
    images = SHARED / name / "images"
    if not images.is_dir():
        pytest.fail(f"the shared datasets are expected at {SHARED} (beside the repository)")
    return reconstruct(images, tmp_path / name, ReconOptions(), Recorder())


def test_brighton_beach_metric_enu(tmp_path):
    rep = _run("brighton_beach", tmp_path)
    assert rep["images_registered"] == rep["images_total"] == 18
    assert rep["frame"]["type"] == "enu"
    assert rep["gps_rmse_m"] <= 0.5
    assert rep["mean_reprojection_error_px"] < 1.0


def test_banana_registered_means_supported(tmp_path):
    """Incremental mapping registers 15/16; the global mapper also poses DSC_0434, but with no triangulated point
    and its centre ~30,000 units from the others: it is dropped, so 15 supported images remain."""
    rep = _run("banana", tmp_path)
    assert rep["images_total"] == 16
    assert rep["images_registered"] == 15
    assert [u["image"] for u in rep["unregistered_images"]] == ["DSC_0434.JPG"]
    assert rep["unregistered_images"][0]["reason"]
    assert rep["frame"]["type"] == "arbitrary"


def test_lund_forward_motion_all_registered(tmp_path):
    rep = _run("lund", tmp_path)
    assert rep["images_registered"] == rep["images_total"] == 29
    assert rep["matcher"] == "sequential"
    assert rep["frame"]["type"] == "enu"


def test_caliterra_consumer_gps_is_georeferenced_as_well_as_it_allows(tmp_path):
    """A consumer camera's own GPS (about 12 m of scatter per axis, the altitude climbing 118 m in a level flight):
    horizontal-only, the horizontal fit no worse than plain least squares of the level flight over all images, and
    fewer than 10 % of the images flagged (a 3 m threshold flagged 67 of 75). Downscaled to 800 px for time."""
    images = SHARED / "caliterra" / "images"
    if not images.is_dir():
        pytest.fail(f"the shared datasets are expected at {SHARED} (beside the repository)")
    rep = reconstruct(images, tmp_path / "caliterra", ReconOptions(max_image_size=800), Recorder())
    f = rep["frame"]
    assert rep["images_registered"] == rep["images_total"] == 75
    assert f["georeference"] == "horizontal", f
    h = f["alignment"]["horizontal"]
    assert h["altitude_trend_m"] > 80 and h["altitude_trend_r2"] > 0.9, h
    assert 5.0 < f["gps_noise_horizontal_m"] < 20.0, f
    assert len(rep["gps_outliers"]) < 0.1 * 75, rep["gps_outliers"]
    assert f["gps_inliers"] == 75 - len(rep["gps_outliers"])
    assert f["gps_rmse_horizontal_m"] <= 18.0, f
    # Scatter without gross outliers: the fit is least squares of the level flight over all images itself.
    assert h["fit"] == "least_squares_all", h
