"""The drone's gimbal attitude from XMP (DJI writes it as attributes; other tools as elements)."""

from drone_sfm.exif import _xmp_degrees


def test_gimbal_pitch_from_attributes_and_elements():
    attr = b'<rdf:Description drone-dji:GimbalRollDegree="+0.00" drone-dji:GimbalPitchDegree="-89.90" />'
    assert _xmp_degrees(attr, "GimbalPitchDegree") == -89.9
    assert _xmp_degrees(attr, "GimbalRollDegree") == 0.0
    elem = b"<drone-dji:GimbalPitchDegree>-45.5</drone-dji:GimbalPitchDegree>"
    assert _xmp_degrees(elem, "GimbalPitchDegree") == -45.5
    assert _xmp_degrees(b"<x/>", "GimbalPitchDegree") is None
