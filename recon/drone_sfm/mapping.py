"""Mapping: incremental SfM, with pycolmap's global mapper (GLOMAP) as the automatic fallback.

Forward-motion sequences defeat incremental mapping (few or no images registered); the global mapper on the same
database usually registers them all. The model with the most registered images (ties: lower reprojection error)
becomes sparse/0; the others are reported.
"""

import shutil
from pathlib import Path

import pycolmap

from .config import ReconOptions


def _summaries(recs: dict) -> list[dict]:
    out = []
    for k, r in sorted(recs.items()):
        out.append({"index": int(k), "images_registered": int(r.num_reg_images()), "points3d": int(r.num_points3D())})
    return out


def _best(recs: dict):
    if not recs:
        return None
    return max(recs.values(), key=lambda r: (r.num_reg_images(), -r.compute_mean_reprojection_error()))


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


def map_images(db_path: Path, image_dir: Path, work: Path, opts: ReconOptions, n_images: int, progress):
    """Returns (best reconstruction or None, mapper used, info dict)."""
    progress.step("map", "start", opts.mapper, total=n_images)
    info: dict = {"attempts": []}
    best, used = None, None
    if opts.mapper in ("auto", "incremental"):
        recs = run_incremental(db_path, image_dir, work, opts, n_images, progress)
        best, used = _best(recs), "incremental"
        info["attempts"].append({"mapper": "incremental", "models": _summaries(recs)})
        got = best.num_reg_images() if best else 0
        if opts.mapper == "auto" and got < opts.min_registered_fraction * n_images:
            progress.warn(f"incremental mapping registered {got}/{n_images} images; "
                          "falling back to global mapping (GLOMAP)")
            progress.step("map", "start", "global (fallback)", total=n_images)
            grecs = run_global(db_path, image_dir, work, opts, progress)
            info["attempts"].append({"mapper": "global", "models": _summaries(grecs)})
            gbest = _best(grecs)
            if gbest is not None and (best is None or gbest.num_reg_images() > got):
                best, used = gbest, "global"
                info["fallback"] = "global"
            else:
                progress.info("global mapping did not register more images; keeping the incremental model")
    else:
        recs = run_global(db_path, image_dir, work, opts, progress)
        best, used = _best(recs), "global"
        info["attempts"].append({"mapper": "global", "models": _summaries(recs)})
    if best is not None:
        progress.progress("map", best.num_reg_images(), n_images, used)
    progress.step("map", "done", f"{used}: {best.num_reg_images() if best else 0}/{n_images} registered")
    return best, used, info
