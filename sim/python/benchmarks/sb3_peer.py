"""The peer learner: Stable-Baselines3 PPO (default hyper-parameters, CPU torch) on swarmtwin/Confrontation-v0,
beside `swarmtwin train-policy`'s PPO and the heuristic, evaluated the same way (`make sb3-peer`).

    python sim/python/benchmarks/sb3_peer.py -o OUT [--steps 200000] [--seed 1] [--ours POLICY_DIR] [--episodes 100]

Both trained policies act deterministically on the same held-out episodes (`reset(seed=100000 + k)`, seeds no
training run draws: training episodes are seeded `episode_seed(seed, env, k)`), through the same Gymnasium env;
the heuristic is the zero action. SB3 trains on the environment settings ours trained with (`--ours`' policy.json
`ppo.env`: start pool, training autopilot step, acting through the return, the risk after fusion); every learner
is evaluated with the scenario's own autopilot step and no pool. Writes OUT/sb3_peer.json (one object per learner, with every episode's return
and the paired difference to SB3 on the same episodes), OUT/sb3_ppo.zip (the SB3 model) and prints the rows.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import time

import gymnasium
import numpy as np

import swarmtwin

EVAL_SEED = 100_000


def env_settings(ours: pathlib.Path | None) -> dict:
    """The environment keywords of `ours`' training (`ppo.env` in its policy.json); the package's defaults without."""
    if ours is None:
        return {}
    env = json.loads((ours / "policy.json").read_text())["ppo"].get("env", {})
    keys = ["start_pool", "dt_autopilot", "act_while_fusing", "risk_after_fusion_s"]
    return {k: env[k] for k in keys if k in env and env[k] is not None}


def evaluate(act, episodes: int, scenario: str, settings: dict) -> dict:
    # Held-out episodes flown exactly: no start pool, the scenario's own autopilot step.
    exact = {k: v for k, v in settings.items() if k in ("act_while_fusing", "risk_after_fusion_s")}
    env = gymnasium.make("swarmtwin/Confrontation-v0", scenario=scenario, **exact)
    returns, risk, fusion = [], [], []
    for k in range(episodes):
        obs, _ = env.reset(seed=EVAL_SEED + k)
        total, r_risk = 0.0, 0.0
        while True:
            obs, r, te, tr, info = env.step(act(obs))
            total += r
            r_risk += info["reward_terms"]["risk"]
            if te or tr:
                break
        returns.append(total)
        risk.append(r_risk)
        fusion.append(info["metrics"]["fusion_time_s"])
    ret = np.asarray(returns)
    half = 1.96 * ret.std(ddof=1) / np.sqrt(len(ret))
    return {
        "eval_returns": [float(x) for x in ret],
        "eval_episodes": episodes,
        "eval_mean_return": float(ret.mean()),
        "eval_return_ci95": [float(ret.mean() - half), float(ret.mean() + half)],
        "eval_mean_risk": float(np.mean(risk)),
        "eval_median_fusion_time_s": float(np.nanmedian(fusion)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("-o", "--output", required=True, type=pathlib.Path)
    ap.add_argument("--steps", type=int, default=200_000, help="train-policy's default")
    ap.add_argument("--seed", type=int, default=1, help="train-policy's default")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--scenario", default="fission_fusion")
    ap.add_argument("--ours", type=pathlib.Path, help="a `swarmtwin train-policy` folder to evaluate beside")
    a = ap.parse_args()

    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.monitor import Monitor

    a.output.mkdir(parents=True, exist_ok=True)
    # The network is small: one torch thread, as train-policy runs its network on one thread.
    torch.set_num_threads(1)
    settings = env_settings(a.ours)
    env = Monitor(gymnasium.make("swarmtwin/Confrontation-v0", scenario=a.scenario, **settings))
    model = PPO("MlpPolicy", env, seed=a.seed, device="cpu", verbose=0)
    t = time.perf_counter()
    model.learn(total_timesteps=a.steps)
    seconds = time.perf_counter() - t
    model.save(a.output / "sb3_ppo.zip")
    ep = np.asarray(env.get_episode_rewards())
    tail = ep[-max(1, len(ep) // 10):]
    rows = [{
        "learner": "stable-baselines3 PPO (defaults, 1 env, CPU torch %s)" % torch.__version__,
        "steps": a.steps,
        "seconds": seconds,
        "steps_per_second": a.steps / seconds,
        "final_train_return": float(tail.mean()),
        **evaluate(lambda o: model.predict(o, deterministic=True)[0], a.episodes, a.scenario, settings),
    }]
    if a.ours is not None:
        report = json.loads((a.ours / "report.json").read_text())
        ours = swarmtwin.Policy(a.ours)
        rows.append({
            "learner": "swarmtwin train-policy PPO",
            "steps": report.get("global_steps"),
            "seconds": report.get("seconds"),
            "steps_per_second": report.get("env_steps_per_second"),
            "final_train_return": report.get("final_mean_return"),
            **evaluate(ours.act, a.episodes, a.scenario, settings),
        })
    rows.append({"learner": "heuristic (zero action)",
                 **evaluate(lambda o: np.zeros(3, np.float32), a.episodes, a.scenario, settings)})
    # Paired on the same episodes: each learner's return minus SB3's, with a 95 % interval.
    base = np.asarray(rows[0]["eval_returns"])
    for r in rows[1:]:
        d = np.asarray(r["eval_returns"]) - base
        half = 1.96 * d.std(ddof=1) / np.sqrt(len(d))
        r["paired_return_minus_sb3"] = float(d.mean())
        r["paired_return_minus_sb3_ci95"] = [float(d.mean() - half), float(d.mean() + half)]
    text = json.dumps(rows, indent=1)
    tmp = a.output / "sb3_peer.json.tmp"
    tmp.write_text(text + "\n")
    os.replace(tmp, a.output / "sb3_peer.json")
    for r in rows:
        print(json.dumps({k: v for k, v in r.items() if k != "eval_returns"}))


if __name__ == "__main__":
    main()
