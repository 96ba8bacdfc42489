"""The peer benchmark's bookkeeping (`python/benchmarks/sb3_peer.py`): its figures over seeds, its resume, its
refusals. Stable-Baselines3 itself is not installed here (`make sb3-peer` has its own venv): nothing below trains."""

import importlib.util
import json
import sys
import types

import numpy as np
import pytest

from conftest import REPO


@pytest.fixture(scope="module")
def peer():
    spec = importlib.util.spec_from_file_location("sb3_peer", REPO / "python/benchmarks/sb3_peer.py")
    m = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(m)
    return m


def run(seed, returns, risk=1.0, fusion=90.0, sps=None):
    return {"seed": seed, "eval_returns": returns, "eval_mean_return": float(np.mean(returns)),
            "eval_mean_risk": risk, "eval_median_fusion_time_s": fusion, "steps_per_second": sps}


def test_a_learner_is_the_mean_of_its_seeds(peer):
    row = peer.learner("x", [run(1, [-1.0, -3.0], risk=2.0, sps=10.0), run(2, [-3.0, -5.0], risk=4.0, sps=30.0)])
    assert row["seeds"] == [1, 2]
    assert row["eval_seed_returns"] == [-2.0, -4.0]
    assert row["eval_mean_return"] == -3.0
    # Each held-out episode averaged over the seeds, for the paired comparison on the same episodes.
    assert row["eval_returns"] == [-2.0, -4.0]
    assert row["eval_mean_risk"] == 3.0
    assert row["steps_per_second"] == 20.0
    # Student t over the 2 episodes' seed-averaged returns (-2, -4): 12.706 * sqrt(2) / sqrt(2).
    lo, hi = row["eval_return_ci95"]
    assert lo == pytest.approx(-3.0 - 12.7062, abs=1e-3) and hi == pytest.approx(-3.0 + 12.7062, abs=1e-3)
    assert all("eval_returns" not in r for r in row["runs"])


def test_a_finished_sb3_run_is_read_back_not_retrained(peer, tmp_path, monkeypatch):
    a = types.SimpleNamespace(steps=1000, scenario="fission_fusion", episodes=3)
    settings = {"start_pool": 8}
    key = {"seed": 2, "steps": 1000, "scenario": "fission_fusion", "episodes": 3, "env": settings}
    stored = run(2, [-1.0, -2.0, -3.0])
    (tmp_path / "sb3_seed2.json").write_text(json.dumps({"key": key, "run": stored}))
    # Training would import torch and Stable-Baselines3: make both unimportable, so a retrain raises.
    monkeypatch.setitem(sys.modules, "torch", None)
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    assert peer.sb3_run(tmp_path, 2, a, settings) == stored
    # Other inputs (here the step count) are another run: not served from the file.
    with pytest.raises(ImportError):
        peer.sb3_run(tmp_path, 2, types.SimpleNamespace(steps=2000, scenario="fission_fusion", episodes=3), settings)


def test_ours_must_name_a_policy_folder(peer, tmp_path):
    with pytest.raises(SystemExit, match="LABEL=POLICY_DIR"):
        peer.parse_ours(str(tmp_path))
    with pytest.raises(SystemExit, match="has no policy.json"):
        peer.parse_ours(f"mine={tmp_path}")


def test_seeds_must_be_integers(peer, tmp_path, monkeypatch):
    monkeypatch.setattr(sys, "argv", ["sb3_peer.py", "-o", str(tmp_path), "--seeds", "1,two"])
    with pytest.raises(SystemExit, match="--seeds '1,two': expected integers"):
        peer.main()
    assert not any(tmp_path.iterdir())
