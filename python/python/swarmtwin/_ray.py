"""The one runner of work on Ray: a sweep's cells (``swarmtwin.sweep``) and the plan of runs of ``simulate --seeds``
and ``validate`` (``swarmtwin.plan``) both fly through :func:`run_tasks`.

It starts or joins the cluster, submits each task (one CPU, the library's own thread pool at one thread), hands
each result (or the error of a task that failed on every try) to the caller as it finishes, draws the progress bar,
and says in one line when the cluster loses a node: when, which node, and which tasks it was running, which Ray
flies again elsewhere. Ray's own logs stay out of the terminal.
"""

from __future__ import annotations

import socket
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence


class ClusterError(ValueError):
    """A Ray address that does not answer: the message says how to start one (the CLI exits 2)."""


def check_address(address: str) -> None:
    """Fail within seconds when a Ray address does not answer (``ray.init`` would wait much longer)."""
    if address == "auto":
        return
    hostport = address.removeprefix("ray://")
    host, _, port = hostport.rpartition(":")
    try:
        with socket.create_connection((host, int(port)), timeout=3):
            pass
    except (OSError, ValueError) as e:
        raise ClusterError(
            f"--address {address}: no Ray head answers there ({e}); start one with `ray start --head --port "
            f"{port or 6379}` on the head machine, or leave --address out to run on this machine"
        ) from None


def _quiet_raylet(messages: Path | None) -> None:
    """Send the messages Ray pushes to the driver (``(raylet) The node with node id ... has been marked dead ...``,
    a paragraph per event) to ``messages`` instead of the terminal; :func:`run_tasks` says what happened in one
    line. Ray prints them from a thread of its own through ``ray._private.worker.print_to_stdstream``."""
    import ray._private.worker as w

    shown = getattr(w, "_swarmtwin_print", None) or w.print_to_stdstream

    def route(data: dict[str, Any], *args: Any, **kw: Any) -> None:
        if data.get("pid") != "raylet":
            return shown(data, *args, **kw)
        if messages is not None:
            with open(messages, "a") as f:
                f.write(f"{time.strftime('%Y-%m-%d %H:%M:%S')} " + "\n".join(data.get("lines", [])) + "\n")

    w._swarmtwin_print = shown
    w.print_to_stdstream = route


def init(address: str | None, workers: int | None, messages: Path | None = None) -> float:
    """Join the cluster at ``address``, or start a local one with ``workers`` CPUs; returns the seconds it took.
    Ray's own messages to the driver go to the file ``messages`` (none: dropped)."""
    import os

    import ray

    _quiet_raylet(messages)
    if address:
        check_address(address)
    init = {"address": address} if address else {"num_cpus": workers or os.cpu_count() or 1}
    t0 = time.perf_counter()
    # One run per CPU: the library's own thread pool stays at one thread inside a task.
    ray.init(**init, runtime_env={"env_vars": {"RAYON_NUM_THREADS": "1"}}, include_dashboard=False,
             log_to_driver=False, ignore_reinit_error=True, logging_level="ERROR")
    return time.perf_counter() - t0


def shutdown(address: str | None) -> None:
    """Stop the local cluster :func:`init` started (a joined one keeps running)."""
    import ray

    if not address:
        ray.shutdown()


@dataclass
class Task:
    """One task: ``fn(*args)`` on a worker; ``label`` names it in the node-loss line, ``runs`` is how many runs it
    flies (the progress bar's unit)."""

    label: str
    args: tuple
    runs: int = 1
    #: The caller's own handle on the task (not sent to the worker).
    key: Any = None


def _register(where: Any, label: str) -> None:
    """Tell the driver's registry which node runs ``label`` (so a lost node's tasks can be named)."""
    import ray

    ray.get(where.started.remote(label, ray.get_runtime_context().get_node_id()))


class _Where:
    """A Ray actor on the driver's node: every node each task started on, in order."""

    def __init__(self) -> None:
        self.starts: dict[str, list[str]] = {}

    def started(self, label: str, node: str) -> None:
        self.starts.setdefault(label, []).append(node)

    def left(self) -> list[str]:
        """The nodes some task started on and then started again elsewhere from."""
        return sorted({n for ns in self.starts.values() for n in ns[:-1]})

    def retried_from(self, node: str, unfinished: list[str]) -> list[str]:
        """The tasks that were on ``node`` when it went: unfinished, or started again since."""
        return [k for k, ns in self.starts.items()
                if node in ns and (k in unfinished or ns.index(node) < len(ns) - 1)]


def _answers(name: str) -> bool:
    """Whether a node's raylet (``address:port``) still takes connections: Ray marks a node dead only after its
    health checks fail for a while, a killed raylet's port refuses at once."""
    host, _, port = name.rpartition(":")
    try:
        with socket.create_connection((host, int(port)), timeout=1.0):
            return True
    except (OSError, ValueError):
        return False


def _alive() -> dict[str, str]:
    """The cluster's live nodes: id -> ``address:port``."""
    import ray

    return {n["NodeID"]: f"{n['NodeManagerAddress']}:{n['NodeManagerPort']}" for n in ray.nodes() if n["Alive"]}


def run_tasks(fn: Callable[..., Any], tasks: Sequence[Task], *, on_result: Callable[[Task, Any], None],
              on_error: Callable[[Task, str], None], max_retries: int = 2, progress: bool = True,
              desc: str = "runs") -> None:
    """Fly every task of ``tasks`` as ``fn(*task.args)`` on the cluster :func:`init` joined, and hand each one's
    result to ``on_result`` (or its error, after ``max_retries`` tries, to ``on_error``) in the order they finish.
    A task is retried when its worker or its node dies, and when it raises."""
    import ray

    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    # On the driver's own node, so that it outlives any worker node.
    here = NodeAffinitySchedulingStrategy(node_id=ray.get_runtime_context().get_node_id(), soft=False)
    where = ray.remote(num_cpus=0)(_Where).options(scheduling_strategy=here).remote()

    def job(label: str, *args: Any) -> Any:
        _register(where, label)
        return fn(*args)

    # Named as ``fn`` (a worker's process title reads ``ray::<fn>``).
    remote = ray.remote(num_cpus=1, max_retries=max_retries, retry_exceptions=True)(job).options(name=fn.__name__)
    pending = {remote.remote(t.label, *t.args): t for t in tasks}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=sum(t.runs for t in tasks), unit="run", desc=desc, file=sys.stderr)
    nodes = _alive()
    said: set[str] = set()

    def look() -> None:
        """One line per node gone since the last look: gone from Ray's list, or one whose tasks were retried
        elsewhere and whose raylet no longer answers."""
        now = _alive()
        gone = {n for n in nodes if n not in now}
        gone |= {n for n in ray.get(where.left.remote()) if n in nodes and n not in said and not _answers(nodes[n])}
        for node in sorted(gone - said):
            said.add(node)
            lost = ray.get(where.retried_from.remote(node, [t.label for t in pending.values()]))
            line = (f"{desc}: lost Ray node {nodes[node]} at {time.strftime('%H:%M:%S')}; "
                    + (f"retrying what it was running elsewhere: {', '.join(lost)}" if lost
                       else "it was running nothing"))
            (bar.write if bar is not None else print)(line)
            sys.stdout.flush()
        nodes.update(now)

    last_look = time.monotonic()
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=1.0)
            for ref in ready:
                t = pending.pop(ref)
                try:
                    value = ray.get(ref)
                except Exception as e:  # failed on every try: the caller records it, the rest go on
                    msg = str(getattr(e, "cause", None) or e).strip().splitlines()
                    on_error(t, msg[-1] if msg else repr(e))
                else:
                    on_result(t, value)
                if bar is not None:
                    bar.update(t.runs)
            if time.monotonic() - last_look > 1.0:
                last_look = time.monotonic()
                look()
        look()
    finally:
        if bar is not None:
            bar.close()
