"""Each bad input gives a clear error naming the file and the fix (or a warning and a skip)."""

import io
from pathlib import Path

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


SHARED = Path(__file__).resolve().parents[2].parent / "shared" / "datasets"


def test_downscale_keeps_focal_prior_right(tmp_path):
    """COLMAP's focal prior of a downscaled copy equals the original's, scaled (real camera EXIF: Nikon D3200)."""
    import pycolmap

    from drone_sfm.images import prepare_images

    from conftest import Recorder

    originals = sorted((SHARED / "banana" / "images").glob("*.JPG"))[:2]
    assert originals, f"the shared datasets are expected at {SHARED}"
    src = copy_images(originals[0].parent, tmp_path / "src", {p.name for p in originals})
    prepare_images(src, tmp_path / "out", 400, 95, Recorder())
    for p in originals:
        full = pycolmap.infer_camera_from_image(str(p))
        small = pycolmap.infer_camera_from_image(str(tmp_path / "out" / p.name))
        assert small.width == 400
        assert abs(small.focal_length / small.width - full.focal_length / full.width) < 1e-3


def test_rescaled_exif_scales_focal_plane_tags():
    from drone_sfm.exif import rescaled_exif

    ex = Image.Exif()
    e = ex.get_ifd(0x8769)
    e[0xA20E], e[0xA20F], e[0xA002], e[0xA003] = 1000.0, 1000.0, 1600, 1200
    im = Image.new("RGB", (1600, 1200))
    im.info["exif"] = ex.tobytes()
    buf = io.BytesIO()
    im.save(buf, format="JPEG", exif=ex.tobytes())
    out = Image.Exif()
    out.load(rescaled_exif(Image.open(io.BytesIO(buf.getvalue())), 0.25))
    ifd = out.get_ifd(0x8769)
    assert abs(float(ifd[0xA20E]) - 250.0) < 1e-6 and abs(float(ifd[0xA20F]) - 250.0) < 1e-6
    assert (ifd[0xA002], ifd[0xA003]) == (400, 300)
    assert out[0x0112] == 1
