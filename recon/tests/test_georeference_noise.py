"""The camera-centre to GPS similarity on synthetic positions with known noise: consumer-grade scatter, gross
outliers, and the check that the fit is never worse than plain least squares over all positions."""

import numpy as np

from drone_sfm.georeference import _apply_fit, _umeyama, noise_sigma, robust_similarity


def _survey(n: int, seed: int):
    """Camera centres of a 300 m x 200 m survey in model units and their true ENU positions (scale 2.5, a yaw)."""
    rng = np.random.default_rng(seed)
    model = np.column_stack([rng.uniform(0, 120, n), rng.uniform(0, 80, n), rng.normal(0, 0.5, n)])
    yaw = np.radians(37.0)
    r = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    truth = (2.5, r, np.array([-150.0, 40.0, 60.0]))
    return model, _apply_fit(truth, model), truth, rng


def test_consumer_gps_noise_is_estimated_and_every_image_kept():
    model, enu, truth, rng = _survey(75, 1)
    gps = enu + np.column_stack([rng.normal(0, 10.0, (75, 2)), rng.normal(0, 4.0, 75)])
    r = robust_similarity(model, gps, 3.0, 0)
    sigma_h = noise_sigma((_apply_fit(r["fit"], model) - gps)[:, :2])
    assert 8.0 < sigma_h < 12.5, sigma_h
    # A 3 m threshold (survey-grade GPS) would call most of them outliers; the estimated noise keeps them all.
    assert r["inliers"].sum() >= 73, r["inliers"].sum()
    ls = _umeyama(model, gps)
    assert np.allclose(_apply_fit(r["fit"], model), _apply_fit(ls, model), atol=1e-9)
    assert r["chosen"] == "least_squares_all", "noise alone: least squares over all is the fit"


def test_gross_outliers_are_found_and_left_out():
    model, enu, truth, rng = _survey(40, 2)
    gps = enu + rng.normal(0, 0.3, enu.shape)
    bad = [3, 11, 19, 27, 35]
    gps[bad] += np.array([180.0, -120.0, 40.0])
    r = robust_similarity(model, gps, 3.0, 0)
    assert sorted(np.flatnonzero(~r["inliers"])) == bad
    err = np.linalg.norm(_apply_fit(r["fit"], model) - enu, axis=1)
    assert err.max() < 1.0, err.max()
    assert r["scores"][r["chosen"]] < 0.5 * r["scores"]["least_squares_all"]


def test_the_threshold_never_goes_below_the_floor_on_clean_gps():
    model, enu, _, rng = _survey(18, 3)
    gps = enu + rng.normal(0, 0.05, enu.shape)
    r = robust_similarity(model, gps, 3.0, 0)
    assert r["threshold"] == 3.0 and r["inliers"].all()


def test_two_dimensional_fits_work_alike():
    model, enu, _, rng = _survey(30, 4)
    gps = enu[:, :2] + rng.normal(0, 6.0, (30, 2))
    r = robust_similarity(model[:, :2], gps, 3.0, 0)
    assert r["inliers"].sum() >= 29
    assert abs(r["fit"][0] - 2.5) < 0.1
