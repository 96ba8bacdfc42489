"""The reconstruction job: images -> features -> matches -> model -> site frame -> outputs, with resume.

SITE_DIR layout (each output written to a temporary name and renamed into place):
  images/            the (downscaled) copies COLMAP used
  work/database.db   COLMAP features and matches (reused on rerun)
  work/state.json    which steps finished for which inputs
  sparse/0/          the largest model, COLMAP binary, in the site frame
  sparse_txt/        the same model as text
  points.ply         its points
  reconstruct.json   the report (written last: its presence means the site is complete)
"""

import json
import os
import shutil
import time
from pathlib import Path

import pycolmap

from . import features, georeference, mapping, matching, screening
from .config import ReconOptions
from .errors import ReconError
from .images import fingerprint, prepare_images

STATE_VERSION = 1


def _write_json(path: Path, obj) -> None:
    tmp = path.with_name(f".tmp-{path.name}")
    tmp.write_text(json.dumps(obj, indent=2, sort_keys=True) + "\n")
    os.replace(tmp, path)


def _replace_dir(tmp: Path, dst: Path) -> None:
    old = dst.with_name(f".old-{dst.name}")
    shutil.rmtree(old, ignore_errors=True)
    if dst.exists():
        os.replace(dst, old)
    os.replace(tmp, dst)
    shutil.rmtree(old, ignore_errors=True)


def _load_state(path: Path) -> dict:
    try:
        s = json.loads(path.read_text())
        return s if s.get("version") == STATE_VERSION else {}
    except (OSError, ValueError):
        return {}


def reconstruct(image_dir: Path, site: Path, opts: ReconOptions, progress) -> dict:
    opts.validate()
    t_all = time.monotonic()
    seconds: dict[str, float] = {}
    if not opts.num_threads or opts.num_threads < 0:
        opts.num_threads = -1
    pycolmap.set_random_seed(opts.seed)
    site.mkdir(parents=True, exist_ok=True)
    work = site / "work"
    work.mkdir(exist_ok=True)
    img_dir = site / "images"

    t = time.monotonic()
    images, skipped = prepare_images(image_dir, img_dir, opts.max_image_size, opts.jpeg_quality, progress)
    seconds["images"] = time.monotonic() - t
    t = time.monotonic()
    n_readable = len(images)
    images, screened = screening.screen(images, img_dir, opts.screen, progress)
    seconds["screen"] = time.monotonic() - t
    # Remove stale copies of images that are no longer inputs (COLMAP must see exactly the inputs).
    names = {im.name for im in images}
    for p in img_dir.iterdir():
        if p.name not in names:
            p.unlink()

    fp = fingerprint(images, f"{opts.max_image_size}|{opts.camera_model}|{opts.max_num_features}")
    state_path = work / "state.json"
    state = _load_state(state_path)
    db_path = work / "database.db"
    report_path = site / "reconstruct.json"
    if state.get("fingerprint") != fp:
        if db_path.exists():
            progress.warn("the images or feature options changed since the last run: features are extracted again")
            db_path.unlink()
        state = {"version": STATE_VERSION, "fingerprint": fp, "steps": {}}
        _write_json(state_path, state)
    elif state["steps"].get("complete") == _opts_key(opts) and report_path.exists() and (site / "sparse/0").exists():
        progress.info(f"{site} is already complete for these images and options; nothing to do "
                      "(delete reconstruct.json to redo it)")
        progress.step("map", "done", "reused")
        return json.loads(report_path.read_text())

    t = time.monotonic()
    feat = features.extract(db_path, img_dir, images, opts, progress)
    seconds["extract"] = time.monotonic() - t
    state["steps"]["extract"] = True
    _write_json(state_path, state)

    matcher, reason = matching.choose_matcher(images, opts)
    progress.info(f"matcher: {matcher} ({reason})")
    t = time.monotonic()
    if matcher not in state["steps"].get("matched", []):
        matching.match(db_path, matcher, opts, progress)
        state["steps"].setdefault("matched", []).append(matcher)
        _write_json(state_path, state)
    else:
        progress.step("match", "done", f"{matcher} (reused)")
    seconds["match"] = time.monotonic() - t
    pairs = matching.pair_statistics(db_path)

    t = time.monotonic()
    rec, mapper_used, unsupported, map_info = mapping.map_images(db_path, img_dir, work, opts, len(images), progress)
    seconds["map"] = time.monotonic() - t
    if rec is None or rec.num_reg_images() < 2:
        raise ReconError(
            "no_model",
            f"no model: the {len(images)} images do not overlap enough to reconstruct "
            f"({pairs['pairs_verified']} of {pairs['pairs_matched']} image pairs share >= {pairs['min_inliers']} "
            f"verified matches, best pair {pairs['max_inliers']}; "
            f"{len(pairs['isolated_images'])} images match no other: {', '.join(pairs['isolated_images'][:8])})",
            "take photos with about 60-80 % overlap between neighbours, or add images that connect the isolated ones",
            str(image_dir))

    t = time.monotonic()
    gps_count = sum(im.exif.has_gps for im in images)
    gps_rmse, outliers = None, []
    if opts.use_gps and gps_count >= opts.gps_min_fraction * len(images):
        frame, gps_rmse, outliers = georeference.align_gps(rec, images, opts, progress)
    else:
        if opts.use_gps and gps_count:
            progress.warn(f"only {gps_count}/{len(images)} images carry GPS; the frame stays arbitrary")
        frame = georeference.align_arbitrary(rec, opts.seed)
    seconds["georeference"] = time.monotonic() - t

    t = time.monotonic()
    tmp_sparse, tmp_txt, tmp_ply = site / ".tmp-sparse", site / ".tmp-sparse_txt", site / ".tmp-points.ply"
    for p in (tmp_sparse, tmp_txt):
        shutil.rmtree(p, ignore_errors=True)
    (tmp_sparse / "0").mkdir(parents=True)
    tmp_txt.mkdir()
    rec.write_binary(str(tmp_sparse / "0"))
    rec.write_text(str(tmp_txt))
    rec.export_PLY(str(tmp_ply))
    _replace_dir(tmp_sparse, site / "sparse")
    _replace_dir(tmp_txt, site / "sparse_txt")
    os.replace(tmp_ply, site / "points.ply")
    seconds["write"] = time.monotonic() - t
    seconds["total"] = time.monotonic() - t_all

    reg_names = {im.name for im in rec.images.values() if im.has_pose}
    # Why each image is out: unsupported in the chosen model, else unsupported in another mapper's model, else unposed.
    why = {u["image"]: f"the {a['mapper']} mapper posed it, but {u['reason']}"
           for a in map_info["attempts"] for m in a["models"] for u in m["unsupported"]}
    why.update({u.name: u.reason for u in unsupported})
    report = {
        "images_total": n_readable,
        "images_after_screening": len(images),
        "images_registered": len(reg_names),
        "images_skipped": skipped,
        "images_screened": screened,
        "unregistered_images": [{"image": n, "reason": why.get(n, "not posed by the mapper (too few matches with "
                                                                   "the registered images)")}
                                for n in sorted(names - reg_names)],
        "points3d": int(rec.num_points3D()),
        "mean_reprojection_error_px": float(rec.compute_mean_reprojection_error()),
        "mean_track_length": float(rec.compute_mean_track_length()),
        "mean_observations_per_image": float(rec.compute_mean_observations_per_reg_image()),
        "cameras": int(rec.num_cameras()),
        "gps_images": gps_count,
        "gps_rmse_m": gps_rmse,
        "gps_outliers": outliers,
        "frame": frame,
        "matcher": matcher,
        "matcher_reason": reason,
        "mapper": mapper_used,
        "mapping": map_info,
        "pairs": pairs,
        "keypoints_mean": feat["keypoints_mean"],
        "seconds": {k: round(v, 3) for k, v in seconds.items()},
        "options": opts.to_dict(),
        "pycolmap_version": pycolmap.__version__,
        "outputs": {"sparse": "sparse/0", "sparse_txt": "sparse_txt", "points": "points.ply", "images": "images"},
    }
    _write_json(report_path, report)
    state["steps"]["complete"] = _opts_key(opts)
    _write_json(state_path, state)
    return report


def _opts_key(opts: ReconOptions) -> str:
    return json.dumps(opts.to_dict(), sort_keys=True)
