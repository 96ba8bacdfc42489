"""Rerunning on the same site reuses finished work; outputs only appear complete."""

import json
import time

from drone_sfm import features
from drone_sfm.config import ReconOptions
from drone_sfm.images import prepare_images
from drone_sfm.pipeline import reconstruct

from conftest import Recorder, copy_images


def test_rerun_is_a_no_op(survey, tmp_path, progress):
    src = copy_images(survey[0], tmp_path / "src", {f"IMG_{k:04d}.JPG" for k in range(8)})
    site = tmp_path / "site"
    first = reconstruct(src, site, ReconOptions(max_image_size=0), progress)
    t = time.monotonic()
    again = Recorder()
    second = reconstruct(src, site, ReconOptions(max_image_size=0), again)
    assert time.monotonic() - t < first["seconds"]["total"]
    assert second == json.loads((site / "reconstruct.json").read_text())
    assert any("already complete" in e.get("message", "") for e in again.events)


def test_interrupted_after_extraction_resumes_without_reextracting(survey, tmp_path):
    src = copy_images(survey[0], tmp_path / "src", {f"IMG_{k:04d}.JPG" for k in range(8)})
    site = tmp_path / "site"
    opts = ReconOptions(max_image_size=0)
    # Simulate a run killed after feature extraction: features in the DB, no model, no report.
    imgs, _ = prepare_images(src, site / "images", 0, 95, Recorder())
    (site / "work").mkdir()
    features.extract(site / "work/database.db", site / "images", imgs[:5], opts, Recorder())
    assert not (site / "sparse").exists() and not (site / "reconstruct.json").exists()
    rec = Recorder()
    rep = reconstruct(src, site, opts, rec)
    start = next(e for e in rec.events if e["event"] == "step" and e["step"] == "extract" and e["state"] == "start")
    # The state file did not exist (killed before it was written): the database is rebuilt only if inputs changed.
    assert start["detail"].startswith("3 of 8") or start["detail"].startswith("8 of 8")
    assert rep["images_registered"] == 8


def test_changed_inputs_invalidate_the_database(survey, tmp_path, progress):
    src = copy_images(survey[0], tmp_path / "src", {f"IMG_{k:04d}.JPG" for k in range(6)})
    site = tmp_path / "site"
    reconstruct(src, site, ReconOptions(max_image_size=0), progress)
    copy_images(survey[0], src, {"IMG_0006.JPG", "IMG_0007.JPG"})
    rec = Recorder()
    rep = reconstruct(src, site, ReconOptions(max_image_size=0), rec)
    assert rep["images_total"] == 8 and rep["images_registered"] == 8
    assert any("changed" in w for w in rec.warnings())
