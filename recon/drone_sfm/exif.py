"""EXIF facts the reconstruction needs: camera identity, focal length, GPS and capture time; from the XMP packet,
the gimbal pitch/roll that drones record (DJI's `drone-dji:GimbalPitchDegree`: -90 looks straight down)."""

import re
from dataclasses import dataclass
from datetime import datetime

from PIL import Image

EXIF_IFD = 0x8769
GPS_IFD = 0x8825
TAG_MAKE, TAG_MODEL, TAG_DATETIME, TAG_ORIENTATION = 0x010F, 0x0110, 0x0132, 0x0112
TAG_DATETIME_ORIGINAL, TAG_SUBSEC_ORIGINAL = 0x9003, 0x9291
TAG_FOCAL, TAG_FOCAL35 = 0x920A, 0xA405
TAG_FP_XRES, TAG_FP_YRES = 0xA20E, 0xA20F
TAG_PIXEL_X, TAG_PIXEL_Y = 0xA002, 0xA003
TAG_MAKERNOTE = 0x927C


@dataclass
class ExifInfo:
    make: str = ""
    model: str = ""
    focal_mm: float | None = None
    focal_35mm: float | None = None
    lat: float | None = None
    lon: float | None = None
    alt: float | None = None
    timestamp: float | None = None  # seconds since the epoch (camera clock, no time zone)
    # Camera attitude against gravity from the drone's XMP (degrees; pitch -90 = nadir), when recorded.
    gimbal_pitch_deg: float | None = None
    gimbal_roll_deg: float | None = None

    @property
    def has_gps(self) -> bool:
        return self.lat is not None and self.lon is not None

    def camera_key(self, width: int, height: int) -> str:
        """One COLMAP camera per distinct make/model/image size."""
        return f"{self.make or 'unknown'}|{self.model or 'unknown'}|{width}x{height}"


def _clean(s) -> str:
    if isinstance(s, bytes):
        s = s.decode("latin-1", "ignore")
    return str(s).replace("\x00", "").strip()


def _float(v) -> float | None:
    try:
        f = float(v)
    except (TypeError, ValueError, ZeroDivisionError):
        return None
    return f if f == f and f not in (float("inf"), float("-inf")) else None


def _dms(v, ref) -> float | None:
    try:
        d, m, s = (float(x) for x in v)
    except (TypeError, ValueError, ZeroDivisionError):
        return None
    deg = d + m / 60.0 + s / 3600.0
    if _clean(ref).upper() in ("S", "W"):
        deg = -deg
    return deg


def _time(exif_ifd, base) -> float | None:
    raw = exif_ifd.get(TAG_DATETIME_ORIGINAL) or base.get(TAG_DATETIME)
    if not raw:
        return None
    try:
        t = datetime.strptime(_clean(raw), "%Y:%m:%d %H:%M:%S").timestamp()
    except ValueError:
        return None
    sub = _clean(exif_ifd.get(TAG_SUBSEC_ORIGINAL, ""))
    if sub.isdigit():
        t += float("0." + sub)
    return t


def _xmp_degrees(xmp: bytes, name: str) -> float | None:
    """A `drone-dji:<name>` value from an XMP packet, as an attribute or as an element."""
    m = re.search(rb":" + name.encode() + rb'(?:="|>)\s*([-+]?[0-9]*\.?[0-9]+)', xmp)
    return _float(m.group(1).decode()) if m else None


def read_exif(img: Image.Image) -> ExifInfo:
    ex = img.getexif()
    eifd = ex.get_ifd(EXIF_IFD)
    gps = ex.get_ifd(GPS_IFD)
    info = ExifInfo(
        make=_clean(ex.get(TAG_MAKE, "")),
        model=_clean(ex.get(TAG_MODEL, "")),
        focal_mm=_float(eifd.get(TAG_FOCAL)),
        focal_35mm=_float(eifd.get(TAG_FOCAL35)),
        timestamp=_time(eifd, ex),
    )
    if 2 in gps and 4 in gps:
        lat, lon = _dms(gps[2], gps.get(1, "N")), _dms(gps[4], gps.get(3, "E"))
        if lat is not None and lon is not None and (abs(lat) > 1e-9 or abs(lon) > 1e-9):
            info.lat, info.lon = lat, lon
            alt = _float(gps.get(6))
            if alt is not None and gps.get(5) in (1, b"\x01"):
                alt = -alt
            info.alt = alt if alt is not None else 0.0
    xmp = img.info.get("xmp")
    if isinstance(xmp, (bytes, str)):
        xmp = xmp.encode() if isinstance(xmp, str) else xmp
        info.gimbal_pitch_deg = _xmp_degrees(xmp, "GimbalPitchDegree")
        info.gimbal_roll_deg = _xmp_degrees(xmp, "GimbalRollDegree")
    return info


def rescaled_exif(img: Image.Image, scale: float) -> bytes:
    """EXIF bytes for a copy resized by `scale`, with the focal-plane resolution and pixel-dimension tags rescaled.

    COLMAP derives the focal prior from FocalPlaneX/YResolution when there is no 35 mm tag; those tags refer to the
    original pixel grid, so copying them verbatim into a downscaled image gives a wrong focal prior.
    """
    ex = img.getexif()
    ex[TAG_ORIENTATION] = 1  # pixels are written upright (exif_transpose)
    eifd = ex.get_ifd(EXIF_IFD)
    eifd.pop(TAG_MAKERNOTE, None)  # vendor blobs with absolute offsets do not survive a rewrite
    for tag in (TAG_FP_XRES, TAG_FP_YRES):
        if tag in eifd and _float(eifd[tag]):
            eifd[tag] = float(eifd[tag]) * scale
    w, h = img.size
    if TAG_PIXEL_X in eifd or TAG_PIXEL_Y in eifd:
        eifd[TAG_PIXEL_X] = max(1, round(w * scale))
        eifd[TAG_PIXEL_Y] = max(1, round(h * scale))
    ex.get_ifd(GPS_IFD)  # load the GPS IFD so that it is written back
    return ex.tobytes()
