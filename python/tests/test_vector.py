"""The vector environment: Gymnasium's make_vec, next-step autoreset, equality with single environments, and the
same arrays for any thread count."""

import gymnasium
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import swarmtwin
from swarmtwin.envs import ConfrontationEnv, ConfrontationVectorEnv

from conftest import run_python


def test_make_vec_gives_the_rust_vector_env():
    v = gymnasium.make_vec("swarmtwin/Confrontation-v0", num_envs=3)
    assert isinstance(v, ConfrontationVectorEnv)
    assert v.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, _ = v.reset(seed=0)
    assert obs.shape == (3, swarmtwin.OBS_DIM) and obs.dtype == np.float32
    assert v.observation_space.contains(obs)
    o, r, te, tr, info = v.step(v.action_space.sample())
    assert o.shape == (3, swarmtwin.OBS_DIM) and r.shape == (3,) and te.dtype == np.bool_ and tr.dtype == np.bool_
    assert set(info["reward_terms"]) == set(swarmtwin.REWARD_TERMS)


def test_next_step_autoreset_and_each_env_equals_a_single_env():
    n = 2
    v = ConfrontationVectorEnv(num_envs=n)
    obs, _ = v.reset(seed=9)
    rng = np.random.default_rng(1)
    rows = {e: [obs[e].copy()] for e in range(n)}
    ended = {e: None for e in range(n)}
    end_metrics = {}
    acts = []
    for k in range(120):
        a = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
        acts.append(a)
        o, r, te, tr, info = v.step(a)
        for e in range(n):
            if ended[e] is None:
                rows[e].append(o[e].copy())
                if te[e] or tr[e]:
                    ended[e] = k
                    assert info["_metrics"][e]
                    end_metrics[e] = {m: x[e] for m, x in info["metrics"].items()}
                else:
                    assert "_metrics" not in info or not info["_metrics"][e]
            elif ended[e] == k - 1:
                # The step after the end: a reset (reward 0, not done) into episode 1.
                assert r[e] == 0.0 and not te[e] and not tr[e]
                single = swarmtwin._native.Confrontation("fission_fusion", None, None)
                np.testing.assert_array_equal(o[e], single.reset(swarmtwin._native.episode_seed(9, e, 1)))
        if all(x is not None and x < k for x in ended.values()):
            break
    assert all(x is not None for x in ended.values())
    # Env 0's first episode equals the single environment's first episode from the same seed and actions.
    single = ConfrontationEnv()
    o0, _ = single.reset(seed=9)
    np.testing.assert_array_equal(o0, rows[0][0])
    for k in range(ended[0] + 1):
        o, _, _, _, single_info = single.step(acts[k][0])
        np.testing.assert_array_equal(o, rows[0][k + 1])
    # The vector env's metrics at the end are the single env's.
    np.testing.assert_equal(end_metrics[0], single_info["metrics"])


def test_same_seed_same_arrays_for_any_thread_count():
    code = (
        "import numpy as np, hashlib, swarmtwin.envs as E\n"
        "v = E.ConfrontationVectorEnv(num_envs=4)\n"
        "o, _ = v.reset(seed=3); h = hashlib.sha256(o.tobytes())\n"
        "rng = np.random.default_rng(0)\n"
        "for _ in range(60):\n"
        "    o, r, te, tr, _ = v.step(rng.uniform(-1, 1, (4, 3)).astype(np.float32))\n"
        "    for x in (o, r, te, tr): h.update(x.tobytes())\n"
        "print(h.hexdigest())\n"
    )
    one = run_python(code, {"RAYON_NUM_THREADS": "1"})
    two = run_python(code, {"RAYON_NUM_THREADS": "2"})
    assert one.returncode == 0 and two.returncode == 0, one.stderr + two.stderr
    assert one.stdout == two.stdout


def test_bad_vector_input():
    v = ConfrontationVectorEnv(num_envs=2)
    with pytest.raises(RuntimeError, match=r"reset\(\)"):
        v.step(np.zeros((2, 3), np.float32))
    v.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        v.step(np.zeros((3, 3), np.float32))
    bad = np.zeros((2, 3), np.float32)
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match="not finite"):
        v.step(bad)
    with pytest.raises(ValueError, match="one integer"):
        v.reset(seed=[1, 2])
    with pytest.raises(ValueError, match="num_envs"):
        ConfrontationVectorEnv(num_envs=0)
