"""A detector brought by the user: an ONNX model (`detector="onnx:PATH"`) and a Python callable that returns the
same boxes give the same flight, and a callable that fails stops the run with its own exception."""

from __future__ import annotations

import struct

import numpy as np
import pytest

import swarmtwin

W, H, STRIDE, TOL, BOX = 64, 48, 4, 0.1, 8.0
BODY = np.array([0.12, 0.12, 0.14], dtype=np.float32)


def write_site(d):
    """A site of known geometry: a 160 m square of opaque grass-coloured splats at z = 0 (3DGS PLY) and its
    collision mesh (two triangles)."""
    d.mkdir()
    xs = np.arange(-80.0, 80.01, 1.5, dtype=np.float32)
    gx, gy = np.meshgrid(xs, xs)
    n = gx.size
    rng = np.random.default_rng(1)
    t = rng.random(n).astype(np.float32)
    colour = np.stack([0.3 + 0.4 * t, 0.45 + 0.2 * t, 0.2 + 0.3 * t], axis=1)
    f_dc = (colour - 0.5) / 0.28209479177387814
    cols = {
        "x": gx.ravel(), "y": gy.ravel(), "z": np.zeros(n), "nx": np.zeros(n), "ny": np.zeros(n), "nz": np.zeros(n),
        "f_dc_0": f_dc[:, 0], "f_dc_1": f_dc[:, 1], "f_dc_2": f_dc[:, 2],
        "opacity": np.full(n, 3.0),  # logit: 0.95
        "scale_0": np.full(n, np.log(0.9)), "scale_1": np.full(n, np.log(0.9)), "scale_2": np.full(n, np.log(0.05)),
        "rot_0": np.ones(n), "rot_1": np.zeros(n), "rot_2": np.zeros(n), "rot_3": np.zeros(n),
    }
    header = "ply\nformat binary_little_endian 1.0\n" + f"element vertex {n}\n"
    header += "".join(f"property float {k}\n" for k in cols) + "end_header\n"
    body = np.stack([np.asarray(v, dtype=np.float32) for v in cols.values()], axis=1).astype("<f4").tobytes()
    (d / "splats.ply").write_bytes(header.encode() + body)
    (d / "collision.ply").write_text(
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
        "element face 2\nproperty list uchar int vertex_indices\nend_header\n"
        "-200 -200 0\n200 -200 0\n200 200 0\n-200 200 0\n3 0 1 2\n3 0 2 3\n"
    )
    return d


def nms(boxes: list[list[float]], iou: float) -> list[list[float]]:
    """Greedy NMS, best score first (ties: earlier first), as the onnx: decoder does."""
    order = sorted(range(len(boxes)), key=lambda i: (-boxes[i][4], i))
    kept: list[list[float]] = []
    for i in order:
        b = boxes[i]
        ok = True
        for k in kept:
            w = max(0.0, min(b[2], k[2]) - max(b[0], k[0]))
            h = max(0.0, min(b[3], k[3]) - max(b[1], k[1]))
            inter = w * h
            union = (b[2] - b[0]) * (b[3] - b[1]) + (k[2] - k[0]) * (k[3] - k[1]) - inter
            if union > 0 and inter / union > iou:
                ok = False
                break
        if ok:
            kept.append(b)
    return kept


def colour_boxes(rgb, depth, cameras):
    """The colour model's boxes computed in numpy: per cell, 1 - (best pixel's distance to the colour) / TOL."""
    assert rgb.dtype == np.uint8 and rgb.shape[1:] == (H, W, 3) and depth.shape == rgb.shape[:3]
    assert len(cameras) == rgb.shape[0] and {"fx", "rotation", "centre", "uav", "t"} <= set(cameras[0])
    x = rgb.astype(np.float32) / np.float32(255.0)
    d = np.abs(x - BODY).max(axis=3)  # [N, H, W]
    cells = d.reshape(len(x), H // STRIDE, STRIDE, W // STRIDE, STRIDE).min(axis=(2, 4))
    score = np.maximum(np.float32(0.0), np.float32(TOL) - cells) * np.float32(1.0 / TOL)
    out = []
    for s in score:
        boxes = []
        for gy, gx in zip(*np.nonzero(s >= 0.25)):
            cx, cy = (gx + 0.5) * STRIDE, (gy + 0.5) * STRIDE
            boxes.append([cx - BOX / 2, cy - BOX / 2, cx + BOX / 2, cy + BOX / 2, float(s[gy, gx])])
        out.append(nms(boxes, 0.45))
    return out


def fly(site, detector, **kw):
    return swarmtwin.simulate(
        "fission_fusion",
        seed=3,
        site=site,
        perception="camera",
        camera_size=f"{W}x{H}",
        config={"time.duration": 50.0},
        detector=detector,
        **kw,
    )


def test_onnx_and_a_python_callable_with_the_same_boxes_fly_the_same(tmp_path):
    site = write_site(tmp_path / "site")
    model = swarmtwin.colour_detector_onnx(tmp_path / "colour.onnx", W, H, stride=STRIDE, tolerance=TOL, box_px=BOX)
    a = fly(site, "onnx:" + model)
    b = fly(site, colour_boxes)
    assert a["detection"]["detector"] == "onnx:" + model
    assert b["detection"]["detector"] == "python:colour_boxes"
    da, db = a["detection"], b["detection"]
    assert da["ticks"] > 0 and sum(x["sightings"] for x in da["by_distance"]) > 0, "the model saw the aircraft"
    for k in ("precision", "recall", "range_error_m", "friend_rejections"):
        assert da[k] == db[k], k
    assert [x["sightings"] for x in da["by_distance"]] == [x["sightings"] for x in db["by_distance"]]
    np.testing.assert_array_equal(a["trajectories"]["position"], b["trajectories"]["position"])


def test_a_failing_detector_stops_the_run_with_its_exception(tmp_path):
    site = write_site(tmp_path / "site")

    class Broken(Exception):
        pass

    def raises(rgb, depth, cameras):
        raise Broken("no weights")

    with pytest.raises(Broken, match="no weights") as e:
        fly(site, raises, output=tmp_path / "run")
    assert any("t = 0 s" in n for n in getattr(e.value, "__notes__", [])), e.value
    assert not (tmp_path / "run" / "metrics.json").exists()

    def malformed(rgb, depth, cameras):
        return [[[5.0, 5.0, 1.0, 1.0]]] * len(cameras)

    with pytest.raises(ValueError, match=r"camera 0: x1 < x0"):
        fly(site, malformed)

    with pytest.raises(ValueError, match="box lists for"):
        fly(site, lambda rgb, depth, cameras: [])
    with pytest.raises(ValueError, match="detector must be a name"):
        fly(site, 3)
    with pytest.raises(ValueError, match="unknown detector"):
        fly(site, "yolo")
    with pytest.raises(ValueError, match="does not load"):
        (tmp_path / "junk.onnx").write_bytes(b"junk")
        fly(site, f"onnx:{tmp_path / 'junk.onnx'}")
