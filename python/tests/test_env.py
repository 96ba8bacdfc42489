"""The Gymnasium environment: API checks, seeding, info, rendering, and every bad input."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import swarmtwin
from swarmtwin.envs import ConfrontationEnv

from conftest import run_python


def test_check_env_passes():
    env = ConfrontationEnv(render_mode="rgb_array")
    check_env(env)


def test_make_by_id_registers_on_import():
    env = gymnasium.make("swarmtwin/Confrontation-v0", scenario="fission_fusion")
    assert isinstance(env.unwrapped, ConfrontationEnv)
    # From a tool that only takes an id: the module prefix imports the package.
    r = run_python(
        "import gymnasium; e = gymnasium.make('swarmtwin:swarmtwin/Confrontation-v0'); "
        "o, _ = e.reset(seed=1); print(o.shape)"
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == f"({swarmtwin.OBS_DIM},)"


def rollout(env, seed, steps=200):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(0)
    out = [obs]
    for _ in range(steps):
        obs, r, te, tr, info = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
        out.append(obs)
        out.append(np.array([r, te, tr]))
        if te or tr:
            return np.concatenate(out), info
    raise AssertionError("the episode did not end")


def test_same_seed_same_episode_and_episode_info():
    a, info = rollout(ConfrontationEnv(), 5)
    b, _ = rollout(ConfrontationEnv(), 5)
    c, _ = rollout(ConfrontationEnv(), 6)
    assert np.array_equal(a, b)
    assert a.shape != c.shape or not np.array_equal(a, c)
    assert set(info["reward_terms"]) == set(swarmtwin.REWARD_TERMS)
    m = info["metrics"]
    for k in ["fission_time_s", "fusion_time_s", "min_parent_distance", "path_since_fission", "collisions"]:
        assert k in m
    assert m["fission_time_s"] > 0


def test_reset_without_seed_moves_on_to_the_next_episode():
    env = ConfrontationEnv()
    _, i0 = env.reset(seed=2)
    _, i1 = env.reset()
    assert i0["rust_seed"] == swarmtwin._native.episode_seed(2, 0, 0)
    assert i1["rust_seed"] == swarmtwin._native.episode_seed(2, 0, 1)


def test_zero_action_is_the_heuristic():
    # The zero action is the heuristic alone: the episode flies the same world as `simulate` with the episode's
    # Rust seed, so its fission, fusion and closest approach are that run's.
    env = ConfrontationEnv()
    _, info0 = env.reset(seed=4)
    while True:
        _, _, te, tr, info = env.step(np.zeros(3, np.float32))
        if te or tr:
            break
    assert te
    run = swarmtwin.simulate("fission_fusion", seed=info0["rust_seed"])
    m = info["metrics"]
    assert (m["fission_time_s"], m["fusion_time_s"]) == (run["fission_time_s"], run["fusion_time_s"])
    assert m["fusion_time_s"] > m["fission_time_s"]


def test_render_top_view():
    env = ConfrontationEnv(render_mode="rgb_array", render_size=(160, 120))
    env.reset(seed=1)
    img = env.render()
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    assert (img == [31, 119, 180]).all(axis=-1).any(), "parent UAVs are drawn in blue"
    assert (img == [255, 0, 0]).all(axis=-1).any(), "disturbances are drawn in red"


@pytest.mark.parametrize(
    "action, match",
    [
        (np.zeros(4, np.float32), "shape"),
        (np.zeros((1, 3), np.float32), "shape"),
        (np.array(["a", "b", "c"]), "dtype"),
        (np.array([0.0, np.nan, 0.0]), "not finite"),
        (np.array([np.inf, 0.0, 0.0]), "not finite"),
    ],
)
def test_bad_actions_raise_value_error(action, match):
    env = ConfrontationEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


def test_float64_and_list_actions_act_as_their_float32_values():
    a, b, c = ConfrontationEnv(), ConfrontationEnv(), ConfrontationEnv()
    for e in (a, b, c):
        e.reset(seed=0)
    oa = a.step(np.array([0.1, -0.2, 0.0], np.float32))[0]
    ob = b.step(np.array([0.1, -0.2, 0.0]))[0]
    oc = c.step([0.1, -0.2, 0])[0]
    np.testing.assert_array_equal(oa, ob)
    np.testing.assert_array_equal(oa, oc)


def test_step_before_reset_and_after_the_end_say_what_to_call():
    env = ConfrontationEnv()
    with pytest.raises(RuntimeError, match=r"reset\(\)"):
        env.step(np.zeros(3, np.float32))
    env.reset(seed=3)
    while True:
        _, _, te, tr, _ = env.step(np.zeros(3, np.float32))
        if te or tr:
            break
    with pytest.raises(RuntimeError, match=r"call reset\(\)"):
        env.step(np.zeros(3, np.float32))


def test_unknown_scenario_and_config_key_name_the_allowed_values():
    with pytest.raises(ValueError, match="fission_fusion, sea_reconnaissance"):
        ConfrontationEnv(scenario="nope")
    with pytest.raises(ValueError, match="n_uav"):
        ConfrontationEnv(config={"world": {"n_uav": 3}})
    with pytest.raises(ValueError, match="no confrontation"):
        ConfrontationEnv(config={"disturbance.count": 0})
    with pytest.raises(ValueError, match="render_mode"):
        ConfrontationEnv(render_mode="human")


def test_config_overrides_reach_the_world():
    cfg = swarmtwin.scenario_config("fission_fusion", {"world.n_uavs": 12, "time": {"duration": 90}})
    assert cfg["world"]["n_uavs"] == 12 and cfg["time"]["duration"] == 90.0
    env = ConfrontationEnv(config={"disturbance.count": 2})
    obs, _ = env.reset(seed=0)
    assert obs.shape == (swarmtwin.OBS_DIM,)


def test_a_site_without_site_toml_gives_the_cli_message(tmp_path):
    with pytest.raises(ValueError, match="swarmtwin reconstruct"):
        ConfrontationEnv(site=tmp_path / "missing")
    with pytest.raises(ValueError, match="swarmtwin mesh"):
        swarmtwin.Site(tmp_path)


def test_import_gives_mesa_a_runtime_folder():
    import os

    env = {k: v for k, v in os.environ.items() if k != "XDG_RUNTIME_DIR"}
    import subprocess
    import sys

    r = subprocess.run(
        [sys.executable, "-c", "import os, swarmtwin; d = os.environ['XDG_RUNTIME_DIR']; "
         "print(os.path.isdir(d), oct(os.stat(d).st_mode & 0o777))"],
        capture_output=True, text=True, env=env,
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["True", "0o700"]


def test_a_start_pool_serves_the_re_flown_episode_and_the_policy_can_fly_the_return():
    # With a pool, a reset starts from a stored fission state: the same episode as flying there afresh, and
    # seeds that draw the same start share their first observation.
    pooled = ConfrontationEnv(start_pool=3, dt_autopilot=0.1)
    a, _ = rollout(pooled, 5)
    b, _ = rollout(pooled, 5)
    assert np.array_equal(a, b)
    # The agent flies the return too: the last observation feature turns 1 once it has disengaged, and the
    # episode has more steps than when the heuristic flies the return as one step.
    env = ConfrontationEnv(act_while_fusing=True)
    obs, _ = env.reset(seed=4)
    flags, steps = [obs[-1]], 0
    while True:
        obs, _, te, tr, _ = env.step(np.zeros(3, np.float32))
        flags.append(obs[-1])
        steps += 1
        if te or tr:
            break
    assert flags[0] == 0.0 and 1.0 in flags
    short = ConfrontationEnv()
    short.reset(seed=4)
    n = 0
    while True:
        _, _, te, tr, _ = short.step(np.zeros(3, np.float32))
        n += 1
        if te or tr:
            break
    assert steps > n
    for dt in (-1.0, 0.3):
        with pytest.raises(ValueError, match="env.dt_autopilot"):
            ConfrontationEnv(dt_autopilot=dt)
