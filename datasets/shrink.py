"""Make a small shipped copy of a photo set: images downscaled (EXIF, GPS and the focal prior kept right).

    .venv/bin/python datasets/shrink.py ../shared/datasets/brighton_beach datasets/brighton_beach --max-size 1600

Copies the LICENSE and README of the source set beside the images.
"""

import argparse
import shutil
from pathlib import Path

from drone_sfm.images import prepare_images
from drone_sfm.progress import Progress


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("source", type=Path, help="dataset folder with images/ and LICENSE")
    ap.add_argument("dest", type=Path)
    ap.add_argument("--max-size", type=int, default=1600)
    ap.add_argument("--quality", type=int, default=90)
    a = ap.parse_args()
    prepare_images(a.source / "images", a.dest / "images", a.max_size, a.quality, Progress("text"))
    for name in ("LICENSE", "README.md"):
        if (a.source / name).exists():
            shutil.copy(a.source / name, a.dest / name)


if __name__ == "__main__":
    main()
