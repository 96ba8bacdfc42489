"""The peer learner: Stable-Baselines3 PPO (default hyper-parameters, CPU torch) on swarmtwin/Confrontation-v0,
beside `swarmtwin train-policy`'s PPO and the heuristic, evaluated the same way (`make sb3-peer`).

    python python/benchmarks/sb3_peer.py -o OUT [--steps 200000] [--seeds 1,2,3] \
        [--ours LABEL=POLICY_DIR[,POLICY_DIR...]]... [--episodes 100]

One training run says little about a learner (returns of PPO runs that differ only in the seed spread by more than
the gap between learners here), so SB3 trains once per seed and each `--ours` learner is one `train-policy` folder
per seed; a learner's figure is the mean over its seeds. Every trained policy acts deterministically on the same
held-out episodes (`reset(seed=100000 + k)`, seeds no training run draws: training episodes are seeded
`episode_seed(seed, env, k)`), through the same Gymnasium env; the heuristic is the zero action. SB3 trains on the
environment settings ours trained with (the `--ours` folders' policy.json `ppo.env`: start pool, training autopilot
step, acting through the return, the risk after fusion; they must agree); every learner is evaluated with the
scenario's own autopilot step and no pool.

Writes, as each piece finishes (a run cut off resumes from them): OUT/sb3_seed{S}.json (one SB3 training and its
evaluation) with OUT/sb3_ppo_seed{S}.zip (the model); then OUT/sb3_peer.json: one object per learner with its
per-seed runs, the mean return over seeds, every episode's return averaged over the seeds, and the paired difference
to SB3 on the same episodes (95 % interval over the episodes); prints one line per learner.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys
import time

import gymnasium
import numpy as np

import swarmtwin

EVAL_SEED = 100_000
ENV_KEYS = ["start_pool", "dt_autopilot", "act_while_fusing", "risk_after_fusion_s"]


def write_json(path: pathlib.Path, value) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(value, indent=1) + "\n")
    os.replace(tmp, path)


def env_settings(folder: pathlib.Path) -> dict:
    """The environment keywords of a `train-policy` folder's training (`ppo.env` in its policy.json)."""
    env = json.loads((folder / "policy.json").read_text())["ppo"].get("env", {})
    return {k: env[k] for k in ENV_KEYS if k in env and env[k] is not None}


def ci95(x) -> list[float]:
    """The 95 % interval of the mean (Student t), as `eval-policy` computes it (`swarm::stats::Spread`)."""
    return json.loads(swarmtwin._native.spread([float(v) for v in x]))["ci95"]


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
    return {
        "eval_returns": [float(x) for x in ret],
        "eval_episodes": episodes,
        "eval_mean_return": float(ret.mean()),
        "eval_return_ci95": ci95(ret),
        "eval_mean_risk": float(np.mean(risk)),
        "eval_median_fusion_time_s": float(np.nanmedian(fusion)),
    }


def sb3_run(out: pathlib.Path, seed: int, a, settings: dict) -> dict:
    """Train SB3 PPO with `seed` and evaluate it, or read the result a previous call wrote for the same inputs."""
    path = out / f"sb3_seed{seed}.json"
    key = {"seed": seed, "steps": a.steps, "scenario": a.scenario, "episodes": a.episodes, "env": settings}
    if path.exists():
        done = json.loads(path.read_text())
        if done.get("key") == key:
            when = done["run"].get("finished", "at an unknown time")
            print(f"SB3 seed {seed}: reusing {path} (trained {when}; delete it to train again)", file=sys.stderr)
            return done["run"]
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.monitor import Monitor

    # The network is small: one torch thread, as train-policy runs its network on one thread.
    torch.set_num_threads(1)
    env = Monitor(gymnasium.make("swarmtwin/Confrontation-v0", scenario=a.scenario, **settings))
    model = PPO("MlpPolicy", env, seed=seed, device="cpu", verbose=0)
    t = time.perf_counter()
    model.learn(total_timesteps=a.steps)
    seconds = time.perf_counter() - t
    model.save(out / f"sb3_ppo_seed{seed}.zip")
    ep = np.asarray(env.get_episode_rewards())
    tail = ep[-max(1, len(ep) // 10):]
    run = {
        "seed": seed,
        "finished": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()),
        "torch": torch.__version__,
        "steps": a.steps,
        "seconds": seconds,
        "steps_per_second": a.steps / seconds,
        "final_train_return": float(tail.mean()),
        **evaluate(lambda o: model.predict(o, deterministic=True)[0], a.episodes, a.scenario, settings),
    }
    write_json(path, {"key": key, "run": run})
    return run


def ours_run(folder: pathlib.Path, a, settings: dict) -> dict:
    report = json.loads((folder / "report.json").read_text())
    seed = json.loads((folder / "policy.json").read_text())["ppo"]["seed"]
    return {
        "seed": seed,
        "folder": str(folder),
        "steps": report.get("global_steps"),
        "seconds": report.get("seconds"),
        "steps_per_second": report.get("env_steps_per_second"),
        "final_train_return": report.get("final_mean_return"),
        **evaluate(swarmtwin.Policy(folder).act, a.episodes, a.scenario, settings),
    }


def learner(name: str, runs: list[dict]) -> dict:
    """A learner's runs (one per seed) and the figures over them."""
    returns = np.asarray([r["eval_returns"] for r in runs]).mean(axis=0)
    row = {
        "learner": name,
        "seeds": [r.get("seed") for r in runs],
        "eval_mean_return": float(returns.mean()),
        "eval_seed_returns": [r["eval_mean_return"] for r in runs],
        "eval_return_ci95": ci95(returns),
        "eval_returns": [float(x) for x in returns],
        "eval_mean_risk": float(np.mean([r["eval_mean_risk"] for r in runs])),
        "eval_median_fusion_time_s": float(np.median([r["eval_median_fusion_time_s"] for r in runs])),
        "runs": [{k: v for k, v in r.items() if k != "eval_returns"} for r in runs],
    }
    sps = [r["steps_per_second"] for r in runs if r.get("steps_per_second") is not None]
    if sps:
        row["steps_per_second"] = float(np.median(sps))
    return row


def parse_ours(spec: str) -> tuple[str, list[pathlib.Path]]:
    name, sep, dirs = spec.partition("=")
    if not sep or not dirs:
        raise SystemExit(f"--ours {spec!r}: expected LABEL=POLICY_DIR[,POLICY_DIR...]")
    folders = [pathlib.Path(d) for d in dirs.split(",")]
    for f in folders:
        if not (f / "policy.json").is_file():
            raise SystemExit(f"--ours {name}: {f} has no policy.json (train it with `swarmtwin train-policy`)")
    return name, folders


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("-o", "--output", required=True, type=pathlib.Path)
    ap.add_argument("--steps", type=int, default=200_000, help="train-policy's default")
    ap.add_argument("--seeds", default="1", help="SB3 training seeds, comma-separated (train-policy's default: 1)")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--scenario", default="fission_fusion")
    ap.add_argument("--ours", action="append", default=[], metavar="LABEL=DIR[,DIR...]",
                    help="a train-policy learner: one folder per seed (repeatable)")
    a = ap.parse_args()
    try:
        seeds = [int(s) for s in a.seeds.split(",")]
    except ValueError:
        raise SystemExit(f"--seeds {a.seeds!r}: expected integers separated by commas, e.g. 1,2,3") from None
    ours = [parse_ours(s) for s in a.ours]
    all_settings = {str(f): env_settings(f) for _, fs in ours for f in fs}
    settings = next(iter(all_settings.values()), {})
    for f, s in all_settings.items():
        if s != settings:
            raise SystemExit(f"--ours {f} trained with env settings {s}, the others with {settings}: "
                             "SB3 trains on one set; train them alike")

    a.output.mkdir(parents=True, exist_ok=True)
    rows = [learner("stable-baselines3 PPO (defaults, 1 env, CPU torch)",
                    [sb3_run(a.output, s, a, settings) for s in seeds])]
    for name, folders in ours:
        rows.append(learner(f"swarmtwin train-policy: {name}", [ours_run(f, a, settings) for f in folders]))
    heuristic = evaluate(lambda o: np.zeros(3, np.float32), a.episodes, a.scenario, settings)
    rows.append(learner("heuristic (zero action)", [heuristic]))
    # Paired on the same episodes: each learner's return (averaged over its seeds) minus SB3's.
    base = np.asarray(rows[0]["eval_returns"])
    for r in rows[1:]:
        d = np.asarray(r["eval_returns"]) - base
        r["paired_return_minus_sb3"] = float(d.mean())
        r["paired_return_minus_sb3_ci95"] = ci95(d)
    write_json(a.output / "sb3_peer.json", rows)
    for r in rows:
        print(json.dumps({k: v for k, v in r.items() if k not in ("eval_returns", "runs")}))


if __name__ == "__main__":
    main()
