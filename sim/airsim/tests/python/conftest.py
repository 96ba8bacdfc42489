"""Start `swarmtwin serve` for the stock AirSim Python clients (airsim 1.8.1 or cosysairsim 3.5.0, whichever this
interpreter has). SWARMTWIN_BIN names the binary (default: target/release/swarmtwin of this checkout)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

try:
    import airsim  # noqa: F401  (airsim 1.8.1)
    CLIENT = "airsim"
except ImportError:
    import cosysairsim as airsim  # noqa: F401
    CLIENT = "cosysairsim"

ROOT = Path(__file__).resolve().parents[4]
BIN = Path(os.environ.get("SWARMTWIN_BIN", ROOT / "target/release/swarmtwin"))

SWARM = {
    "SettingsVersion": 1.2,
    "SimMode": "Multirotor",
    "ClockSpeed": 4.0,
    "Vehicles": {
        "Drone1": {"VehicleType": "SimpleFlight", "X": 4, "Y": 0, "Z": 0},
        "Drone2": {"VehicleType": "SimpleFlight", "X": 8, "Y": 0, "Z": 0, "Yaw": 90},
        "Drone3": {"VehicleType": "SimpleFlight", "X": 0, "Y": 6, "Z": 0,
                   "Cameras": {"front_center": {"CaptureSettings": [{"ImageType": 0, "Width": 128, "Height": 72}]}}},
    },
    "Disturbances": {"Intruder1": {"X": 60, "Y": 60, "Z": -20, "Speed": 0.5}},
}


class Server:
    def __init__(self, tmp: Path, settings: dict, *extra: str):
        path = tmp / "settings.json"
        path.write_text(json.dumps(settings))
        self.proc = subprocess.Popen([str(BIN), "serve", "--settings", str(path), "--port", "0", *extra],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        line = self.proc.stdout.readline()
        if "listening on" not in line:
            self.proc.kill()
            raise RuntimeError(f"server did not start: {line!r} {self.proc.stderr.read()}")
        self.port = int(line.split("listening on ")[1].split()[0].rsplit(":", 1)[1])

    def client(self):
        c = airsim.MultirotorClient(ip="127.0.0.1", port=self.port)
        c.confirmConnection()
        return c

    def stop(self):
        self.proc.kill()
        self.proc.wait()


@pytest.fixture(params=["autopilot", "quadrotor"])
def vehicle(request):
    """Every client test runs on both vehicle models: the kinematic autopilot and the rigid-body quadrotor."""
    return request.param


@pytest.fixture
def swarm_server(tmp_path, vehicle):
    s = Server(tmp_path, SWARM, "--vehicle", vehicle)
    s.vehicle = vehicle
    yield s
    s.stop()


@pytest.fixture
def server_factory(tmp_path, vehicle):
    servers = []

    def make(settings, *extra):
        s = Server(tmp_path, settings, "--vehicle", vehicle, *extra)
        s.vehicle = vehicle
        servers.append(s)
        return s

    yield make
    for s in servers:
        s.stop()


print(f"AirSim client under test: {CLIENT} (python {sys.version.split()[0]})", file=sys.stderr)
