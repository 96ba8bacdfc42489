"""Every command of every tutorial (docs/src/tutorials/*.md), run as a reader runs it, in the order of the book.

Each page ends with a `tutorial-test` comment (HTML, so the book does not show it) that says how:

    fixture survey ~/survey/images      what the test makes first: a synthetic drone survey (`survey`), a fixed-weight
                                        ONNX detector for WxH frames (`onnx:WxH`); ~ is the test's HOME
    small FROM => TO                    a smaller budget for a command holding FROM (fewer steps, smaller cameras);
                                        FROM$ matches only at the command's end
    exit PREFIX => 0,1                  exit statuses allowed for a command that starts with PREFIX (default 0)
    skip PREFIX | why                   a command not run here, and why
    background PREFIX => TEXT           run in the background until the page ends, once it has printed TEXT
    python PATH                         the interpreter of the page's Python blocks (default: the package's venv)
    teardown COMMAND                    run after the page, whatever happened
    expect PATH [has KEY]               a file the page must have written (a JSON file with that top-level key)
    needs PATH | why                    the page runs only where PATH exists (relative to the checkout); else it is
                                        reported skipped, with why
    cwd repo                            the page's commands run in the checkout (as its relative paths say)

The commands run with bash in one folder for the whole book (`.venv` linked into it) and HOME set to it, so `~/...`
is the same on every page and the later pages stand on what the earlier ones built, as they do for a reader.
A ```toml block whose first line is `# NAME` is written to NAME. Run: `make test-tutorials`.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PAGES = REPO / "docs/src/tutorials"
BIN = Path(os.environ.get("SWARMTWIN_BIN", REPO / "target/release/swarmtwin"))


@dataclass
class Plan:
    blocks: list[tuple[str, str]]  # (language, text)
    fixtures: list[tuple[str, str]] = field(default_factory=list)
    small: list[tuple[str, str]] = field(default_factory=list)
    exits: list[tuple[str, set[int]]] = field(default_factory=list)
    skips: list[tuple[str, str]] = field(default_factory=list)
    background: list[tuple[str, str]] = field(default_factory=list)
    python: str | None = None
    teardown: list[str] = field(default_factory=list)
    expect: list[tuple[str, str | None]] = field(default_factory=list)
    needs: list[tuple[str, str]] = field(default_factory=list)
    in_repo: bool = False


def parse(page: Path) -> Plan:
    text = page.read_text()
    blocks = [(m.group(1), m.group(2)) for m in re.finditer(r"^```(\w+)\n(.*?)^```", text, re.S | re.M)]
    m = re.search(r"<!-- tutorial-test[^\n]*\n(.*?)-->", text, re.S)
    assert m, f"{page.name} has no tutorial-test comment: say how its commands are run (see {Path(__file__).name})"
    plan = Plan(blocks)
    for line in m.group(1).splitlines():
        line = line.strip()
        if not line:
            continue
        key, _, rest = line.partition(" ")
        if key == "fixture":
            kind, _, path = rest.partition(" ")
            plan.fixtures.append((kind, path))
        elif key == "small":
            a, _, b = rest.partition(" => ")
            plan.small.append((a, b))
        elif key == "exit":
            a, _, b = rest.partition(" => ")
            plan.exits.append((a, {int(x) for x in b.split(",")}))
        elif key == "skip":
            a, _, why = rest.partition(" | ")
            assert why, f"{page.name}: say why `{a}` is not run"
            plan.skips.append((a, why))
        elif key == "background":
            a, _, b = rest.partition(" => ")
            plan.background.append((a, b))
        elif key == "python":
            plan.python = rest
        elif key == "teardown":
            plan.teardown.append(rest)
        elif key == "needs":
            a, _, why = rest.partition(" | ")
            assert why, f"{page.name}: say why the page needs {a}"
            plan.needs.append((a, why))
        elif key == "cwd":
            assert rest == "repo", f"{page.name}: cwd takes `repo`"
            plan.in_repo = True
        elif key == "expect":
            path, _, k = rest.partition(" has ")
            plan.expect.append((path, k or None))
        else:
            raise AssertionError(f"{page.name}: unknown tutorial-test line {line!r}")
    return plan


def commands(script: str) -> list[str]:
    """The commands of a sh block: its lines, comments dropped, `\\` continuations joined."""
    out, cur = [], ""
    for line in script.splitlines():
        cur += line
        if cur.endswith("\\"):
            cur = cur[:-1] + " "
            continue
        cmd = re.sub(r"\s+#.*$", "", cur).strip()
        if cmd and not cmd.startswith("#"):
            out.append(cmd)
        cur = ""
    return out


@pytest.fixture(scope="module")
def home(tmp_path_factory):
    """The reader's folder: HOME and the working directory of every page, with the checkout's .venv beside it."""
    h = tmp_path_factory.mktemp("reader")
    (h / ".venv").symlink_to(REPO / ".venv")
    return h


def env_for(home: Path) -> dict[str, str]:
    e = dict(os.environ)
    # The toolchains stay where the real HOME has them.
    real = Path.home()
    e.setdefault("RUSTUP_HOME", str(real / ".rustup"))
    e.setdefault("CARGO_HOME", str(real / ".cargo"))
    e["HOME"] = str(home)
    e["PATH"] = f"{BIN.parent}:{e['PATH']}"
    e.setdefault("SWARMTWIN_PYTHON", str(REPO / ".venv/bin/python"))
    return e


def make_fixture(kind: str, path: Path) -> None:
    if kind == "survey":
        from drone_sfm.synthetic import SurveySpec, make_survey

        assert path.name == "images", "a survey fixture names its images folder"
        make_survey(path.parent, SurveySpec(rows=3, cols=3))
    elif kind.startswith("onnx"):
        import swarmtwin

        w, h = (int(x) for x in kind.split(":")[1].split("x"))
        swarmtwin.colour_detector_onnx(path, w, h)
    else:
        raise AssertionError(f"unknown fixture {kind}")


def shrink(cmd: str, small: list[tuple[str, str]]) -> str:
    """`cmd` with every `small` substitution made (`FROM$`: only at its end)."""
    for a, b in small:
        if a.endswith("$"):
            if cmd.endswith(a[:-1]):
                cmd = cmd[: len(cmd) - len(a) + 1] + b
        else:
            cmd = cmd.replace(a, b)
    return cmd


def expand(home: Path, cwd: Path, p: str) -> Path:
    """A page's path: `~` is the reader's HOME, a relative one is in the page's working folder."""
    return Path(str(home) + p[1:]) if p.startswith("~") else cwd / p


def run_page(name: str, home: Path) -> list[str]:
    """Run every command of a page; returns what it skipped, with why."""
    plan = parse(PAGES / name)
    for path, why in plan.needs:
        if not (REPO / path).exists():
            pytest.skip(f"{name} needs {path}: {why}")
    env = env_for(home)
    cwd = REPO if plan.in_repo else home
    for kind, path in plan.fixtures:
        make_fixture(kind, expand(home, cwd, path))
    skipped, running = [], []
    try:
        for lang, text in plan.blocks:
            if lang == "toml":
                first = text.splitlines()[0]
                assert first.startswith("# "), f"{name}: a toml block names its file on its first line"
                (cwd / first[2:].strip()).write_text(shrink(text, plan.small))
                continue
            if lang == "python":
                text = shrink(text, plan.small)
                python = str(REPO / plan.python) if plan.python else sys.executable
                p = subprocess.run([python, "-c", text], cwd=cwd, env=env, capture_output=True, text=True,
                                   timeout=900)
                assert p.returncode == 0, f"{name}: a Python block failed\n{text}\n{p.stdout}\n{p.stderr}"
                continue
            assert lang == "sh", f"{name}: a ```{lang} block; the test runs sh, python and toml"
            for cmd in commands(text):
                why = next((w for a, w in plan.skips if cmd.startswith(a)), None)
                if why:
                    skipped.append(f"{cmd}: {why}")
                    continue
                run = shrink(cmd, plan.small)
                bg = next((t for a, t in plan.background if cmd.startswith(a)), None)
                if bg is not None:
                    running.append(background(run, bg, cwd, env))
                    continue
                ok = next((codes for a, codes in plan.exits if cmd.startswith(a)), {0})
                t = time.monotonic()
                p = subprocess.run(["bash", "-c", run], cwd=cwd, env=env, capture_output=True, text=True,
                                   timeout=900)
                print(f"{name}: {run}  ({time.monotonic() - t:.0f} s, exit {p.returncode})")
                assert p.returncode in ok, f"{name}: `{run}` exited {p.returncode}\n{p.stdout[-3000:]}\n" \
                                           f"{p.stderr[-3000:]}"
        for path, key in plan.expect:
            f = expand(home, cwd, path)
            assert f.exists(), f"{name}: the page's commands did not write {path}"
            if key:
                assert key in json.loads(f.read_text()), f"{name}: {path} has no {key!r}"
    finally:
        for p in running:
            p.kill()
            p.wait()
        for cmd in plan.teardown:
            subprocess.run(["bash", "-c", cmd], cwd=cwd, env=env, capture_output=True, timeout=120)
    return skipped


def background(cmd: str, ready: str, cwd: Path, env: dict[str, str]) -> subprocess.Popen:
    """Start `cmd` and wait until its output shows `ready`."""
    p = subprocess.Popen(["bash", "-c", f"exec {cmd}"], cwd=cwd, env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True)
    seen = ""
    deadline = time.monotonic() + 120
    while ready not in seen:
        line = p.stdout.readline()
        assert line or p.poll() is None, f"`{cmd}` ended before it printed {ready!r}:\n{seen}"
        assert time.monotonic() < deadline, f"`{cmd}` did not print {ready!r} in 120 s:\n{seen}"
        seen += line
    return p


def book_order() -> list[str]:
    """The tutorials in the order SUMMARY.md lists them (later pages build on earlier ones)."""
    summary = (REPO / "docs/src/SUMMARY.md").read_text()
    names = re.findall(r"\(tutorials/([\w-]+\.md)\)", summary)
    assert sorted(names) == sorted(p.name for p in PAGES.glob("*.md")), "every tutorial is in SUMMARY.md"
    return names


@pytest.mark.parametrize("name", book_order())
def test_tutorial(name, home):
    skipped = run_page(name, home)
    for s in skipped:
        print(f"{name}: not run: {s}")


def test_every_command_is_run_or_says_why():
    """A page's commands all run, but those its comment skips with a reason; no skip names a missing command."""
    for name in book_order():
        plan = parse(PAGES / name)
        cmds = [c for lang, t in plan.blocks if lang == "sh" for c in commands(t)]
        for a, _ in plan.skips:
            assert any(c.startswith(a) for c in cmds), f"{name}: `skip {a}` names no command of the page"
        for a, _ in plan.small:
            texts = [t for _, t in plan.blocks]
            assert any(a.removesuffix("$") in t for t in texts), f"{name}: `small {a}` is in no block of the page"
