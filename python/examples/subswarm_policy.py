"""Your own policy for one sub-swarm in the PettingZoo swarm environment: every UAV of the first sub-swarm that
splits off flies 0.3 v_max further from the parent than the fission-fusion controller asks; every other UAV
flies the controller alone (no action). Prints which sub-swarm it drove and when the episode ended.

    .venv/bin/python python/examples/subswarm_policy.py
"""

import numpy as np

from swarmtwin import swarm_v0

env = swarm_v0.parallel_env(scenario="fission_fusion")
obs, infos = env.reset(seed=0)
mine = None  # the sub-swarm this policy drives: the first one to split off
while env.agents:
    groups = {a: i["group"] for a, i in infos.items()}
    if mine is None and any(g > 0 for g in groups.values()):
        mine = min(g for g in groups.values() if g > 0)
    actions = {}
    for agent, g in groups.items():
        if g == mine and g > 0:
            away = obs[agent][6:9]  # its group's centroid relative to the parent's, over R_c
            n = np.linalg.norm(away)
            if n > 1e-6:
                actions[agent] = (0.3 * away / n).astype(np.float32)
    obs, rewards, terminations, truncations, infos = env.step(actions)
t_end = next(iter(infos.values()))["t"]
print(f"drove sub-swarm {mine}; the episode ran to t = {t_end:.0f} s")
