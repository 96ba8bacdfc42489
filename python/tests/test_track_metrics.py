"""`swarmtwin eval-tracks` (the Rust tracking metrics every run writes) against TrackEval, the field's reference
implementation, on the same sequences: random ones with switches, gaps, false tracks and empty frames, and the
tracks.json of a real run. HOTA/DetA/AssA/LocA (means over TrackEval's 19 alphas), MOTA, MOTP, IDSW, Frag, MT, ML,
IDF1 and the ID counts must agree to 1e-6."""

import json
import subprocess

import numpy as np
import pytest

trackeval = pytest.importorskip("trackeval")


def trackeval_scores(seq: dict) -> dict:
    """TrackEval's HOTA, CLEAR and Identity metrics of a sequence, ids relabelled as TrackEval's loaders do."""
    d_max = seq["match_distance_m"]
    frames = seq["frames"]
    gmap = {g: k for k, g in enumerate(sorted({i for f in frames for i, _ in f["gt"]}))}
    tmap = {t: k for k, t in enumerate(sorted({i for f in frames for i, _ in f["tracks"]}))}
    gt_ids, tr_ids, sims = [], [], []
    for f in frames:
        g = np.array([gmap[i] for i, _ in f["gt"]], dtype=int)
        t = np.array([tmap[i] for i, _ in f["tracks"]], dtype=int)
        gp = np.array([p for _, p in f["gt"]], dtype=float).reshape(-1, 3)
        tp = np.array([p for _, p in f["tracks"]], dtype=float).reshape(-1, 3)
        dist = np.sqrt(((gp[:, None, :] - tp[None, :, :]) ** 2).sum(-1))
        gt_ids.append(g)
        tr_ids.append(t)
        sims.append(np.maximum(0.0, 1.0 - dist / d_max))
    data = {
        "num_timesteps": len(frames),
        "num_gt_ids": len(gmap),
        "num_tracker_ids": len(tmap),
        "num_gt_dets": int(sum(len(g) for g in gt_ids)),
        "num_tracker_dets": int(sum(len(t) for t in tr_ids)),
        "gt_ids": gt_ids,
        "tracker_ids": tr_ids,
        "similarity_scores": sims,
    }
    from trackeval.metrics import CLEAR, HOTA, Identity

    h = HOTA().eval_sequence(data)
    c = CLEAR().eval_sequence(data)
    i = Identity().eval_sequence(data)
    return {
        "hota": float(np.mean(h["HOTA"])),
        "deta": float(np.mean(h["DetA"])),
        "assa": float(np.mean(h["AssA"])),
        "loca": float(np.mean(h["LocA"])),
        "mota": float(c["MOTA"]),
        "motp": float(c["MOTP"]),
        "id_switches": int(c["IDSW"]),
        "fragmentations": int(c["Frag"]),
        "mostly_tracked": int(c["MT"]),
        "mostly_lost": int(c["ML"]),
        "true_positives": int(c["CLR_TP"]),
        "false_negatives": int(c["CLR_FN"]),
        "false_positives": int(c["CLR_FP"]),
        "idf1": float(i["IDF1"]),
        "idtp": int(i["IDTP"]),
        "idfn": int(i["IDFN"]),
        "idfp": int(i["IDFP"]),
    }


def ours(swarmtwin_bin, seq: dict, tmp_path) -> dict:
    p = tmp_path / "tracks.json"
    p.write_text(json.dumps(seq))
    out = subprocess.run([str(swarmtwin_bin), "eval-tracks", str(p)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def random_sequence(rng: np.random.Generator, n_frames: int = 60, n_obj: int = 4) -> dict:
    """Objects on random walks; a tracker that follows them with noise, drops them at random, swaps ids now and
    then, and adds false tracks; some frames with no objects or no tracks."""
    pos = rng.uniform(-20, 20, size=(n_obj, 3))
    ids = list(range(100, 100 + n_obj))
    next_id = 500
    frames = []
    for k in range(n_frames):
        pos += rng.normal(0, 0.4, size=pos.shape)
        present = rng.random(n_obj) > 0.1
        gt = [[int(i), [float(x) for x in pos[j]]] for j, i in enumerate(range(n_obj)) if present[j]]
        tracks = []
        for j in range(n_obj):
            if not present[j] or rng.random() < 0.15:
                continue
            if rng.random() < 0.03:  # the tracker loses the identity
                ids[j] = next_id
                next_id += 1
            tracks.append([ids[j], [float(x) for x in pos[j] + rng.normal(0, 0.5, 3)]])
        # False tracks (ids unique within a frame, as a tracker's are).
        for i in rng.choice(np.arange(900, 905), size=min(5, rng.poisson(0.7)), replace=False):
            tracks.append([int(i), [float(x) for x in rng.uniform(-25, 25, 3)]])
        if k % 17 == 5:
            tracks = []
        if k % 23 == 7:
            gt = []
        frames.append({"t": float(k), "gt": gt, "tracks": tracks})
    return {"match_distance_m": 2.0, "frames": frames}


def assert_equal_scores(a: dict, b: dict):
    for k, v in b.items():
        assert a[k] == pytest.approx(v, abs=1e-6), f"{k}: ours {a[k]} vs TrackEval {v}"


@pytest.mark.parametrize("seed", range(6))
def test_equals_trackeval_on_random_sequences(swarmtwin_bin, tmp_path, seed):
    seq = random_sequence(np.random.default_rng(seed))
    ref = trackeval_scores(seq)
    assert 0.0 < ref["hota"] < 1.0 and ref["id_switches"] > 0, ref
    assert_equal_scores(ours(swarmtwin_bin, seq, tmp_path), ref)


def test_equals_trackeval_on_a_run(swarmtwin_bin, tmp_path):
    """A simulated run's own tracks.json, and the scores it wrote to metrics.json."""
    run = tmp_path / "run"
    out = subprocess.run(
        [str(swarmtwin_bin), "simulate", "fission_fusion", "-o", str(run), "--no-plots"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    seq = json.loads((run / "tracks.json").read_text())
    assert seq["frames"], "a run writes its sequence"
    ref = trackeval_scores(seq)
    assert_equal_scores(ours(swarmtwin_bin, seq, tmp_path), ref)
    metrics = json.loads((run / "metrics.json").read_text())
    assert_equal_scores(metrics["tracking"], ref)
    assert metrics["hota"] == pytest.approx(ref["hota"], abs=1e-9)
    # Ground truth is a perfect detector through the same tracker: every disturbance found, no ID switch, and the
    # only false positives are the neutralised disturbances' tracks coasting `max_coast_s` (3 s) after they left the
    # fight (`disturbance.neutralise_after_s`): 3 ticks for each of the 3.
    assert ref["false_negatives"] == 0 and ref["id_switches"] == 0, ref
    assert ref["false_positives"] <= 9 and ref["deta"] > 0.9 and ref["mota"] > 0.9, ref


def test_bad_sequences_are_refused(swarmtwin_bin, tmp_path):
    p = tmp_path / "bad.json"
    p.write_text('{"frames": 3}')
    out = subprocess.run([str(swarmtwin_bin), "eval-tracks", str(p)], capture_output=True, text=True)
    assert out.returncode == 2 and "not a tracking sequence" in out.stderr
    twice = {"t": 0.0, "gt": [[0, [0.0, 0.0, 0.0]]], "tracks": [[4, [0.0, 0.0, 0.0]], [4, [1.0, 0.0, 0.0]]]}
    p.write_text(json.dumps({"match_distance_m": 2.0, "frames": [twice]}))
    out = subprocess.run([str(swarmtwin_bin), "eval-tracks", str(p)], capture_output=True, text=True)
    assert out.returncode == 2 and "twice" in out.stderr
    p.write_text(json.dumps({"match_distance_m": 0, "frames": []}))
    out = subprocess.run([str(swarmtwin_bin), "eval-tracks", str(p)], capture_output=True, text=True)
    assert out.returncode == 2 and "--match-distance" in out.stderr
