"""End-to-end reconstruction of synthetic surveys with known poses."""

import json

import numpy as np
import pycolmap

from drone_sfm.config import ReconOptions
from drone_sfm.pipeline import reconstruct


def _rot_err_deg(r1, r2):
    c = (np.trace(np.asarray(r1) @ np.asarray(r2).T) - 1) / 2
    return float(np.degrees(np.arccos(np.clip(c, -1, 1))))


def test_gps_survey_metric_enu_within_tight_pose_bounds(survey, tmp_path, progress):
    images, gt = survey
    site = tmp_path / "site"
    rep = reconstruct(images, site, ReconOptions(max_image_size=0), progress)
    assert rep["images_registered"] == rep["images_total"] == 16
    assert rep["frame"]["type"] == "enu"
    assert rep["gps_rmse_m"] < 0.05
    assert rep["mean_reprojection_error_px"] < 0.5
    assert rep["matcher"] == "exhaustive" and rep["mapper"] == "incremental"
    # The recorded origin is geodetic; ground truth is ENU about gt["origin"]: convert through WGS84.
    o = rep["frame"]
    gps = pycolmap.GPSTransform(pycolmap.GPSTransformEllipsoid.WGS84)
    rec = pycolmap.Reconstruction(str(site / "sparse/0"))
    for name, g in gt["images"].items():
        im = rec.find_image_with_name(name)
        lla = gps.enu_to_ellipsoid(np.array([g["centre_enu"]]), *gt["origin"])
        want = gps.ellipsoid_to_enu(lla, o["origin_lat"], o["origin_lon"], o["origin_alt"])[0]
        assert np.linalg.norm(im.projection_center() - want) < 0.05, name
        # Frames share orientation (both ENU) to well under a degree.
        assert _rot_err_deg(im.cam_from_world().rotation.matrix(), g["R_cam_from_world"]) < 0.3, name
    # Ground (z = 0 in the synthetic scene) sits near z = 0 of the site frame.
    assert abs(o["origin_alt"] - gt["origin"][2]) < 0.1
    cam = next(iter(rec.cameras.values()))
    assert abs(cam.focal_length - gt["focal_px"]) / gt["focal_px"] < 0.01
    for f in ("sparse/0/cameras.bin", "sparse/0/images.bin", "sparse/0/points3D.bin", "sparse_txt/images.txt",
              "points.ply", "reconstruct.json"):
        assert (site / f).is_file(), f
    saved = json.loads((site / "reconstruct.json").read_text())
    for key in ("images_total", "images_registered", "points3d", "mean_reprojection_error_px", "mean_track_length",
                "gps_rmse_m", "frame", "matcher", "mapper", "seconds", "options"):
        assert key in saved, key


def test_no_gps_arbitrary_frame_and_up_estimate(survey_no_gps, tmp_path, progress):
    images, gt = survey_no_gps
    site = tmp_path / "site"
    rep = reconstruct(images, site, ReconOptions(max_image_size=0), progress)
    assert rep["images_registered"] == 12
    assert rep["frame"]["type"] == "arbitrary"
    assert rep["gps_rmse_m"] is None
    rec = pycolmap.Reconstruction(str(site / "sparse/0"))
    # Up is +z: the ground truth's world z (up) in camera axes must agree with the model's +z in camera axes.
    errs = []
    for name, g in gt["images"].items():
        im = rec.find_image_with_name(name)
        up_model = im.cam_from_world().rotation.matrix() @ np.array([0, 0, 1.0])
        up_true = np.asarray(g["R_cam_from_world"]) @ np.array([0, 0, 1.0])
        errs.append(np.degrees(np.arccos(np.clip(up_model @ up_true, -1, 1))))
    assert max(errs) < 2.0, errs
    # Relative poses: centres match the ground truth up to one similarity.
    src = np.array([rec.find_image_with_name(n).projection_center() for n in gt["images"]])
    dst = np.array([g["centre_enu"] for g in gt["images"].values()])
    s_src, s_dst = src - src.mean(0), dst - dst.mean(0)
    scale = np.sqrt((s_dst ** 2).sum() / (s_src ** 2).sum())
    u, _, vt = np.linalg.svd(s_dst.T @ s_src)
    r = u @ np.diag([1, 1, np.linalg.det(u @ vt)]) @ vt
    resid = np.linalg.norm(scale * s_src @ r.T - s_dst, axis=1)
    assert resid.max() < 0.05


def test_mixed_cameras_get_one_camera_each(survey, tmp_path, progress):
    from PIL import Image

    images, _ = survey
    src = tmp_path / "mixed"
    src.mkdir()
    for k, p in enumerate(sorted(images.iterdir())):
        im = Image.open(p)
        ex = im.getexif()
        if k % 2:
            ex[0x0110] = "OTHER-CAM"
        im.save(src / p.name, quality=95, exif=ex.tobytes())
    rep = reconstruct(src, tmp_path / "site", ReconOptions(max_image_size=0), progress)
    assert rep["cameras"] == 2
    assert rep["images_registered"] == 16
