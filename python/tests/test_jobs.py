"""`simulate` and `validate` from Python against the CLI, their bad input, and Ctrl-C."""

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import swarmtwin


def test_simulate_equals_the_cli(tmp_path, swarmtwin_bin):
    out = tmp_path / "cli"
    subprocess.run([swarmtwin_bin, "simulate", "fission_fusion", "--seed", "3", "-o", out, "--no-plots"],
                   check=True, capture_output=True)
    cli = json.loads((out / "metrics.json").read_text())
    py = swarmtwin.simulate("fission_fusion", seed=3)
    traj = py.pop("trajectories")
    assert py == cli
    rows = (out / "trajectories.csv").read_text().splitlines()[1:]
    assert len(rows) == len(traj["t"])
    last = rows[-1].split(",")
    assert last[1] == traj["kind"][-1]
    np.testing.assert_allclose([float(x) for x in last[4:7]], traj["position"][-1], atol=1e-6)


def test_simulate_writes_a_run_folder_and_takes_overrides(tmp_path):
    m = swarmtwin.simulate("fission_fusion", seed=0, config={"world.n_uavs": 12}, output=tmp_path / "run")
    assert (tmp_path / "run" / "metrics.json").is_file()
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["fission_time_s"] == m["fission_time_s"]
    assert set(np.unique(m["trajectories"]["id"][m["trajectories"]["kind"] == "uav"])) == set(range(12))


def test_simulate_bad_input():
    with pytest.raises(ValueError, match="fission_fusion, sea_reconnaissance"):
        swarmtwin.simulate("nope")
    with pytest.raises(ValueError, match="n_uav"):
        swarmtwin.simulate(config={"world.n_uav": 3})
    with pytest.raises(ValueError, match="perception"):
        swarmtwin.simulate(perception="sonar")
    with pytest.raises(ValueError, match="site"):
        swarmtwin.simulate(perception="camera")
    with pytest.raises(ValueError, match="seed"):
        swarmtwin.simulate(seed=-1)
    with pytest.raises(ValueError, match="config must be a dict"):
        swarmtwin.simulate(config=[1, 2])


def test_validate_bad_input_is_the_cli_message(tmp_path):
    with pytest.raises(ValueError, match="unknown condition"):
        swarmtwin.validate(tmp_path, tmp_path / "out", conditions=["snow"])
    with pytest.raises(ValueError, match="unexpected argument"):
        swarmtwin.validate(tmp_path, tmp_path / "out", no_such_flag=3)


def test_ctrl_c_returns_promptly():
    code = (
        "import signal, swarmtwin, sys, time\n"
        # A parent started in the background may hand down SIGINT ignored; Ctrl-C's default is what is tested.
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "print('ready', flush=True)\n"
        "t = time.time()\n"
        "try:\n"
        "    swarmtwin.simulate(config={'time.duration': 1e6})\n"
        "except KeyboardInterrupt:\n"
        "    print('interrupted after', time.time() - t, flush=True); sys.exit(3)\n"
    )
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "ready"
    time.sleep(2.0)
    sent = time.time()
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=30)
    assert p.returncode == 3, err
    assert time.time() - sent < 5, "control came back within seconds"
    assert "interrupted" in out


def test_a_trained_policy_acts_from_python_as_the_cli_flies_it(tmp_path, swarmtwin_bin):
    d = tmp_path / "pol"
    subprocess.run([swarmtwin_bin, "train-policy", "fission_fusion", "-o", d, "--steps", "4096", "--envs", "2"],
                   check=True, capture_output=True)
    pol = swarmtwin.Policy(d)
    assert pol.scenario == "fission_fusion"
    obs = np.zeros(swarmtwin.OBS_DIM, np.float32)
    a = pol.act(obs)
    assert a.shape == (3,) and a.dtype == np.float32 and np.all(np.abs(a) <= 1)
    batch, _ = pol.predict(np.stack([obs, obs + 0.5]))
    assert batch.shape == (2, 3) and np.array_equal(batch[0], a)
    with pytest.raises(ValueError, match=f"expected {swarmtwin.OBS_DIM} values"):
        pol.act(np.zeros(5, np.float32))
    with pytest.raises(ValueError, match="policy.json"):
        swarmtwin.Policy(tmp_path)
