"""A random policy on 16 confrontation environments stepped in Rust: episodes, returns and what they cost.

    .venv/bin/python python/examples/random_policy.py [STEPS]
"""

import sys

import gymnasium
import numpy as np

import swarmtwin  # noqa: F401  (registers swarmtwin/Confrontation-v0)

steps = int(sys.argv[1]) if len(sys.argv) > 1 else 200
envs = gymnasium.make_vec("swarmtwin/Confrontation-v0", num_envs=16, scenario="fission_fusion")
obs, _ = envs.reset(seed=0)
returns, ret = [], np.zeros(16)
for _ in range(steps):
    obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
    ret += reward
    done = terminated | truncated
    returns += list(ret[done])
    ret[done] = 0.0
print(f"{len(returns)} episodes, mean return {np.mean(returns):.1f}" if returns else "no episode ended")
