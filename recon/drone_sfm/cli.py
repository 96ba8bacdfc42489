"""Command line: `python -m drone_sfm reconstruct IMAGES -o SITE [options]` (called by `swarmtwin reconstruct`)."""

import argparse
import sys

from pathlib import Path

from .config import CAMERA_MODELS, MAPPERS, MATCHERS, SCREEN_MODES, ReconOptions
from .errors import ReconError
from .progress import Progress


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="drone_sfm", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("reconstruct", help="image folder -> COLMAP sparse model in the site frame")
    r.add_argument("images", type=Path)
    r.add_argument("-o", "--output", type=Path, required=True, help="site folder to write")
    d = ReconOptions()
    r.add_argument("--max-image-size", type=int, default=d.max_image_size)
    r.add_argument("--matcher", choices=MATCHERS, default=d.matcher)
    r.add_argument("--mapper", choices=MAPPERS, default=d.mapper)
    r.add_argument("--screen", choices=SCREEN_MODES, default=d.screen,
                   help="drop blurred / badly exposed outliers before SfM (auto: clear outliers only)")
    r.add_argument("--camera-model", choices=CAMERA_MODELS, default=d.camera_model)
    r.add_argument("--max-num-features", type=int, default=d.max_num_features)
    r.add_argument("--no-gps", action="store_true", help="ignore EXIF GPS (arbitrary frame)")
    r.add_argument("--seed", type=int, default=d.seed)
    r.add_argument("--threads", type=int, default=d.num_threads)
    r.add_argument("--progress", choices=("text", "json"), default="text")
    r.add_argument("-v", "--verbose", action="count", default=0)
    return p


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    progress = Progress(args.progress, verbose=args.verbose > 0)
    import pycolmap  # after argument parsing: --help stays fast

    pycolmap.logging.minloglevel = 0 if args.verbose > 1 else 2
    pycolmap.logging.stderrthreshold = 0 if args.verbose > 1 else 2
    opts = ReconOptions(
        max_image_size=args.max_image_size, matcher=args.matcher, mapper=args.mapper,
        camera_model=args.camera_model, screen=args.screen, max_num_features=args.max_num_features, use_gps=not args.no_gps,
        seed=args.seed, num_threads=args.threads,
    )
    from .pipeline import reconstruct

    try:
        reconstruct(args.images, args.output, opts, progress)
    except ReconError as e:
        progress.error(e)
        return 2
    progress.done(str(args.output / "reconstruct.json"))
    return 0


if __name__ == "__main__":
    sys.exit(main())

