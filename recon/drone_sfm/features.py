"""SIFT extraction into the COLMAP database: one camera per distinct make/model/size, GPS pose priors.

Resume: COLMAP skips images that already have keypoints and descriptors in the database, so an interrupted
extraction continues where it stopped.
"""

import os
from pathlib import Path

import numpy as np
import pycolmap

from .config import ReconOptions
from .images import InputImage


def _batches(items, size):
    for i in range(0, len(items), size):
        yield items[i:i + size]


def _image_ids(db_path: Path) -> dict[str, tuple[int, int]]:
    """name -> (image_id, camera_id) for the images already in the database."""
    if not db_path.exists():
        return {}
    db = pycolmap.Database.open(str(db_path))
    try:
        return {im.name: (im.image_id, im.camera_id) for im in db.read_all_images()}
    finally:
        db.close()


def _has_features(db_path: Path) -> set[str]:
    db = pycolmap.Database.open(str(db_path))
    try:
        return {im.name for im in db.read_all_images()
                if db.exists_keypoints(im.image_id) and db.exists_descriptors(im.image_id)}
    finally:
        db.close()


def extract(db_path: Path, image_dir: Path, images: list[InputImage], opts: ReconOptions, progress) -> dict:
    """Extract features for every image; returns {"cameras": n, "keypoints_mean": ..}."""
    groups: dict[str, list[InputImage]] = {}
    for im in images:
        groups.setdefault(im.camera_key, []).append(im)
    done = _has_features(db_path) if db_path.exists() else set()
    todo = [im for im in images if im.name not in done]
    progress.step("extract", "start", f"{len(todo)} of {len(images)} images, {len(groups)} camera(s)",
                  total=len(images))
    if len(groups) > 1:
        progress.info(f"{len(groups)} distinct cameras (make/model/size): " + ", ".join(sorted(groups)))
    ext = pycolmap.FeatureExtractionOptions()
    ext.sift.max_num_features = opts.max_num_features
    ext.num_threads = opts.num_threads
    batch = max(2, os.cpu_count() or 2) * 2
    count = len(images) - len(todo)
    progress.progress("extract", count, len(images))
    for key in sorted(groups):
        pending = [im for im in groups[key] if im.name not in done]
        for chunk in _batches(pending, batch):
            known = _image_ids(db_path)
            camera_id = next((known[im.name][1] for im in groups[key] if im.name in known), None)
            reader = pycolmap.ImageReaderOptions()
            reader.camera_model = opts.camera_model
            if camera_id is not None:
                reader.existing_camera_id = camera_id
            pycolmap.extract_features(str(db_path), str(image_dir), image_names=[im.name for im in chunk],
                                      camera_mode=pycolmap.CameraMode.SINGLE, reader_options=reader,
                                      extraction_options=ext, device=pycolmap.Device.cpu)
            count += len(chunk)
            progress.progress("extract", count, len(images), chunk[-1].name)
    set_prior_covariance(db_path, opts)
    db = pycolmap.Database.open(str(db_path))
    try:
        n_cams = db.num_cameras()
        kp = [db.num_keypoints_for_image(im.image_id) for im in db.read_all_images()]
    finally:
        db.close()
    progress.step("extract", "done", f"{int(np.mean(kp)) if kp else 0} keypoints per image")
    return {"cameras": n_cams, "keypoints_mean": float(np.mean(kp)) if kp else 0.0}


def set_prior_covariance(db_path: Path, opts: ReconOptions) -> int:
    """Give every GPS pose prior a sane covariance (COLMAP writes NaN, which makes the mapper ignore priors)."""
    cov = np.diag([opts.gps_sigma_xy_m ** 2, opts.gps_sigma_xy_m ** 2, opts.gps_sigma_z_m ** 2])
    db = pycolmap.Database.open(str(db_path))
    n = 0
    try:
        for p in db.read_all_pose_priors():
            if p.has_position():
                p.position_covariance = cov
                db.update_pose_prior(p)
                n += 1
    finally:
        db.close()
    return n
