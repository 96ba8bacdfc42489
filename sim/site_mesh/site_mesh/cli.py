"""Command line: `python -m site_mesh build SITE [options]` (called by `swarmtwin mesh`)."""

import argparse
import sys
from pathlib import Path

from drone_sfm.progress import Progress

from .errors import MeshError


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="site_mesh", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    b = sub.add_parser("build", help="fuse SITE/mesh/views.json into SITE/collision.{ply,glb}")
    b.add_argument("site", type=Path)
    b.add_argument("--voxel-m", type=float, required=True, help="TSDF voxel edge (site units)")
    b.add_argument("--sdf-trunc-voxels", type=float, default=4.0, help="truncation distance in voxels")
    b.add_argument("--max-triangles", type=int, default=200_000)
    b.add_argument("--min-component", type=float, default=0.02,
                   help="drop connected components with less than this share of the largest one's area")
    b.add_argument("--min-weight", type=float, default=1.5,
                   help="extract the surface only where at least this many views saw it")
    b.add_argument("--reference", type=Path, help="reference point cloud (.laz/.las with a CRS) to score against")
    b.add_argument("--seed", type=int, default=0)
    b.add_argument("--progress", choices=("text", "json"), default="text")
    b.add_argument("-v", "--verbose", action="count", default=0)
    return p


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    progress = Progress(args.progress, verbose=args.verbose > 0)
    from .pipeline import BuildOptions, build

    opts = BuildOptions(
        voxel_m=args.voxel_m, sdf_trunc_voxels=args.sdf_trunc_voxels, max_triangles=args.max_triangles,
        min_component=args.min_component, min_weight=args.min_weight, reference=args.reference, seed=args.seed,
    )
    try:
        report = build(args.site, opts, progress)
    except MeshError as e:
        progress.error(e)
        return 2
    progress.done(str(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
