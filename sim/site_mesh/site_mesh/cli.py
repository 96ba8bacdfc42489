"""Command line: `python -m site_mesh build SITE [options]` (called by `swarmtwin mesh`) and `python -m site_mesh
import SITE --pointcloud|--dem ...` (called by `swarmtwin import-site`)."""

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
    i = sub.add_parser("import", help="a survey product (LAS/LAZ cloud, GeoTIFF DEM) -> SITE/import/ in local ENU")
    i.add_argument("site", type=Path)
    i.add_argument("--pointcloud", type=Path)
    i.add_argument("--dem", type=Path)
    i.add_argument("--ortho", type=Path)
    i.add_argument("--mesh", type=Path)
    i.add_argument("--up", choices=("y", "z"), help="a mesh's up axis (default: y for glTF, z otherwise)")
    i.add_argument("--tiles", type=Path, help="a 3D Tiles tileset.json")
    i.add_argument("--around", type=Path, help="a site to embed in the imported surround (one ENU frame: its own)")
    i.add_argument("--blend-m", type=float, default=3.0, help="the seam's width outside the inner site (m)")
    i.add_argument("--region", help="WEST,SOUTH,EAST,NORTH in degrees: the part of the tileset to take")
    i.add_argument("--max-error", type=float, help="take tiles down to this geometric error (m); default the finest")
    i.add_argument("--crs", help="the source's CRS when the file has none (e.g. EPSG:32615)")
    i.add_argument("--origin", help="LAT,LON,ALT of the ENU origin (default: the source's centre, median height)")
    i.add_argument("--cell-m", type=float, default=0.5, help="grid cell of the collision surface (m)")
    i.add_argument("--fill-m", type=float, default=2.0, help="fill holes in the surface up to this far (m)")
    i.add_argument("--max-points", type=int, default=50_000)
    i.add_argument("--max-triangles", type=int, default=200_000)
    i.add_argument("--seed", type=int, default=0)
    i.add_argument("--progress", choices=("text", "json"), default="text")
    i.add_argument("-v", "--verbose", action="count", default=0)
    r = sub.add_parser("rasterize", help="a LAS/LAZ cloud -> a DSM and an orthophoto GeoTIFF in its own CRS")
    r.add_argument("cloud", type=Path)
    r.add_argument("--dem", type=Path, required=True)
    r.add_argument("--ortho", type=Path, required=True)
    r.add_argument("--res", type=float, default=0.5, help="cell size in the CRS's units")
    return p


def _origin(text: str | None):
    if text is None:
        return None
    try:
        lat, lon, alt = (float(v) for v in text.split(","))
    except ValueError:
        raise MeshError("bad_option", f"--origin {text!r} is not LAT,LON,ALT", "e.g. --origin 46.8426,-91.9940,152.0")
    return (lat, lon, alt)


def _region(text: str | None):
    if text is None:
        return None
    try:
        w, s, e, n = (float(v) for v in text.split(","))
    except ValueError:
        raise MeshError("bad_option", f"--region {text!r} is not WEST,SOUTH,EAST,NORTH",
                        "e.g. --region -92.0,46.84,-91.99,46.85")
    return (w, s, e, n)


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    if args.command == "rasterize":
        from .survey import rasterize

        print(rasterize(args.cloud, args.dem, args.ortho, args.res))
        return 0
    progress = Progress(args.progress, verbose=args.verbose > 0)
    if args.command == "import":
        from .survey import ImportOptions, import_site

        try:
            opts = ImportOptions(pointcloud=args.pointcloud, dem=args.dem, ortho=args.ortho, mesh=args.mesh, up=args.up,
                                 tiles=args.tiles, region=_region(args.region), max_error=args.max_error,
                                 around=args.around, blend_m=args.blend_m,
                                 crs=args.crs,
                                 origin=_origin(args.origin), cell_m=args.cell_m, fill_m=args.fill_m,
                                 max_points=args.max_points, max_triangles=args.max_triangles, seed=args.seed)
            return _report(progress, lambda: import_site(args.site, opts, progress))
        except MeshError as e:
            progress.error(e)
            return 2
    from .pipeline import BuildOptions, build

    opts = BuildOptions(
        voxel_m=args.voxel_m, sdf_trunc_voxels=args.sdf_trunc_voxels, max_triangles=args.max_triangles,
        min_component=args.min_component, min_weight=args.min_weight, reference=args.reference, seed=args.seed,
    )
    return _report(progress, lambda: build(args.site, opts, progress))


def _report(progress, stage) -> int:
    """Run a stage: its report's path as the `done` event (exit 0), or its error as the `error` event (exit 2)."""
    try:
        report = stage()
    except MeshError as e:
        progress.error(e)
        return 2
    progress.done(str(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
