"""Registered means supported: images without triangulated points or with an outlying camera centre are dropped."""

import numpy as np
import pycolmap

from drone_sfm.config import ReconOptions
from drone_sfm.mapping import _keep_supported
from drone_sfm.support import drop_unsupported, find_unsupported


def _model(seed=1):
    o = pycolmap.SyntheticDatasetOptions()
    o.num_rigs, o.num_cameras_per_rig, o.num_frames_per_rig = 1, 1, 12
    o.num_points3D = 300
    pycolmap.set_random_seed(seed)
    return pycolmap.synthesize_dataset(o)


def _strip_observations(rec, name, keep: int) -> None:
    """Remove all but `keep` of the image's observations of 3-D points."""
    im = rec.find_image_with_name(name)
    idxs = [i for i, p in enumerate(im.points2D) if p.has_point3D()]
    for i in idxs[keep:]:
        rec.delete_observation(im.image_id, i)


def _move_far(rec, name, distance: float) -> None:
    im = rec.find_image_with_name(name)
    frame = rec.frame(im.frame_id)
    pose = frame.rig_from_world
    centre = im.projection_center()
    far = centre + np.array([distance, 0.0, 0.0])
    rot = pose.rotation.matrix()
    frame.rig_from_world = pycolmap.Rigid3d(pycolmap.Rotation3d(rot), -rot @ far)


def test_clean_model_is_fully_supported():
    rec = _model()
    assert find_unsupported(rec, 30, 10.0) == []


def test_image_without_points_is_dropped_with_the_reason():
    rec = _model()
    names = sorted(im.name for im in rec.images.values())
    _strip_observations(rec, names[3], keep=5)
    bad = drop_unsupported(rec, 30, 10.0)
    assert [u.name for u in bad] == [names[3]]
    assert "5 triangulated points" in bad[0].reason and "30" in bad[0].reason
    assert rec.num_reg_images() == len(names) - 1
    assert not rec.find_image_with_name(names[3]).has_pose


def test_outlying_camera_centre_is_dropped():
    rec = _model()
    names = sorted(im.name for im in rec.images.values())
    spread = np.median([np.linalg.norm(im.projection_center()) for im in rec.images.values()])
    _move_far(rec, names[5], 1000.0 * max(spread, 1.0))
    bad = find_unsupported(rec, 30, 10.0)
    assert [u.name for u in bad] == [names[5]]
    assert "camera centre" in bad[0].reason


def test_mapper_choice_counts_supported_images_only():
    """A model that poses one more image, but without support, loses to the model that supports as many."""
    good, padded = _model(), _model()
    names = sorted(im.name for im in good.images.values())
    good.deregister_frame(good.find_image_with_name(names[0]).frame_id)
    _strip_observations(padded, names[0], keep=0)
    opts = ReconOptions()
    best, dropped, info = _keep_supported({0: padded}, opts, "global")
    assert best.num_reg_images() == good.num_reg_images() == len(names) - 1
    assert [u.name for u in dropped] == [names[0]]
    m = info["models"][0]
    assert m["images_posed"] == len(names) and m["images_registered"] == len(names) - 1
    assert m["unsupported"][0]["image"] == names[0]
