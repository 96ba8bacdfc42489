"""`simulate --seeds` and `validate` with `--address` on a local two-node Ray cluster write what they write here,
byte for byte; a sweep that loses a node says so in one line and loses no run."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

pytest.importorskip("ray")

RAY = Path(sys.executable).with_name("ray")


class Cluster:
    """A head and one worker node on this machine, one CPU each, in their own Ray temp folder (so no other test's
    `ray.init()` finds them), each `ray start --block` in its own process group (stopped by killing the group)."""

    def __init__(self, port: int) -> None:
        self.port = port
        self.address = f"127.0.0.1:{port}"
        self.temp = tempfile.mkdtemp(prefix="/tmp/st-ray-")  # short: Ray's socket paths live under it
        common = ["--num-cpus", "1", "--disable-usage-stats", "--block"]
        self.head = self._start(["--head", "--port", str(port), "--include-dashboard=false", "--temp-dir",
                                 self.temp, *common])
        deadline = time.monotonic() + 60
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                assert time.monotonic() < deadline, "the Ray head did not start"
                time.sleep(0.2)
        self.worker = self._start(["--address", self.address, *common])
        code = (f"import ray, time\nray.init(address={self.address!r}, logging_level='ERROR')\n"
                "while sum(n['Alive'] for n in ray.nodes()) < 2: time.sleep(0.2)\n")
        subprocess.run([sys.executable, "-c", code], check=True, timeout=60)

    @staticmethod
    def _start(args: list[str]) -> subprocess.Popen:
        return subprocess.Popen([str(RAY), "start", *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                start_new_session=True)

    def kill_worker(self) -> None:
        """The worker node gone as a machine goes: its `ray start`, raylet and every process they started."""
        ps = subprocess.run(["ps", "-eo", "pid=,ppid="], capture_output=True, text=True).stdout.split()
        children: dict[int, list[int]] = {}
        for pid, ppid in zip(map(int, ps[::2]), map(int, ps[1::2])):
            children.setdefault(ppid, []).append(pid)
        tree, todo = [], [self.worker.pid]
        while todo:
            p = todo.pop()
            tree.append(p)
            todo += children.get(p, [])
        for p in tree:
            try:
                os.kill(p, signal.SIGKILL)
            except ProcessLookupError:
                pass

    def stop(self) -> None:
        for p in (self.worker, self.head):
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            p.wait(timeout=30)
        shutil.rmtree(self.temp, ignore_errors=True)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cluster():
    c = Cluster(free_port())
    yield c
    c.stop()


def files(root: Path) -> dict[str, bytes]:
    """Every file of a run folder tree but the plan's own."""
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and not p.name.startswith("plan.")}


#: What a camera run says of the machine it flew on (its speed; its renderer's threads, one per Ray task): the one
#: thing two flights of a run differ in.
MACHINE = ("frames_per_second", "seconds", "detection.frames_per_second", "detection.seconds", "renderer_detail")


def untimed(x):
    """``x`` without the keys of :data:`MACHINE`, at any depth."""
    if isinstance(x, dict):
        return {k: untimed(v) for k, v in x.items() if k not in MACHINE}
    if isinstance(x, list):
        return [untimed(v) for v in x]
    return x


def same_runs(a: dict[str, bytes], b: dict[str, bytes]) -> list[str]:
    """The files that differ: bytes, but a metrics.json without what it says of the machine."""
    def same(k: str) -> bool:
        if k.endswith("metrics.json"):
            return untimed(json.loads(a[k])) == untimed(json.loads(b[k]))
        return a[k] == b[k]

    return [k for k in a if not same(k)]


def run(cmd: list, **kw) -> subprocess.CompletedProcess:
    p = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    assert p.returncode == 0, f"{p.stdout}\n{p.stderr}"
    return p


def test_simulate_seeds_on_two_nodes_equals_here(tmp_path, swarmtwin_bin, cluster):
    here, there = tmp_path / "here", tmp_path / "there"
    run([swarmtwin_bin, "simulate", "fission_fusion", "--seeds", "4", "--jobs", "1", "-o", here])
    p = run([swarmtwin_bin, "simulate", "fission_fusion", "--seeds", "4", "--address", cluster.address, "-o", there])
    assert "on the Ray cluster" in p.stdout
    assert files(here) == files(there)
    done = [json.loads(x) for x in (there / "plan.results.jsonl").read_text().splitlines()]
    assert sorted(r["label"] for r in done) == [f"seed {s}" for s in range(4)]
    assert all(r["status"] == "ok" and r["seconds"] > 0 for r in done)


def test_validate_on_two_nodes_equals_here(tmp_path, swarmtwin_bin, cluster):
    from drone_sfm.synthetic import SurveySpec, make_survey

    make_survey(tmp_path / "survey", SurveySpec(rows=3, cols=3))
    scenario = tmp_path / "short.toml"
    scenario.write_text('base = "fission_fusion"\n[time]\nduration = 60\n')
    out = tmp_path / "val"
    validate = [swarmtwin_bin, "validate", tmp_path / "survey/images", "-o", out, "--scenario", scenario,
                "--max-image-size", "0", "--train-steps", "30", "--train-resolution", "64", "--camera-size", "32x18",
                "--perception-hz", "0.5", "--detectors", "change", "--seeds", "2"]
    subprocess.run([str(c) for c in validate], capture_output=True, text=True)  # the verdict may fail: exit 1
    here = files(out / "runs")
    report_here = json.loads((out / "report.json").read_text())
    p = subprocess.run([str(c) for c in validate + ["--rerun", "--address", cluster.address]], capture_output=True,
                       text=True)
    assert p.returncode == (0 if report_here["verdict"]["passed"] else 1), f"{p.stdout}\n{p.stderr}"
    assert "flying 6 runs on the Ray cluster" in p.stdout, p.stdout
    there = files(out / "runs")
    assert sorted(here) == sorted(there)
    assert same_runs(here, there) == []
    report = json.loads((out / "report.json").read_text())
    for k in ("verdict", "comparison", "monte_carlo", "detection", "seeds"):
        assert untimed(report[k]) == untimed(report_here[k]), k


def test_a_sweep_that_loses_a_node_says_so_in_one_line(tmp_path, swarmtwin_bin):
    c = Cluster(free_port())
    try:
        f = tmp_path / "sweep.toml"
        f.write_text('scenario = "fission_fusion"\nseeds = 40\nruns_per_task = 10\n[grid]\n'
                     '"fission.subswarms" = [1, 2]\n')
        out = tmp_path / "out"
        p = subprocess.Popen([str(swarmtwin_bin), "sweep", str(f), "-o", str(out), "--address", c.address,
                              "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and p.poll() is None:
            rows = (out / "results.jsonl").read_text().splitlines() if (out / "results.jsonl").exists() else []
            if len(rows) >= 1:
                break
            time.sleep(0.1)
        c.kill_worker()
        stdout, stderr = p.communicate(timeout=300)
        assert p.returncode == 0, f"{stdout}\n{stderr}"
        lost = [line for line in stdout.splitlines() if "lost Ray node" in line]
        assert len(lost) == 1, stdout
        assert lost[0].startswith("sweep: lost Ray node ") and "retrying what it was running elsewhere: (" in lost[0], \
            lost
        assert len(stderr.splitlines()) < 10 and "marked dead" not in stdout + stderr, stderr  # no dump of Ray's
        assert "retried" in (out / "ray_messages.log").read_text()  # Ray's own words, kept apart
        rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
        assert len(rows) == 80 and all(r["status"] == "ok" for r in rows), rows
    finally:
        c.stop()
