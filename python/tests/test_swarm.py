"""The PettingZoo parallel environment of the whole swarm."""

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

import swarmtwin
from swarmtwin import swarm_v0


def short(**kw):
    # A 40 s episode keeps the API tests quick; fission still happens in fission_fusion by then.
    return swarm_v0.parallel_env(config={"time.duration": 40}, **kw)


def test_parallel_api():
    parallel_api_test(short(), num_cycles=100)


def test_parallel_seed():
    parallel_seed_test(lambda: short())


def test_agents_keep_their_names_through_fission_and_fusion():
    env = swarm_v0.parallel_env()
    obs, infos = env.reset(seed=0)
    assert env.agents == [f"uav_{i}" for i in range(20)]
    assert all(o.shape == (swarmtwin.UAV_OBS_DIM,) for o in obs.values())
    groups = set()
    while env.agents:
        obs, rew, te, tr, infos = env.step({})
        groups |= {i["group"] for i in infos.values()}
        if env.agents:
            assert set(obs) == set(env.possible_agents)
    assert groups >= {0, 1}, groups
    assert all(tr.values()) and not any(te.values())


def test_missing_and_zero_actions_both_fly_the_controller():
    a, b = swarm_v0.parallel_env(), swarm_v0.parallel_env()
    a.reset(seed=1)
    b.reset(seed=1)
    for _ in range(40):
        oa, ra, *_ = a.step({})
        ob, rb, *_ = b.step({ag: np.zeros(3, np.float32) for ag in b.agents})
        for ag in oa:
            np.testing.assert_array_equal(oa[ag], ob[ag])
        assert ra == rb


def test_driving_one_uav_moves_it():
    a, b = swarm_v0.parallel_env(), swarm_v0.parallel_env()
    a.reset(seed=2)
    b.reset(seed=2)
    for _ in range(5):
        oa, *_ = a.step({})
        ob, *_ = b.step({"uav_7": np.array([0.0, 1.0, 0.0], np.float32)})
    # Its velocity (the first three values, over v_max) points further north than the controller's alone (by less
    # than the push: the autopilot-rate avoidance, on in fission_fusion, trims it where it would crowd a neighbour).
    assert ob["uav_7"][1] > oa["uav_7"][1] + 0.03


def test_bad_actions_and_order():
    env = swarm_v0.parallel_env()
    with pytest.raises(RuntimeError, match=r"reset\(\)"):
        env.step({})
    env.reset(seed=0)
    with pytest.raises(ValueError, match="unknown agent"):
        env.step({"uav_99": np.zeros(3, np.float32)})
    with pytest.raises(ValueError, match="shape"):
        env.step({"uav_0": np.zeros(2, np.float32)})
    with pytest.raises(ValueError, match="not finite"):
        env.step({"uav_0": np.array([np.nan, 0, 0], np.float32)})


def test_render_and_state():
    env = swarm_v0.parallel_env(render_mode="rgb_array", render_size=(64, 48))
    env.reset(seed=0)
    assert env.render().shape == (48, 64, 3)
    assert env.state().shape == (20, swarmtwin.UAV_OBS_DIM)
