"""Progress and log events.

In `json` mode every event is one JSON object per line on stdout (the Rust CLI draws the progress bars from them);
in `text` mode they are plain lines on stderr for people running the package directly.
"""

import json
import sys
import time


class Progress:
    def __init__(self, mode: str = "text", verbose: bool = False):
        self.mode = mode
        self.verbose = verbose
        self._t0 = time.monotonic()

    def _emit(self, event: dict) -> None:
        if self.mode == "json":
            sys.stdout.write(json.dumps(event, sort_keys=True) + "\n")
            sys.stdout.flush()
        else:
            kind = event["event"]
            if kind == "progress":
                print(f"[{event['step']}] {event['done']}/{event['total']} {event.get('detail', '')}",
                      file=sys.stderr)
            elif kind == "step":
                print(f"[{event['step']}] {event['state']} {event.get('detail', '')}", file=sys.stderr)
            elif kind == "log":
                print(f"{event['level']}: {event['message']}", file=sys.stderr)
            elif kind == "error":
                print(f"error: {event['message']}" + (f"\n  hint: {event['hint']}" if event.get("hint") else ""),
                      file=sys.stderr)
            elif kind == "done":
                print(f"report written to {event['report']}", file=sys.stderr)

    def step(self, step: str, state: str, detail: str = "", total: int | None = None) -> None:
        ev = {"event": "step", "step": step, "state": state, "detail": detail}
        if total is not None:
            ev["total"] = total
        self._emit(ev)

    def progress(self, step: str, done: int, total: int, detail: str = "") -> None:
        self._emit({"event": "progress", "step": step, "done": done, "total": total, "detail": detail})

    def log(self, level: str, message: str) -> None:
        if level == "debug" and not self.verbose:
            return
        self._emit({"event": "log", "level": level, "message": message})

    def warn(self, message: str) -> None:
        self.log("warn", message)

    def info(self, message: str) -> None:
        self.log("info", message)

    def error(self, err) -> None:
        self._emit({"event": "error", **err.to_dict()})

    def done(self, report: str) -> None:
        self._emit({"event": "done", "report": report})
