import os
import pathlib
import subprocess
import sys

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def swarmtwin_bin() -> pathlib.Path:
    """The CLI this checkout builds (`make build`), to compare the package with."""
    p = pathlib.Path(os.environ.get("SWARMTWIN_BIN", REPO / "target/release/swarmtwin"))
    if not p.is_file():
        pytest.fail(f"{p} is missing: run `make build` (or set SWARMTWIN_BIN)")
    return p


def run_python(code: str, env: dict | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    """Run `code` in a fresh interpreter (a new registry, a new Rust thread pool)."""
    e = dict(os.environ)
    e.update(env or {})
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=e, timeout=timeout)
