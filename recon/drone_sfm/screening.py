"""Image screening before SfM: blurred and badly exposed photos are scored, and clear outliers dropped.

Per image, on a grey copy whose longest side is `WORK_SIZE` px (so that scores compare across resolutions):
* sharpness: the variance of the Laplacian (OpenCV), the classic focus measure, divided by the variance of the
  grey levels so that a dark or low-contrast photo does not read as blurred; motion blur and defocus drive it
  towards 0;
* exposure: mean luminance (0..1) and the fractions of near-black (<= 2/255) and near-white (>= 253/255) pixels.

An image is judged against the set's own distribution, not a fixed number (a foggy coast is soft everywhere):
* soft: log sharpness more than `k` robust standard deviations (1.4826 MAD) below the median, and below `ratio` x the
  median sharpness;
* unusable blur: soft, and below `unusable_ratio` x the median (more than 50 x softer: a Gaussian blur of 3 px at
  1600 px already reads 0.012, one of 1.5 px 0.11, a flat facade 0.28);
* badly exposed: over a third of the pixels clipped at one end (black or white frames), or mean luminance more than
  `k` robust standard deviations from the median and more than 0.25 away from it.

`auto` never drops an image without evidence that it cannot help: only unusable blur and clipped frames are dropped;
a soft or oddly exposed image is kept and flagged (`flag` in the report), since with few images the set's own
distribution is a weak judge and a soft view that registers is still a view (the mapper's verdict then stands: an
image that does not register is listed with its reason). `auto` uses k = 3.5, ratio = 0.35, unusable_ratio = 0.02
and drops at most 20 % of the images. `strict` drops every soft or badly exposed outlier (k = 2.5, ratio = 0.5, at
most 40 %); `off` scores without dropping. The worst are dropped first, and never so many that fewer than `MIN_KEPT`
images remain (the fewest an overlap graph can be built from).
"""

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .errors import ReconError

WORK_SIZE = 1024
MIN_KEPT = 3
CLIP_FRACTION = 1.0 / 3.0


@dataclass(frozen=True)
class Rule:
    k: float
    ratio: float
    max_drop_fraction: float
    # Soft images below this fraction of the median sharpness are dropped; above it they are kept and flagged
    # (None: every soft image is dropped).
    unusable_ratio: float | None
    # Whether a luminance outlier that is not clipped is dropped (else kept and flagged).
    drops_odd_exposure: bool


RULES = {"auto": Rule(3.5, 0.35, 0.2, 0.02, False), "strict": Rule(2.5, 0.5, 0.4, None, True)}


def score(path: Path) -> dict:
    """Sharpness and exposure statistics of one image file."""
    grey = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if grey is None:
        raise ReconError("screen_unreadable", f"OpenCV cannot decode {path} for screening",
                         "convert the photo to JPEG or PNG, or run with --screen off", str(path))
    h, w = grey.shape
    s = min(1.0, WORK_SIZE / max(h, w))
    if s < 1.0:
        grey = cv2.resize(grey, (max(1, round(w * s)), max(1, round(h * s))), interpolation=cv2.INTER_AREA)
    g = grey.astype(np.float32) / 255.0
    lap = cv2.Laplacian(g, cv2.CV_32F, ksize=3)
    return {
        "sharpness": float(lap.var() / max(float(g.var()), 1e-6)),
        "exposure": {
            "mean": float(grey.mean() / 255.0),
            "dark_fraction": float((grey <= 2).mean()),
            "bright_fraction": float((grey >= 253).mean()),
        },
    }


def _robust_z(values: np.ndarray) -> np.ndarray:
    med = np.median(values)
    mad = 1.4826 * np.median(np.abs(values - med))
    return (values - med) / max(mad, 1e-9)


def judge(names: list[str], scores: list[dict], mode: str) -> list[dict]:
    """One entry per image: name, sharpness, exposure, kept, why (None when kept). Input order is kept."""
    entries = [{"image": n, "sharpness": s["sharpness"], "exposure": s["exposure"], "kept": True, "why": None,
                "flag": None} for n, s in zip(names, scores)]
    if mode == "off" or len(entries) <= MIN_KEPT:
        return entries
    rule = RULES[mode]
    sharp = np.array([e["sharpness"] for e in entries])
    log_sharp = np.log(np.maximum(sharp, 1e-12))
    z_sharp = _robust_z(log_sharp)
    med_sharp = float(np.median(sharp))
    mean_lum = np.array([e["exposure"]["mean"] for e in entries])
    z_lum = _robust_z(mean_lum)
    med_lum = float(np.median(mean_lum))
    candidates = []  # (badness, index, why)
    for i, e in enumerate(entries):
        ex = e["exposure"]
        whys, flags, badness = [], [], 0.0
        if z_sharp[i] < -rule.k and sharp[i] < rule.ratio * med_sharp:
            text = f"sharpness {sharp[i]:.2g} is {sharp[i] / med_sharp:.2g}x the set's median"
            if rule.unusable_ratio is None or sharp[i] < rule.unusable_ratio * med_sharp:
                whys.append(f"blurred: {text}")
                badness = max(badness, -z_sharp[i])
            else:
                flags.append(f"soft: {text}")
        if ex["bright_fraction"] > CLIP_FRACTION or ex["dark_fraction"] > CLIP_FRACTION:
            which = "over" if ex["bright_fraction"] > ex["dark_fraction"] else "under"
            frac = max(ex["bright_fraction"], ex["dark_fraction"])
            whys.append(f"{which}exposed: {frac:.0%} of the pixels clipped")
            badness = max(badness, 100.0 * frac)
        elif abs(z_lum[i]) > rule.k and abs(mean_lum[i] - med_lum) > 0.25:
            which = "over" if mean_lum[i] > med_lum else "under"
            text = f"{which}exposed: mean luminance {mean_lum[i]:.2f} against the set's median {med_lum:.2f}"
            if rule.drops_odd_exposure:
                whys.append(text)
                badness = max(badness, abs(z_lum[i]))
            else:
                flags.append(text)
        if flags:
            e["flag"] = "; ".join(flags) + f" (kept by the {mode} rule)"
        if whys:
            candidates.append((badness, i, "; ".join(whys)))
    budget = min(int(rule.max_drop_fraction * len(entries)), len(entries) - MIN_KEPT)
    for rank, (_, i, why) in enumerate(sorted(candidates, key=lambda c: (-c[0], c[1]))):
        if rank < budget:
            entries[i]["kept"], entries[i]["why"] = False, why
        else:
            entries[i]["why"] = f"kept although {why} (the {mode} rule drops at most {budget} images)"
    return entries


def screen(images, image_dir: Path, mode: str, progress) -> tuple[list, list[dict]]:
    """Score the copies in `image_dir` of `images` (InputImage list); returns (kept images, report entries)."""
    progress.step("screen", "start", mode, total=len(images))
    scores = []
    for k, im in enumerate(images):
        scores.append(score(image_dir / im.name))
        progress.progress("screen", k + 1, len(images), im.name)
    entries = judge([im.name for im in images], scores, mode)
    dropped = [e for e in entries if not e["kept"]]
    for e in dropped:
        progress.warn(f"screening drops {e['image']}: {e['why']} (use --screen off to keep it)")
    flagged = [e for e in entries if e["kept"] and e["flag"]]
    if flagged:
        progress.info(f"screening keeps {len(flagged)} flagged image(s): "
                      + "; ".join(f"{e['image']}: {e['flag']}" for e in flagged[:3]))
    kept = [im for im, e in zip(images, entries) if e["kept"]]
    progress.step("screen", "done", f"{len(kept)}/{len(images)} kept")
    return kept, entries
