"""Sweeps on Ray's local cluster: equal to the same cells run one by one, resume after a killed driver, a failing
cell recorded, a killed worker re-run, bad input exits 2."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")
from swarmtwin import sweep  # noqa: E402

GRID = """scenario = "fission_fusion"
seeds = {seeds}
runs_per_task = {rpt}
[grid]
"fission.subswarms" = [1, 2]
"disturbance.count" = [1, 3]
"""


def write(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def table(out: Path) -> list[dict]:
    import pyarrow.parquet as pq

    rows = pq.read_table(out / "results.parquet").to_pylist()
    for r in rows:
        r.pop("seconds")
    return sorted(rows, key=lambda r: (r["cell"], r["seed"]))


def driver(sweep_file: Path, out: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "swarmtwin.sweep", str(sweep_file), "-o", str(out), "--workers", "2",
         "--no-progress"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
    )


def lines(out: Path) -> int:
    p = out / "results.jsonl"
    return len(p.read_text().splitlines()) if p.exists() else 0


def test_sweep_equals_the_cells_run_one_by_one(tmp_path):
    f = write(tmp_path, GRID.format(seeds=3, rpt=2))
    summary = sweep.run(f, tmp_path / "out", workers=2, progress=False)
    rows = table(tmp_path / "out")
    s = sweep.load(f)
    assert len(rows) == len(s.cells) * 3
    for r in rows:
        cell = {k: r[k] for k in s.keys}
        direct = sweep.run_one(s.scenario, None, cell, r["seed"])
        for k, v in direct.items():
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                assert r[f"m.{k}"] == pytest.approx(v, nan_ok=True), (cell, r["seed"], k)
    assert {c["runs"] for c in summary["cells"]} == {3}
    assert (tmp_path / "out/results.csv").read_text().count("\n") == len(rows) + 1
    assert (tmp_path / "out/summary.png").stat().st_size > 1000
    # A rerun flies nothing and keeps the table.
    before = lines(tmp_path / "out")
    sweep.run(f, tmp_path / "out", workers=2, progress=False)
    assert lines(tmp_path / "out") == before
    assert table(tmp_path / "out") == rows


def test_a_failing_cell_is_recorded_and_the_sweep_finishes(tmp_path):
    f = write(tmp_path, 'scenario = "fission_fusion"\nseeds = 2\nmax_retries = 1\n[grid]\n"world.n_uavs" = [20, 0]\n')
    summary = sweep.run(f, tmp_path / "out", workers=2, progress=False)
    rows = table(tmp_path / "out")
    bad = [r for r in rows if r["world.n_uavs"] == 0]
    good = [r for r in rows if r["world.n_uavs"] == 20]
    assert len(bad) == 2 and all(r["status"] == "error" and "n_uavs" in r["error"] for r in bad), bad
    assert len(good) == 2 and all(r["status"] == "ok" for r in good)
    assert [c["failed"] for c in summary["cells"]] == [0, 2]


def test_resume_after_the_driver_is_killed(tmp_path):
    f = write(tmp_path, GRID.format(seeds=12, rpt=1))
    out = tmp_path / "out"
    p = driver(f, out)
    deadline = time.monotonic() + 120
    while lines(out) < 6 and time.monotonic() < deadline and p.poll() is None:
        time.sleep(0.2)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    done = lines(out)
    assert 0 < done < 48, done
    subprocess.run([str(Path(sys.executable).parent / "ray"), "stop", "--force"], capture_output=True)
    p = driver(f, out)
    assert p.wait(timeout=300) == 0, p.stderr.read().decode()
    assert f"{done} finished before".encode() in p.stdout.read()
    resumed = table(out)
    clean = tmp_path / "clean"
    sweep.run(f, clean, workers=2, progress=False)
    assert resumed == [dict(r) for r in table(clean)]


def test_a_killed_worker_loses_nothing(tmp_path):
    f = write(tmp_path, GRID.format(seeds=12, rpt=3))
    out = tmp_path / "out"
    p = driver(f, out)
    killed = None
    deadline = time.monotonic() + 120
    while killed is None and time.monotonic() < deadline and p.poll() is None:
        ps = subprocess.run(["pgrep", "-f", "ray::run_task"], capture_output=True, text=True).stdout.split()
        if ps and lines(out) >= 3:
            killed = int(ps[0])
            os.kill(killed, signal.SIGKILL)
        time.sleep(0.1)
    assert killed, "no worker was running a task"
    assert p.wait(timeout=300) == 0, p.stderr.read().decode()
    rows = table(out)
    assert len(rows) == 48 and all(r["status"] == "ok" for r in rows), [r for r in rows if r["status"] != "ok"]


@pytest.mark.parametrize(
    "text, words",
    [
        ('scenario = "fission_fusion"\n[grid]\n"fission.nsub" = [1]\n', ["fission.nsub", "fission.n_sub"]),
        ('scenario = "fission_fusion"\n[grid]\n', ["grid is empty"]),
        ('scenario = "fission_fusion"\nseeds = 0\n[grid]\n"fission.n_sub" = [3]\n', ["seeds = 0"]),
        ('scenario = "fission_fusion"\n[grid]\n"fission.n_sub" = []\n', ["non-empty list"]),
        ('scenario = "fission_fusion"\n[expect]\ncolisions = "== 0"\n[grid]\n"fission.n_sub" = [3]\n',
         ["colisions"]),
    ],
)
def test_bad_sweep_files_exit_2(tmp_path, text, words):
    f = write(tmp_path, text)
    r = subprocess.run([sys.executable, "-m", "swarmtwin.sweep", str(f), "-o", str(tmp_path / "o")],
                       capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    for w in words:
        assert w in r.stderr, r.stderr


def test_an_address_that_does_not_answer_fails_within_seconds(tmp_path):
    f = write(tmp_path, GRID.format(seeds=1, rpt=1))
    t = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "swarmtwin.sweep", str(f), "-o", str(tmp_path / "o"),
                        "--address", "127.0.0.1:1"], capture_output=True, text=True)
    assert r.returncode == 2 and "no Ray head answers" in r.stderr, r.stderr
    assert time.monotonic() - t < 20


def test_an_edited_scenario_file_is_flown_again(tmp_path):
    scen = write(tmp_path, 'base = "fission_fusion"\n[time]\nduration = 40\n', "short.toml")
    f = write(tmp_path, 'scenario = "short.toml"\nseeds = 2\n[grid]\n"disturbance.count" = [1]\n')
    sweep.run(f, tmp_path / "out", workers=1, progress=False)
    assert lines(tmp_path / "out") == 2
    scen.write_text('base = "fission_fusion"\n[time]\nduration = 50\n')
    sweep.run(f, tmp_path / "out", workers=1, progress=False)
    assert lines(tmp_path / "out") == 4
    durations = sorted({r["m.duration_s"] for r in sweep.read_rows(tmp_path / "out")})
    assert durations == [40.0, 50.0]
