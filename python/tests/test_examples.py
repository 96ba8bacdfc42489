"""The README's examples run as written."""

import pathlib
import subprocess
import sys

import pytest

from conftest import REPO

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"


def run(name, *args):
    r = subprocess.run([sys.executable, EXAMPLES / name, *args], capture_output=True, text=True, cwd=REPO,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_random_policy():
    assert "episodes, mean return" in run("random_policy.py", "120")


def test_subswarm_policy():
    assert "drove sub-swarm 1" in run("subswarm_policy.py")


def test_uav_camera_on_the_demo_site():
    site = REPO / "out/demo/site/site.toml"
    if not site.is_file():
        pytest.skip("no demo site here (make demo builds it); tests/mesh_cli.rs renders through the package instead")
    assert "of pixels hit" in run("uav_camera.py")
