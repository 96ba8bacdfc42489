"""A plan of runs on a Ray cluster: what ``swarmtwin simulate --seeds N --address A`` and ``swarmtwin validate
--address A`` hand over (``python -m swarmtwin.plan PLAN.jsonl --address A``).

The plan file (written by the library's ``simulate::fly_plan``) holds one run per line: ``label`` and ``args``, the
run's arguments (one seed of one configuration, its run folder in ``args.output``). Each run is a task of the
runner sweeps use (``swarmtwin._ray``): it flies in a scratch folder on whichever node takes it, through the same
library function the CLI calls (``swarmtwin._native.fly``), and sends its run folder back. Here the folder is
written where ``args.output`` says as each run finishes (every file atomically, ``run_key.txt`` last, so a folder
is finished only when whole), and ``PLAN.results.jsonl`` gets a line per run (``label``, ``status``, ``seconds``,
``error``). Exit status: 0 when every run flew, 1 when some failed (named on stderr), 2 for bad input.

Every node needs the site (and a policy or ONNX model the runs name) at the same path, as for sweeps.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from . import _native, _ray

#: The file of a finished run folder that says it is finished (written last).
RUN_KEY_FILE = "run_key.txt"


class PlanError(ValueError):
    """A plan file that cannot be read: the message names it (exit 2)."""


def load(path: str | os.PathLike) -> list[dict[str, Any]]:
    """The runs of a plan file: ``{"label", "args"}`` each."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise PlanError(f"plan file {path}: {e}") from None
    runs = []
    for i, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        try:
            r = json.loads(line)
            if not isinstance(r.get("label"), str) or not isinstance(r.get("args"), dict) \
                    or not isinstance(r["args"].get("output"), str):
                raise ValueError("each line needs label and args with output")
        except (ValueError, AttributeError) as e:
            raise PlanError(f"plan file {path} line {i}: {e}; the plan is written by `swarmtwin simulate --seeds` "
                            f"or `swarmtwin validate` with --address") from None
        runs.append(r)
    return runs


def fly_run(args: str) -> dict[str, Any]:
    """A task's work: fly one run in a scratch folder and return its files (path in the folder -> bytes) and its
    seconds. A pure function of ``args``."""
    t = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="swarmtwin-run-") as d:
        _native.fly(args, d)
        files = {}
        for p in sorted(Path(d).rglob("*")):
            if p.is_file():
                files[p.relative_to(d).as_posix()] = p.read_bytes()
    return {"files": files, "seconds": time.perf_counter() - t}


def write_run(output: Path, files: dict[str, bytes]) -> None:
    """Write a run folder sent back by :func:`fly_run`: the key file first removed and last written."""
    output.mkdir(parents=True, exist_ok=True)
    (output / RUN_KEY_FILE).unlink(missing_ok=True)
    for rel in sorted(files, key=lambda r: r == RUN_KEY_FILE):
        p = output / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp = p.with_name(f".tmp-{p.name}")
        tmp.write_bytes(files[rel])
        os.replace(tmp, p)


def run(plan_file: str | os.PathLike, *, address: str | None, workers: int | None = None, stage: str = "plan",
        progress: bool = True) -> int:
    """Fly the plan; the number of runs that failed."""
    runs = load(plan_file)
    results = Path(plan_file).with_suffix(".results.jsonl")
    failed = 0
    with open(results, "w") as journal:

        def note(row: dict[str, Any]) -> None:
            journal.write(json.dumps(row) + "\n")
            journal.flush()

        def done(t: _ray.Task, value: dict[str, Any]) -> None:
            write_run(Path(t.key), value["files"])
            note({"label": t.label, "status": "ok", "seconds": value["seconds"], "error": None})
            if not progress:
                print(f"{stage}: {t.label} flown ({value['seconds']:.1f} s)", flush=True)

        def error(t: _ray.Task, msg: str) -> None:
            nonlocal failed
            failed += 1
            note({"label": t.label, "status": "error", "seconds": None, "error": msg})
            print(f"error: the {t.label} run: {msg}", file=sys.stderr, flush=True)

        tasks = [_ray.Task(r["label"], (json.dumps(r["args"]),), key=r["args"]["output"]) for r in runs]
        if tasks:
            _ray.init(address, workers, messages=Path(plan_file).with_suffix(".ray_messages.log"))
            try:
                _ray.run_tasks(fly_run, tasks, on_result=done, on_error=error, progress=progress, desc=stage)
            finally:
                _ray.shutdown(address)
    return failed


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m swarmtwin.plan", description=__doc__.split("\n\n")[0])
    p.add_argument("plan", help="the plan file (JSON lines: label, args)")
    p.add_argument("--address", help="the Ray cluster's head (host:port); default: a local cluster")
    p.add_argument("--workers", type=int, help="CPUs of the local cluster (default: all)")
    p.add_argument("--stage", default="plan", help="the command the plan is of, in what it prints")
    p.add_argument("--no-progress", action="store_true")
    a = p.parse_args(argv)
    try:
        failed = run(a.plan, address=a.address, workers=a.workers, stage=a.stage, progress=not a.no_progress)
    except (PlanError, _ray.ClusterError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
