"""Image screening: heavily blurred, clipped and black copies of shipped photos are named and dropped; slightly
blurred and dark ones are kept and flagged under `auto` (they still register) and dropped under `strict`; the clean
photos are all kept; `off` keeps everything; the drop budget is respected."""

from pathlib import Path

import cv2
import numpy as np
import pytest

from drone_sfm.errors import ReconError
from drone_sfm.screening import MIN_KEPT, judge, score

SHIPPED = Path(__file__).resolve().parents[2] / "datasets" / "brighton_beach" / "images"


@pytest.fixture(scope="module")
def photo_set(tmp_path_factory):
    """The 18 shipped photos (1600 px), with DJI_0020 blurred heavily (Gaussian sigma 8 px), DJI_0021 slightly (1.5
    px), DJI_0023 overexposed (clipped), DJI_0025 black and DJI_0027 underexposed (dark, not clipped)."""
    if not SHIPPED.is_dir():
        pytest.fail(f"the shipped dataset is expected at {SHIPPED}")
    out = tmp_path_factory.mktemp("screen")
    paths = sorted(SHIPPED.glob("*.JPG"))
    for p in paths:
        img = cv2.imread(str(p))
        if p.name == "DJI_0020.JPG":
            img = cv2.GaussianBlur(img, (0, 0), 8.0)
        elif p.name == "DJI_0021.JPG":
            img = cv2.GaussianBlur(img, (0, 0), 1.5)
        elif p.name == "DJI_0025.JPG":
            img = np.zeros_like(img)
        elif p.name == "DJI_0023.JPG":
            img = np.clip(img.astype(np.float32) * 3.5, 0, 255).astype(np.uint8)
        elif p.name == "DJI_0027.JPG":
            img = (img.astype(np.float32) * 0.08).astype(np.uint8)
        cv2.imwrite(str(out / p.name), img, [cv2.IMWRITE_JPEG_QUALITY, 95])
    names = [p.name for p in paths]
    return names, [score(out / n) for n in names]


ALTERED = ("DJI_0020.JPG", "DJI_0021.JPG", "DJI_0023.JPG", "DJI_0025.JPG", "DJI_0027.JPG")


def test_auto_drops_only_the_unusable_copies_and_flags_the_soft_and_dark_ones(photo_set):
    names, scores = photo_set
    entries = judge(names, scores, "auto")
    dropped = {e["image"]: e["why"] for e in entries if not e["kept"]}
    assert set(dropped) == {"DJI_0020.JPG", "DJI_0023.JPG", "DJI_0025.JPG"}, dropped
    assert dropped["DJI_0020.JPG"].startswith("blurred")
    assert dropped["DJI_0023.JPG"].startswith("overexposed")
    assert "underexposed: 100% of the pixels clipped" in dropped["DJI_0025.JPG"]
    flags = {e["image"]: e["flag"] for e in entries if e["flag"]}
    assert flags.keys() <= {"DJI_0021.JPG", "DJI_0027.JPG"}, flags
    assert flags["DJI_0027.JPG"].startswith("underexposed") and "kept by the auto rule" in flags["DJI_0027.JPG"]
    for e in entries:
        assert e["sharpness"] >= 0 and 0 <= e["exposure"]["mean"] <= 1
        assert (e["why"] is None) == e["kept"]


def test_strict_also_drops_the_soft_and_dark_ones(photo_set):
    names, scores = photo_set
    entries = judge(names, scores, "strict")
    dropped = {e["image"] for e in entries if not e["kept"]}
    assert dropped == set(ALTERED), dropped


def test_clean_photos_are_all_kept(photo_set):
    names, scores = photo_set
    clean = [(n, s) for n, s in zip(names, scores) if n not in ALTERED]
    for mode in ("auto", "strict"):
        entries = judge([n for n, _ in clean], [s for _, s in clean], mode)
        assert all(e["kept"] and not e["flag"] for e in entries), (mode, [e for e in entries if e["why"] or e["flag"]])


def test_off_keeps_everything_and_still_scores(photo_set):
    names, scores = photo_set
    entries = judge(names, scores, "off")
    assert all(e["kept"] for e in entries)
    blurred = next(e for e in entries if e["image"] == "DJI_0020.JPG")
    others = [e["sharpness"] for e in entries if e["image"] != "DJI_0020.JPG"]
    assert blurred["sharpness"] < 0.2 * np.median(others)


def test_never_drops_below_the_budget_or_the_minimum(photo_set):
    names, scores = photo_set
    four = ["DJI_0020.JPG", "DJI_0023.JPG", "DJI_0027.JPG", names[0]]
    by = dict(zip(names, scores))
    entries = judge(four, [by[n] for n in four], "strict")
    assert sum(e["kept"] for e in entries) >= MIN_KEPT
    kept_bad = [e for e in entries if e["kept"] and e["why"]]
    assert all("drops at most" in e["why"] for e in kept_bad)


def test_an_undecodable_file_is_a_clear_error(tmp_path):
    bad = tmp_path / "broken.jpg"
    bad.write_bytes(b"not a jpeg at all")
    with pytest.raises(ReconError) as e:
        score(bad)
    assert "broken.jpg" in str(e.value) and "--screen off" in e.value.hint
