"""The build step: views -> TSDF -> surface -> clean-up -> collision.ply / collision.glb -> fusion.json.

Every output is written under a temporary name and renamed, so an interrupted run never leaves a mesh that looks
finished; the rendered views stay in SITE/mesh/ for a rerun.
"""

import json
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .errors import MeshError


@dataclass
class BuildOptions:
    voxel_m: float
    sdf_trunc_voxels: float = 4.0
    max_triangles: int = 200_000
    min_component: float = 0.02
    min_weight: float = 1.5
    reference: Path | None = None
    seed: int = 0

    def validate(self) -> None:
        if not (self.voxel_m > 0 and np.isfinite(self.voxel_m)):
            raise MeshError("bad_option", f"--voxel-m {self.voxel_m} must be a positive length", "e.g. --voxel-m 0.25")
        if self.sdf_trunc_voxels < 1:
            raise MeshError("bad_option", f"--sdf-trunc-voxels {self.sdf_trunc_voxels} must be >= 1", "default 4")
        if self.max_triangles < 100:
            raise MeshError("bad_option", f"--max-triangles {self.max_triangles} is below 100", "default 200000")
        if self.min_weight <= 0:
            raise MeshError("bad_option", f"--min-weight {self.min_weight} must be positive", "default 1.5")
        if not 0 <= self.min_component < 1:
            raise MeshError("bad_option", f"--min-component {self.min_component} must be in [0, 1)", "default 0.02")


def _atomic(path: Path, write) -> None:
    tmp = path.with_name(path.name + ".tmp" + path.suffix)
    write(tmp)
    os.replace(tmp, path)


def build(site: Path, opts: BuildOptions, progress) -> Path:
    from .clean import clean
    from .fuse import fuse
    from .views import load_views

    opts.validate()
    t0 = time.monotonic()
    seconds = {}
    views = load_views(site)
    progress.step("fuse", "start", f"{len(views.views)} views, voxel {opts.voxel_m:g}", total=len(views.views))
    raw, fuse_stats = fuse(views, opts.voxel_m, opts.sdf_trunc_voxels * opts.voxel_m, opts.min_weight, progress)
    seconds["fuse"] = time.monotonic() - t0
    progress.step("fuse", "done", f"{len(raw.triangles)} raw triangles")

    t1 = time.monotonic()
    progress.step("clean", "start", "components, decimation", total=1)
    mesh, clean_stats = clean(raw, opts.max_triangles, opts.min_component, views.bounds)
    if len(mesh.faces) == 0:
        raise MeshError("empty_fusion", "nothing is left after removing degenerate triangles and small components",
                        "lower --min-component, or check the rendered views in SITE/mesh/views/", str(site))
    seconds["clean"] = time.monotonic() - t1
    progress.step("clean", "done", f"{len(mesh.faces)} triangles")

    t2 = time.monotonic()
    _atomic(site / "collision.ply", lambda p: mesh.export(p, file_type="ply", encoding="binary"))
    _atomic(site / "collision.glb", lambda p: mesh.export(p, file_type="glb"))
    seconds["export"] = time.monotonic() - t2

    report = {
        "triangles": int(len(mesh.faces)),
        "vertices": int(len(mesh.vertices)),
        "area": float(mesh.area),
        "bounds_min": [float(x) for x in mesh.bounds[0]],
        "bounds_max": [float(x) for x in mesh.bounds[1]],
        "views": len(views.views),
        "views_by_kind": {k: sum(v.kind == k for v in views.views) for k in sorted({v.kind for v in views.views})},
        "fusion": fuse_stats,
        "cleanup": clean_stats,
        "options": {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(opts).items()},
        "units": views.units,
    }
    if opts.reference is not None:
        from .reference import score

        t3 = time.monotonic()
        progress.step("reference", "start", str(opts.reference), total=4)
        report["reference"] = score(mesh, opts.reference, views, opts.seed, progress)
        seconds["reference"] = time.monotonic() - t3
        r = report["reference"]
        progress.step("reference", "done", f"accuracy@0.5m {r['accuracy_0_5m']:.2f}, completeness@0.5m "
                      f"{r['completeness_0_5m']:.2f}, chamfer {r['chamfer_m']:.2f} m")
    seconds["total"] = time.monotonic() - t0
    report["seconds"] = seconds
    out = site / "mesh" / "fusion.json"
    _atomic(out, lambda p: p.write_text(json.dumps(report, indent=2, sort_keys=True)))
    return out
