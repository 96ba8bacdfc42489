"""Each bad input gives a clear error naming the file and the fix (or a warning and a skip)."""

import shutil

import numpy as np
import pytest
from PIL import Image

from drone_sfm.cli import main
from drone_sfm.config import ReconOptions
from drone_sfm.errors import ReconError
from drone_sfm.pipeline import reconstruct

from conftest import copy_images


def _err(tmp_path, src, progress, **kw) -> ReconError:
    with pytest.raises(ReconError) as e:
        reconstruct(src, tmp_path / "site", ReconOptions(**kw), progress)
    return e.value


def test_missing_folder(tmp_path, progress):
    e = _err(tmp_path, tmp_path / "nope", progress)
    assert e.code == "missing_folder" and "nope" in e.message and e.hint


def test_empty_folder(tmp_path, progress):
    (tmp_path / "empty").mkdir()
    e = _err(tmp_path, tmp_path / "empty", progress)
    assert e.code == "empty_folder" and "empty" in e.message


def test_folder_without_images(tmp_path, progress):
    d = tmp_path / "docs"
    d.mkdir()
    (d / "Readme.txt").write_text("hello")
    e = _err(tmp_path, d, progress)
    assert e.code == "no_images" and ".jpg" in e.hint


def test_single_image(survey, tmp_path, progress):
    src = copy_images(survey[0], tmp_path / "one", {"IMG_0000.JPG"})
    e = _err(tmp_path, src, progress)
    assert e.code == "single_image" and "IMG_0000.JPG" in e.message and "at least 2" in e.hint


def test_all_images_corrupt(tmp_path, progress):
    d = tmp_path / "bad"
    d.mkdir()
    (d / "a.jpg").write_bytes(b"")
    (d / "b.jpg").write_bytes(b"\xff\xd8\xff\xe0 not a jpeg")
    e = _err(tmp_path, d, progress)
    assert e.code == "no_readable_images"


def test_truncated_and_empty_jpegs_are_skipped_with_a_warning(survey, tmp_path, progress):
    src = copy_images(survey[0], tmp_path / "src")
    data = (src / "IMG_0003.JPG").read_bytes()
    (src / "IMG_0003.JPG").write_bytes(data[: len(data) // 3])
    (src / "IMG_0007.JPG").write_bytes(b"")
    rep = reconstruct(src, tmp_path / "site", ReconOptions(max_image_size=0), progress)
    skipped = {s["file"].rsplit("/", 1)[-1] for s in rep["images_skipped"]}
    assert skipped == {"IMG_0003.JPG", "IMG_0007.JPG"}
    assert any("IMG_0003.JPG" in w for w in progress.warnings())
    assert rep["images_total"] == 14 and rep["images_registered"] == 14


def test_images_that_do_not_overlap(tmp_path, progress):
    d = tmp_path / "noise"
    d.mkdir()
    rng = np.random.default_rng(0)
    for k in range(4):
        Image.fromarray((rng.random((240, 320, 3)) * 255).astype(np.uint8)).save(d / f"n{k}.jpg", quality=95)
    e = _err(tmp_path, d, progress)
    assert e.code == "no_model"
    assert "image pairs" in e.message and "overlap" in e.hint
    # What was computed is kept: the feature database survives for a rerun.
    assert (tmp_path / "site/work/database.db").exists()
    assert not (tmp_path / "site/reconstruct.json").exists()


def test_bad_option_names_the_field(survey, tmp_path, progress):
    e = _err(tmp_path, survey[0], progress, matcher="vocab")
    assert e.code == "bad_option" and "matcher" in e.message and "exhaustive" in e.hint


def test_cli_exit_code_and_json_error(tmp_path, capsys):
    rc = main(["reconstruct", str(tmp_path / "missing"), "-o", str(tmp_path / "s"), "--progress", "json"])
    assert rc == 2
    out = capsys.readouterr().out.strip().splitlines()
    assert '"code": "missing_folder"' in out[-1]


def test_downscale_keeps_focal_prior_right(tmp_path):
    """A focal-plane-resolution camera downscaled 4x must still give COLMAP the right focal prior."""
    import pycolmap

    from drone_sfm.images import prepare_images

    from conftest import Recorder

    src = tmp_path / "src"
    src.mkdir()
    w, h = 1600, 1200
    ex = Image.Exif()
    ex[0x010F], ex[0x0110] = "Canon", "Canon EOS 5D"
    e = ex.get_ifd(0x8769)
    # 20 mm lens, sensor 36 mm wide -> 1600 / 36 px per mm -> f = 888.9 px at full size.
    e[0x920A] = 20.0
    e[0xA20E] = w / 36.0 * 25.4  # FocalPlaneXResolution in pixels per inch
    e[0xA20F] = w / 36.0 * 25.4
    e[0xA210] = 2
    e[0xA002], e[0xA003] = w, h
    rng = np.random.default_rng(0)
    Image.fromarray((rng.random((h, w, 3)) * 255).astype(np.uint8)).save(src / "a.jpg", exif=ex.tobytes())
    prepare_images(src, tmp_path / "out", 400, 95, Recorder())
    cam = pycolmap.infer_camera_from_image(str(tmp_path / "out/a.jpg"))
    assert abs(cam.focal_length - 888.9 / 4) < 2.0, cam.focal_length
    shutil.rmtree(tmp_path / "out")
