"""Georeferences that photogrammetry exports write beside their meshes (ContextCapture's `metadata.xml`), read for
`import-site --mesh` (a glTF's own `CESIUM_RTC` centre is read with the 3D Tiles content, in `tiles.py`)."""

from pathlib import Path

import numpy as np

from .errors import MeshError


def read_metadata_xml(path: Path):
    """The georeference a photogrammetry export writes beside its mesh (ContextCapture's `metadata.xml`): `<SRS>`
    and `<SRSOrigin>`, the vertices being offsets from that origin in that SRS. Returns (SRS for pyproj or None,
    the offset, the ENU origin for an `ENU:lat,lon` SRS or None), or None without the file."""
    import xml.etree.ElementTree as ET

    meta = path.parent / "metadata.xml"
    if not meta.is_file():
        return None
    q = str(meta)
    try:
        root = ET.parse(meta).getroot()
    except ET.ParseError as e:
        raise MeshError("bad_source", f"{meta} is not XML: {e}", "repair it, or give --crs or --origin", q) from e
    srs = (root.findtext(".//SRS") or "").strip()
    if not srs:
        raise MeshError("no_georeference", f"{meta} has no <SRS>", "give --crs or --origin", q)
    try:
        text = (root.findtext(".//SRSOrigin") or "0,0,0").replace(" ", "")
        offset = np.array([float(v) for v in text.split(",")], dtype=np.float64)
        assert offset.shape == (3,)
    except (ValueError, AssertionError) as e:
        raise MeshError("bad_source", f"{meta}: <SRSOrigin> is not x,y,z", "repair it", q) from e
    if srs.upper().startswith("ENU:"):
        try:
            lat, lon = (float(v) for v in srs[4:].split(","))
        except ValueError as e:
            raise MeshError("bad_source", f"{meta}: <SRS>{srs}</SRS> is not ENU:lat,lon", "repair it", q) from e
        return None, np.array([offset[0], offset[1], 0.0]), (lat, lon, float(offset[2]))
    return srs, offset, None
