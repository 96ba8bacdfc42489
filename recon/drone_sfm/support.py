"""Which registered images a model actually supports.

A mapper may give an image a pose that nothing in the model backs: the global mapper (GLOMAP) places every image
its rotation averaging reaches, even one with no triangulated point, and such a camera can land thousands of units
from the others (banana's DSC_0434: 0 points, 30,000 units away while the rest lie within 5). An image counts as
registered only when

* it observes at least `min_points` triangulated points (COLMAP's own absolute-pose minimum is 30 inliers), and
* its camera centre is consistent with the others: no farther from the median centre than `max_centre_spread`
  times the median of those distances (a survey strip's ends lie about 2x the median away; 10x is an outlier).

Unsupported images are deregistered from the model (their observations go, and points left with a single view with
them) and reported with the reason.
"""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Unsupported:
    name: str
    reason: str

    def to_dict(self) -> dict:
        return {"image": self.name, "reason": self.reason}


def find_unsupported(rec, min_points: int, max_centre_spread: float) -> list[Unsupported]:
    """The registered images of `rec` that the model does not support (by name), without changing it."""
    reg = sorted((im for im in rec.images.values() if im.has_pose), key=lambda im: im.name)
    out: list[Unsupported] = []
    keep = []
    for im in reg:
        n = int(im.num_points3D)
        if n < min_points:
            out.append(Unsupported(im.name, f"observes {n} triangulated points (needs at least {min_points})"))
        else:
            keep.append(im)
    if len(keep) >= 3:
        centres = np.array([im.projection_center() for im in keep])
        median = np.median(centres, axis=0)
        dist = np.linalg.norm(centres - median, axis=1)
        typical = float(np.median(dist))
        if typical > 0:
            for im, d in zip(keep, dist):
                if d > max_centre_spread * typical:
                    out.append(Unsupported(
                        im.name, f"camera centre {d / typical:.0f}x the median distance from the other cameras "
                                 f"(limit {max_centre_spread:g}x): a pose the model does not back"))
    return sorted(out, key=lambda u: u.name)


def drop_unsupported(rec, min_points: int, max_centre_spread: float) -> list[Unsupported]:
    """Deregister every unsupported image of `rec` (repeating until none is left) and return them all."""
    dropped: list[Unsupported] = []
    for _ in range(5):
        bad = find_unsupported(rec, min_points, max_centre_spread)
        if not bad:
            break
        for u in bad:
            im = rec.find_image_with_name(u.name)
            if im is not None and im.has_pose:
                rec.deregister_frame(im.frame_id)
        dropped.extend(bad)
    return sorted(dropped, key=lambda u: u.name)
