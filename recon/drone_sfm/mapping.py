"""Mapping: incremental SfM, with pycolmap's global mapper (GLOMAP) as the automatic fallback.

Forward-motion sequences defeat incremental mapping (few or no images registered); the global mapper on the same
database usually registers them all. Every model first loses the images it does not support (support.py); then the
model with the most supported images (ties: lower reprojection error, then longer tracks) becomes sparse/0, and the
others are reported.
"""

import shutil
from pathlib import Path

import pycolmap

from .config import ReconOptions
from .support import drop_unsupported


def _key(rec) -> tuple:
    """Model ranking: supported images, then lower reprojection error, then longer tracks."""
    return (rec.num_reg_images(), -rec.compute_mean_reprojection_error(), rec.compute_mean_track_length())


def _keep_supported(recs: dict, opts: ReconOptions, mapper: str) -> tuple:
    """Drop unsupported images from every model; returns (best model or None, its dropped images, attempt info)."""
    models, best, best_dropped = [], None, []
    for k, r in sorted(recs.items()):
        raw = int(r.num_reg_images())
        dropped = drop_unsupported(r, opts.min_supported_points, opts.max_centre_spread)
        models.append({"index": int(k), "images_posed": raw, "images_registered": int(r.num_reg_images()),
                       "points3d": int(r.num_points3D()), "unsupported": [u.to_dict() for u in dropped]})
        if r.num_reg_images() and (best is None or _key(r) > _key(best)):
            best, best_dropped = r, dropped
    return best, best_dropped, {"mapper": mapper, "models": models}


def run_incremental(db_path: Path, image_dir: Path, work: Path, opts: ReconOptions, n_images: int, progress):
    out = work / "incremental"
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    o = pycolmap.IncrementalPipelineOptions()
    o.num_threads = opts.num_threads
    o.random_seed = opts.seed
    o.multiple_models = True
    registered = [0]

    def next_image():
        registered[0] += 1
        progress.progress("map", min(registered[0] + 1, n_images), n_images, "incremental")

    recs = pycolmap.incremental_mapping(str(db_path), str(image_dir), str(out), options=o,
                                        next_image_callback=next_image)
    return recs


def run_global(db_path: Path, image_dir: Path, work: Path, opts: ReconOptions, progress):
    out = work / "global"
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    o = pycolmap.GlobalPipelineOptions()
    o.num_threads = opts.num_threads
    o.random_seed = opts.seed
    return pycolmap.global_mapping(str(db_path), str(image_dir), str(out), options=o)


def _warn_dropped(progress, mapper: str, dropped) -> None:
    if dropped:
        progress.warn(f"{mapper} mapping posed {len(dropped)} image(s) the model does not support; dropped: "
                      + "; ".join(f"{u.name} ({u.reason})" for u in dropped))


def map_images(db_path: Path, image_dir: Path, work: Path, opts: ReconOptions, n_images: int, progress):
    """Returns (best reconstruction or None, mapper used, its unsupported images, info dict)."""
    progress.step("map", "start", opts.mapper, total=n_images)
    info: dict = {"attempts": []}
    if opts.mapper in ("auto", "incremental"):
        recs = run_incremental(db_path, image_dir, work, opts, n_images, progress)
        best, dropped, attempt = _keep_supported(recs, opts, "incremental")
        used = "incremental"
        info["attempts"].append(attempt)
        _warn_dropped(progress, used, dropped)
        got = best.num_reg_images() if best else 0
        if opts.mapper == "auto" and got < opts.min_registered_fraction * n_images:
            progress.warn(f"incremental mapping registered {got}/{n_images} supported images; "
                          "trying global mapping (GLOMAP)")
            progress.step("map", "start", "global (fallback)", total=n_images)
            grecs = run_global(db_path, image_dir, work, opts, progress)
            gbest, gdropped, gattempt = _keep_supported(grecs, opts, "global")
            info["attempts"].append(gattempt)
            _warn_dropped(progress, "global", gdropped)
            if gbest is not None and (best is None or _key(gbest) > _key(best)):
                best, dropped, used = gbest, gdropped, "global"
                info["fallback"] = "global"
            else:
                progress.info("the global model is not better (supported images, then reprojection error, then "
                              "track length); keeping the incremental model")
    else:
        recs = run_global(db_path, image_dir, work, opts, progress)
        best, dropped, attempt = _keep_supported(recs, opts, "global")
        used = "global"
        info["attempts"].append(attempt)
        _warn_dropped(progress, used, dropped)
    if best is not None:
        progress.progress("map", best.num_reg_images(), n_images, used)
    progress.step("map", "done", f"{used}: {best.num_reg_images() if best else 0}/{n_images} registered")
    return best, used, dropped, info
