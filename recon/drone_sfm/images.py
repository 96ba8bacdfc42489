"""Scan the input folder, validate every image, and write the (downscaled) copies that COLMAP reads."""

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

from PIL import Image, ImageOps

from .errors import ReconError
from .exif import ExifInfo, read_exif, rescaled_exif

IMAGE_EXTENSIONS = {".jpg", ".jpeg", ".png", ".tif", ".tiff"}


@dataclass
class InputImage:
    name: str  # file name, also the COLMAP image name
    source: Path
    width: int  # size of the copy COLMAP sees
    height: int
    exif: ExifInfo

    @property
    def camera_key(self) -> str:
        return self.exif.camera_key(self.width, self.height)


def scan_folder(folder: Path) -> list[Path]:
    """Image files of `folder`, sorted by name (errors name the folder and the fix)."""
    if not folder.exists():
        raise ReconError("missing_folder", f"image folder {folder} does not exist",
                         "pass the folder that holds the photos", str(folder))
    if not folder.is_dir():
        raise ReconError("not_a_folder", f"{folder} is not a folder", "pass the folder that holds the photos",
                         str(folder))
    entries = sorted(p for p in folder.iterdir() if p.is_file() and not p.name.startswith("."))
    if not entries:
        raise ReconError("empty_folder", f"image folder {folder} is empty",
                         "copy the photos (JPEG/PNG/TIFF) into it", str(folder))
    files = [p for p in entries if p.suffix.lower() in IMAGE_EXTENSIONS]
    if not files:
        raise ReconError("no_images", f"image folder {folder} holds no images ({len(entries)} other files)",
                         "the folder must hold .jpg/.jpeg/.png/.tif photos", str(folder))
    return files


def open_image(path: Path) -> tuple[Image.Image | None, str | None]:
    """Fully decode an image; returns (image, None) or (None, reason) for an empty/corrupt/truncated file."""
    if path.stat().st_size == 0:
        return None, "the file is empty"
    try:
        with Image.open(path) as im:
            im.load()  # decodes every pixel: truncated JPEGs raise here
            return ImageOps.exif_transpose(im) if im.getexif().get(0x0112, 1) != 1 else im.copy(), None
    except Exception as e:  # PIL raises many types for corrupt data
        return None, f"cannot decode it ({type(e).__name__}: {e})"


def prepare_images(src_dir: Path, out_dir: Path, max_size: int, quality: int, progress) -> tuple[list[InputImage], list[dict]]:
    """Validate and copy every image into `out_dir`, downscaled so its longest side is <= max_size.

    Corrupt or truncated images are skipped with a warning. Copies that already exist with the right size are
    reused (resume). Each copy is written to a temporary name and renamed, so a half-written file never looks done.
    """
    files = scan_folder(src_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    images: list[InputImage] = []
    skipped: list[dict] = []
    progress.step("images", "start", f"{len(files)} files", total=len(files))
    for k, path in enumerate(files):
        im, why = open_image(path)
        if im is None:
            progress.warn(f"skipping {path}: {why}; replace or remove the file")
            skipped.append({"file": str(path), "reason": why})
            progress.progress("images", k + 1, len(files), path.name)
            continue
        info = read_exif(im)
        w, h = im.size
        scale = 1.0
        if max_size and max(w, h) > max_size:
            scale = max_size / max(w, h)
        nw, nh = max(1, round(w * scale)), max(1, round(h * scale))
        dst = out_dir / path.name
        if not (dst.exists() and _size_of(dst) == (nw, nh)):
            copy = im if scale == 1.0 else im.resize((nw, nh), Image.Resampling.LANCZOS)
            tmp = dst.with_name(f".tmp-{dst.name}")
            fmt = "JPEG" if path.suffix.lower() in (".jpg", ".jpeg") else None
            kwargs = {"quality": quality, "exif": rescaled_exif(im, nw / w)} if fmt == "JPEG" else {}
            if fmt == "JPEG" and im.info.get("xmp"):
                kwargs["xmp"] = im.info["xmp"]  # the drone's gimbal attitude (georeference.py)
            if copy.mode not in ("RGB", "L"):
                copy = copy.convert("RGB")
            copy.save(tmp, format=fmt or Image.registered_extensions().get(path.suffix.lower()), **kwargs)
            os.replace(tmp, dst)
        images.append(InputImage(path.name, path, nw, nh, info))
        progress.progress("images", k + 1, len(files), path.name)
    if not images:
        raise ReconError("no_readable_images", f"none of the {len(files)} images in {src_dir} can be read",
                         "check the files: all were empty, truncated or corrupt", str(src_dir))
    if len(images) < 2:
        raise ReconError("single_image", f"only one readable image ({images[0].name}) in {src_dir}",
                         "structure from motion needs at least 2 overlapping photos (10 or more is better)",
                         str(src_dir))
    progress.step("images", "done", f"{len(images)} images, {len(skipped)} skipped")
    return images, skipped


def _size_of(path: Path) -> tuple[int, int] | None:
    try:
        with Image.open(path) as im:
            return im.size
    except Exception:
        return None


def fingerprint(images: list[InputImage], extra: str) -> str:
    """A hash of the inputs (names, sizes, mtimes) and options that decides whether earlier work can be reused."""
    h = hashlib.sha256(extra.encode())
    for im in images:
        st = im.source.stat()
        h.update(f"{im.name}|{st.st_size}|{int(st.st_mtime)}|{im.width}x{im.height}".encode())
    return h.hexdigest()[:16]
