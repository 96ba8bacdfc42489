"""Sweeps on Ray: ``swarmtwin sweep SWEEP.toml -o OUT`` (or ``python -m swarmtwin.sweep``).

A sweep file names a scenario, seeds and a grid (or a random sample) over config paths; every (cell, seed) run
is flown by the library (``swarmtwin._native.simulate``, the function the CLI calls) inside a Ray task. Results
stream as tasks finish into ``OUT/results.jsonl`` (one line per run, appended and flushed: nothing finished is
lost), and from it into ``OUT/results.parquet`` and ``OUT/results.csv`` (rewritten atomically every few seconds
and at the end). A rerun skips every finished (cell, seed); a task that fails is retried by Ray and, if it still
fails, recorded with its error while the sweep goes on. At the end: ``OUT/summary.csv`` / ``summary.json`` (per
cell: each metric's mean and 95 % interval, each check's pass rate) and ``OUT/summary.png``.

Sweep file::

    scenario = "fission_fusion"     # built-in name or scenario file
    seeds = 100                     # seeds 0..99 for every cell, or a list
    runs_per_task = 10              # seeds flown by one Ray task (amortises Ray's per-task cost)
    [grid]                          # config paths -> values; the cells are their product
    "fission.subswarms" = [1, 2, 3]
    "disturbance.count" = [1, 2, 3, 4]
    [random]                        # instead of (or besides) a grid: `samples` draws over ranges / choices
    samples = 20
    seed = 0
    "disturbance.speed" = { low = 0.5, high = 0.9 }
    "fission.n_sub" = [3, 4, 5]

Besides config paths a grid may vary ``perception`` ("ground-truth" / "camera"), ``conditions``, ``channel``
("paper" / "realistic") and ``policy`` (a trained policy folder; "" for the heuristic).
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import itertools
import json
import math
import os
import random
import sys
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import _native, _ray

#: Keys a grid may vary besides config paths: run options of ``simulate``.
RUN_OPTIONS = ("perception", "conditions", "channel", "policy")
#: The metrics the summary reports per cell (those the scenario writes).
SUMMARY_METRICS = (
    "parent_risk",
    "min_parent_distance_m",
    "energy",
    "path_length_m",
    "fusion_time_s",
    "fission_time_s",
    "counterpoint_accuracy",
    "collisions",
    "n_subswarms",
    "final_polarization",
)


class SweepError(ValueError):
    """Bad sweep input: the message says what and how to fix it (the CLI exits 2)."""


@dataclass
class Sweep:
    scenario: str
    seeds: list[int]
    cells: list[dict[str, Any]]
    keys: list[str]
    site: str | None = None
    runs_per_task: int = 10
    expect: dict[str, Any] = field(default_factory=dict)
    max_retries: int = 2


def cell_id(scenario: str, site: str | None, cell: dict[str, Any]) -> str:
    """The key of a cell: a hash of everything that decides its runs but the seed: the resolved config (so an
    edited scenario file or changed default is a new cell), the run options, the site."""
    config = {k: v for k, v in cell.items() if k not in RUN_OPTIONS}
    try:
        resolved: Any = json.loads(_native.scenario_config(scenario, json.dumps(config) if config else None))
    except ValueError as e:  # an impossible value: the cell is flown to record its error
        resolved = {"invalid": str(e), "cell": config}
    text = json.dumps({"config": resolved, "options": {k: cell.get(k) for k in RUN_OPTIONS}, "site": site},
                      sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def load(path: str | os.PathLike) -> Sweep:
    """Read and check a sweep file (keys, values, seeds) before any run."""
    path = Path(path)
    try:
        spec = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SweepError(f"sweep file {path} does not exist") from None
    except tomllib.TOMLDecodeError as e:
        raise SweepError(f"sweep file {path}: {e}") from None
    known_top = {"scenario", "seeds", "grid", "random", "site", "runs_per_task", "expect", "max_retries"}
    for k in spec:
        if k not in known_top:
            raise SweepError(f"{path}: unknown key {k!r}; a sweep file has {', '.join(sorted(known_top))}")
    scenario = spec.get("scenario", "fission_fusion")
    if scenario.endswith(".toml") and not Path(scenario).is_absolute():
        scenario = str((path.parent / scenario).resolve())
    try:
        fields = set(_native.config_fields(scenario))
    except ValueError as e:
        raise SweepError(f"{path}: scenario {scenario!r}: {e}") from None
    seeds = spec.get("seeds", 10)
    if isinstance(seeds, int):
        if seeds < 1:
            raise SweepError(f"{path}: seeds = {seeds}: fly at least one seed per cell")
        seeds = list(range(seeds))
    elif not (isinstance(seeds, list) and seeds and all(isinstance(s, int) and s >= 0 for s in seeds)):
        raise SweepError(f"{path}: seeds must be a count >= 1 or a non-empty list of non-negative integers")
    grid = spec.get("grid", {})
    rnd = dict(spec.get("random", {}))
    if not grid and not rnd:
        raise SweepError(f"{path}: the grid is empty: add a [grid] table of config paths -> lists of values "
                         f"(or a [random] table)")

    def check_key(k: str) -> None:
        if k not in fields and k not in RUN_OPTIONS:
            close = [f for f in sorted(fields) if k.split(".")[-1] in f][:8]
            raise SweepError(
                f"{path}: {k!r} is not a config field of {scenario}"
                + (f" (did you mean {', '.join(close)}?)" if close else "")
                + f"; the fields are: {', '.join(sorted(fields))}; run options: {', '.join(RUN_OPTIONS)}"
            )

    for k, values in grid.items():
        check_key(k)
        if not isinstance(values, list) or not values:
            raise SweepError(f"{path}: grid key {k!r} needs a non-empty list of values, not {values!r}")
    cells = [dict(zip(grid.keys(), combo)) for combo in itertools.product(*grid.values())] or [{}]
    keys = list(grid.keys())
    if rnd:
        samples = rnd.pop("samples", None)
        rng = random.Random(rnd.pop("seed", 0))
        if not isinstance(samples, int) or samples < 1:
            raise SweepError(f"{path}: [random] needs samples = N (N >= 1)")
        for k, r in rnd.items():
            check_key(k)
            if not (isinstance(r, list) and r) and not (isinstance(r, dict) and {"low", "high"} <= r.keys()):
                raise SweepError(f"{path}: [random] {k!r}: give a list of choices or {{ low = .., high = .. }}")
        keys += list(rnd.keys())
        sampled = []
        for base in cells:
            for _ in range(samples):
                c = dict(base)
                for k, r in rnd.items():
                    if isinstance(r, list):
                        c[k] = rng.choice(r)
                    elif isinstance(r["low"], int) and isinstance(r["high"], int):
                        c[k] = rng.randint(r["low"], r["high"])
                    else:
                        c[k] = rng.uniform(float(r["low"]), float(r["high"]))
                sampled.append(c)
        cells = sampled
    site = spec.get("site")
    if site is not None:
        site = str((path.parent / site).resolve()) if not Path(site).is_absolute() else site
        if not Path(site).is_dir():
            raise SweepError(f"{path}: site folder {site} does not exist")
    rpt = spec.get("runs_per_task", 10)
    if not isinstance(rpt, int) or rpt < 1:
        raise SweepError(f"{path}: runs_per_task must be an integer >= 1")
    expect = spec.get("expect", {})
    try:
        _native.evaluate_checks(scenario, "[]", json.dumps(expect))
    except ValueError as e:
        raise SweepError(f"{path}: [expect]: {e}") from None
    return Sweep(scenario, seeds, cells, keys, site, rpt, expect, int(spec.get("max_retries", 2)))


def run_one(scenario: str, site: str | None, cell: dict[str, Any], seed: int) -> dict[str, Any]:
    """One run of a cell: the library's simulate, metrics only. A pure function of its arguments."""
    config = {k: v for k, v in cell.items() if k not in RUN_OPTIONS}
    opts = {k: cell.get(k) for k in RUN_OPTIONS}
    metrics, _ = _native.simulate(
        scenario, seed, json.dumps(config) if config else None, site,
        perception=opts["perception"], conditions=opts["conditions"], channel=opts["channel"],
        policy=opts["policy"] or None, trajectories=False,
    )
    return json.loads(metrics)


def run_task(scenario: str, site: str | None, cell: dict[str, Any], seeds: list[int]) -> list[dict[str, Any]]:
    """A Ray task's work: the cell's runs for these seeds (metrics with timing)."""
    out = []
    for s in seeds:
        t = time.perf_counter()
        m = run_one(scenario, site, cell, s)
        out.append({"seed": s, "metrics": m, "seconds": time.perf_counter() - t})
    return out


def _scalar_metrics(m: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in m.items() if isinstance(v, (int, float, bool)) or v is None}


def _row(sweep: Sweep, cid: str, cell: dict[str, Any], seed: int, status: str, *, metrics=None, error=None,
         seconds=None) -> dict[str, Any]:
    row: dict[str, Any] = {"cell": cid, "seed": seed, "status": status, "error": error, "seconds": seconds}
    row.update({k: cell.get(k) for k in sweep.keys})
    if metrics is not None:
        row.update({f"m.{k}": v for k, v in sorted(_scalar_metrics(metrics).items())})
    return row


def read_rows(out: Path) -> list[dict[str, Any]]:
    """The rows of ``results.jsonl`` (a torn last line from a killed driver is ignored)."""
    p = out / "results.jsonl"
    rows = []
    if p.exists():
        for line in p.read_text().splitlines():
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:
                continue
    return rows


def _atomic(path: Path, write) -> None:
    tmp = path.with_name(f".tmp-{path.name}")
    write(tmp)
    os.replace(tmp, path)


def write_tables(out: Path, rows: list[dict[str, Any]]) -> None:
    """``results.parquet`` and ``results.csv`` from the rows (latest row per (cell, seed)), sorted."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    latest: dict[tuple[str, int], dict[str, Any]] = {}
    for r in rows:
        latest[(r["cell"], r["seed"])] = r
    table_rows = [latest[k] for k in sorted(latest)]
    cols: list[str] = []
    for r in table_rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    data = {c: [r.get(c) for r in table_rows] for c in cols}
    _atomic(out / "results.parquet", lambda p: pq.write_table(pa.table(data) if cols else pa.table({}), p))

    def csv_write(p: Path) -> None:
        with open(p, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=cols)
            w.writeheader()
            w.writerows(table_rows)

    _atomic(out / "results.csv", csv_write)


def run(sweep_file: str | os.PathLike, output: str | os.PathLike, *, address: str | None = None,
        workers: int | None = None, progress: bool = True) -> dict[str, Any]:
    """Run (or resume) a sweep; returns the summary. See the module doc."""
    sweep = load(sweep_file)
    out = Path(output)
    out.mkdir(parents=True, exist_ok=True)
    if address:  # before anything is written (init checks again only when there is work)
        _ray.check_address(address)
    (out / "sweep.toml").write_text(Path(sweep_file).read_text())
    rows = read_rows(out)
    done = {(r["cell"], r["seed"]) for r in rows if r["status"] == "ok"}
    cells = {cell_id(sweep.scenario, sweep.site, c): c for c in sweep.cells}
    todo: list[tuple[str, list[int]]] = []
    for cid, c in cells.items():
        seeds = [s for s in sweep.seeds if (cid, s) not in done]
        for i in range(0, len(seeds), sweep.runs_per_task):
            todo.append((cid, seeds[i:i + sweep.runs_per_task]))
    total = len(cells) * len(sweep.seeds)
    n_todo = sum(len(s) for _, s in todo)
    print(f"sweep: {len(cells)} cells x {len(sweep.seeds)} seeds = {total} runs; {total - n_todo} finished "
          f"before, {n_todo} to fly in {len(todo)} tasks", flush=True)
    seconds = {"ray_init": 0.0, "runs": 0.0}
    if todo:
        seconds["ray_init"] = _ray.init(address, workers, messages=out / "ray_messages.log")
        t0 = time.perf_counter()
        journal = open(out / "results.jsonl", "a")
        if journal.tell() > 0 and not (out / "results.jsonl").read_bytes().endswith(b"\n"):
            journal.write("\n")  # after the torn last line of a killed driver
        last_write = time.monotonic()

        def record(new: list[dict[str, Any]]) -> None:
            nonlocal last_write
            rows.extend(new)
            for r in new:
                journal.write(json.dumps(r) + "\n")
            journal.flush()
            os.fsync(journal.fileno())
            if time.monotonic() - last_write > 5:
                write_tables(out, rows)
                last_write = time.monotonic()

        def done(t: _ray.Task, result: list[dict[str, Any]]) -> None:
            cid = t.key
            record([_row(sweep, cid, cells[cid], r["seed"], "ok", metrics=r["metrics"], seconds=r["seconds"])
                    for r in result])

        def failed(t: _ray.Task, error: str) -> None:
            cid, seeds = t.key, t.args[3]
            record([_row(sweep, cid, cells[cid], s, "error", error=error) for s in seeds])

        def label(cid: str, seeds: list[int]) -> str:
            params = ", ".join(f"{k}={v}" for k, v in cells[cid].items()) or cid
            return f"({params}) seeds {seeds[0]}-{seeds[-1]}" if len(seeds) > 1 else f"({params}) seed {seeds[0]}"

        tasks = [_ray.Task(label(cid, seeds), (sweep.scenario, sweep.site, cells[cid], seeds), runs=len(seeds),
                           key=cid) for cid, seeds in todo]
        try:
            _ray.run_tasks(run_task, tasks, on_result=done, on_error=failed, max_retries=sweep.max_retries,
                           progress=progress, desc="sweep")
            seconds["runs"] = time.perf_counter() - t0
        finally:
            journal.close()
            _ray.shutdown(address)
    write_tables(out, rows)
    summary = summarize(sweep, rows)
    summary["seconds"] = seconds
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    _write_summary_csv(out / "summary.csv", summary)
    try:
        plot(summary, sweep.keys, out / "summary.png")
    except ImportError:
        print("sweep: matplotlib is not installed; no summary.png", file=sys.stderr)
    failed = sum(c["failed"] for c in summary["cells"])
    print(f"sweep: {total} runs, {failed} failed; results {out / 'results.parquet'}, summary {out / 'summary.csv'}",
          flush=True)
    return summary


def summarize(sweep: Sweep, rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Per cell: each summary metric's spread over the seeds and each check's pass rate."""
    latest: dict[tuple[str, int], dict[str, Any]] = {}
    for r in rows:
        latest[(r["cell"], r["seed"])] = r
    cells = []
    for c in sweep.cells:
        cid = cell_id(sweep.scenario, sweep.site, c)
        mine = [latest[(cid, s)] for s in sweep.seeds if (cid, s) in latest]
        ok = [r for r in mine if r["status"] == "ok"]
        metrics = {}
        for m in SUMMARY_METRICS:
            values = [r.get(f"m.{m}") for r in ok]
            values = [float(v) for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
            s = json.loads(_native.spread(values))
            metrics[m] = {"mean": s["mean"], "ci95": s["ci95"], "n": s["n"]}
        runs = [[r["seed"], {k[2:]: v for k, v in r.items() if k.startswith("m.")}] for r in ok]
        v = json.loads(_native.evaluate_checks(sweep.scenario, json.dumps(runs), json.dumps(sweep.expect)))
        checks = {r["check"]: r["pass_rate"] for r in v["results"]}
        failing = {o["seed"] for r in v["results"] for o in r["outcomes"] if not o["passed"]}
        all_pass = sum(1 for seed, _ in runs if seed not in failing) / len(runs) if runs else 0.0
        cells.append({"cell": cid, "params": c, "runs": len(ok), "failed": len(mine) - len(ok),
                      "errors": sorted({r["error"] for r in mine if r["status"] != "ok"}),
                      "metrics": metrics, "check_pass_rate": checks, "pass_rate": all_pass})
    return {"scenario": sweep.scenario, "seeds": len(sweep.seeds), "keys": sweep.keys, "cells": cells}


def _write_summary_csv(path: Path, summary: dict[str, Any]) -> None:
    keys = summary["keys"]
    head = keys + ["runs", "failed", "pass_rate"]
    for m in SUMMARY_METRICS:
        head += [m, f"{m}_lo", f"{m}_hi"]
    checks = sorted({k for c in summary["cells"] for k in c["check_pass_rate"]})
    head += [f"pass[{c}]" for c in checks]

    def write(p: Path) -> None:
        with open(p, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(head)
            for c in summary["cells"]:
                row = [c["params"].get(k) for k in keys] + [c["runs"], c["failed"], c["pass_rate"]]
                for m in SUMMARY_METRICS:
                    s = c["metrics"][m]
                    row += [s["mean"], s["ci95"][0], s["ci95"][1]]
                row += [c["check_pass_rate"].get(k) for k in checks]
                w.writerow(row)

    _atomic(path, write)


def plot(summary: dict[str, Any], keys: list[str], path: Path,
         metrics: tuple[str, ...] = ("parent_risk", "min_parent_distance_m", "energy", "fusion_time_s",
                                     "pass_rate")) -> None:
    """Lines with 95 % intervals: x = the grid key with the most values, one line per value of the second key,
    one column of panels per value of the third (other keys averaged)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cells = summary["cells"]
    if not keys or not cells:
        return
    by_len = sorted(keys, key=lambda k: -len({json.dumps(c["params"].get(k)) for c in cells}))
    x_key = by_len[0]
    hue = by_len[1] if len(by_len) > 1 else None
    facet = by_len[2] if len(by_len) > 2 else None
    facets = sorted({c["params"].get(facet) for c in cells}) if facet else [None]
    hues = sorted({c["params"].get(hue) for c in cells}) if hue else [None]
    fig, axes = plt.subplots(len(metrics), len(facets), figsize=(3.2 * len(facets), 2.4 * len(metrics)),
                             squeeze=False, sharex=True)
    for j, fv in enumerate(facets):
        for i, m in enumerate(metrics):
            ax = axes[i][j]
            for hv in hues:
                sel = [c for c in cells if (facet is None or c["params"].get(facet) == fv)
                       and (hue is None or c["params"].get(hue) == hv)]
                xs = sorted({c["params"].get(x_key) for c in sel})
                ys, lo, hi = [], [], []
                for x in xs:
                    cs = [c for c in sel if c["params"].get(x_key) == x]
                    if m == "pass_rate":
                        v = sum(c["pass_rate"] for c in cs) / len(cs)
                        ys.append(v), lo.append(v), hi.append(v)
                    else:
                        ys.append(_nanmean([c["metrics"][m]["mean"] for c in cs]))
                        lo.append(_nanmean([c["metrics"][m]["ci95"][0] for c in cs]))
                        hi.append(_nanmean([c["metrics"][m]["ci95"][1] for c in cs]))
                line = ax.plot(xs, ys, marker="o", ms=3, label=f"{hue} = {hv}" if hue else None)[0]
                ax.fill_between(xs, lo, hi, alpha=0.2, color=line.get_color())
            if j == 0:
                ax.set_ylabel(m.replace("_", " "), fontsize=8)
            if i == 0 and facet:
                ax.set_title(f"{facet} = {fv}", fontsize=9)
            if i == len(metrics) - 1:
                ax.set_xlabel(x_key, fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
    if hue:
        axes[0][0].legend(fontsize=7)
    fig.suptitle(f"{summary['scenario']}: mean and 95 % interval over {summary['seeds']} seeds per cell", fontsize=10)
    fig.tight_layout()
    _atomic(path, lambda p: fig.savefig(p, dpi=110, format="png"))
    plt.close(fig)


def _nanmean(xs: list[float | None]) -> float:
    v = [x for x in xs if x is not None and not math.isnan(x)]
    return sum(v) / len(v) if v else float("nan")


def bench(runs: int, workers: list[int], scenario: str = "fission_fusion") -> list[dict[str, Any]]:
    """``swarmtwin bench sweep``: ``runs`` ground-truth runs of ``scenario`` (seeds 0..runs-1) flown by the library
    in a loop in this process, then as a sweep on Ray's local cluster with each worker count; runs/s and Ray's
    overhead per run against the loop (cluster start-up apart). Run it with ``RAYON_NUM_THREADS=1`` so the loop
    uses one core, as each Ray worker does."""
    import tempfile

    t0 = time.perf_counter()
    for s in range(runs):
        run_one(scenario, None, {}, s)
    loop = runs / (time.perf_counter() - t0)
    rows: list[dict[str, Any]] = [{"stage": "sweep", "runner": "loop", "scenario": scenario, "runs": runs,
                                   "runs_per_second": loop}]
    by_workers: dict[int, float] = {}
    for w in workers:
        with tempfile.TemporaryDirectory() as d:
            f = Path(d) / "bench.toml"
            f.write_text(f'scenario = "{scenario}"\nseeds = {runs}\nruns_per_task = 20\n'
                         f'[grid]\n"fission.enabled" = [true]\n')
            summary = run(f, Path(d) / "out", workers=w, progress=False)
        rate = runs / summary["seconds"]["runs"]
        by_workers[w] = rate
        rows.append({"stage": "sweep", "runner": "ray", "workers": w, "scenario": scenario, "runs": runs,
                     "runs_per_second": rate, "ray_init_seconds": summary["seconds"]["ray_init"],
                     "overhead_per_run_vs_loop": loop / rate * w - 1.0,
                     "speedup_vs_1_worker": rate / by_workers[1] if 1 in by_workers else None})
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="swarmtwin sweep", description=__doc__.split("\n\n")[0])
    p.add_argument("sweep", help="the sweep file (TOML)")
    p.add_argument("-o", "--output", required=True, help="output folder (a rerun resumes it)")
    p.add_argument("--address", help="join an existing Ray cluster (host:port of its head); default: a local "
                                     "cluster inside ray.init()")
    p.add_argument("--workers", type=int, help="CPUs of the local cluster (default: all)")
    p.add_argument("--no-progress", action="store_true")
    a = p.parse_args(argv)
    if a.workers is not None and a.workers < 1:
        print("error: --workers must be >= 1", file=sys.stderr)
        return 2
    try:
        run(a.sweep, a.output, address=a.address, workers=a.workers, progress=not a.no_progress)
    except (SweepError, _ray.ClusterError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
