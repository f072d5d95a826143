"""Steps per second, measured side by side in one run: the Python
``CatRobotVectorEnv``, the Rust ``VecEnv`` under it (the repository's
``vec_env_speed`` example), and Gymnasium's MuJoCo ``Hopper-v5`` through
``make_vec``, sync and async, for reference.

    python python/examples/speed.py [--envs 64] [--threads 2] [--seconds 3] [--rounds 3] [--out FILE]

Actions are random (uniform in the action space), drawn before the clock
starts, so that what is timed is the env. Every row is timed once a round,
the rows one after another, for ``--rounds`` rounds: the table gives each
row's median and range, since these shared machines drift by tens of per
cent from minute to minute. Needs ``gymnasium[mujoco]`` for the
Hopper rows (they are skipped, and say so, without it) and cargo for the Rust row.
"""

import argparse
import json
import os
import pathlib
import subprocess
import sys
import time

import gymnasium as gym
import numpy as np

import catrobot  # noqa: F401  (registers the ids)

ROOT = pathlib.Path(__file__).resolve().parents[2]


def rate(envs, seconds, batches=64):
    rng = np.random.default_rng(0)
    space = envs.action_space
    acts = [rng.uniform(space.low, space.high).astype(space.dtype) for _ in range(batches)]
    envs.reset(seed=0)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        envs.step(acts[steps % batches])
        steps += 1
    return steps * envs.num_envs / (time.perf_counter() - start)


def rust_rate(n, threads, seconds):
    cmd = ["cargo", "run", "-q", "--release", "--example", "vec_env_speed", "--",
           str(n), str(threads), str(seconds)]
    out = subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True).stdout
    return json.loads(out)["steps_per_s"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--out", type=pathlib.Path, help="also write the rows as JSON here")
    args = ap.parse_args()
    n, secs = args.envs, args.seconds
    # Hopper needs all of gymnasium[mujoco] (mujoco itself, imageio, ...).
    try:
        gym.make("Hopper-v5").close()
        have_mujoco = True
    except (ImportError, gym.error.DependencyNotInstalled) as e:
        print(f"the Hopper rows are skipped: {e}", file=sys.stderr)
        have_mujoco = False

    def hopper(mode):
        if not have_mujoco:
            return None
        envs = gym.make_vec("Hopper-v5", num_envs=n, vectorization_mode=mode)
        try:
            return rate(envs, secs)
        finally:
            envs.close()

    threads = sorted({1, args.threads})
    rows = {}
    for t in threads:
        rows[f"Python CatRobotVectorEnv, {n} envs, {t} thread(s)"] = (
            lambda t=t: rate(catrobot.CatRobotVectorEnv(n, threads=t), secs)
        )
    for t in threads:
        rows[f"Rust VecEnv, {n} envs, {t} thread(s)"] = lambda t=t: rust_rate(n, t, secs)
    rows["Python CatRobotEnv, 1 env (make_vec sync)"] = lambda: rate(
        gym.make_vec("CatRobot-v0", 1, vectorization_mode="sync"), secs
    )
    rows[f"MuJoCo Hopper-v5, make_vec sync, {n} envs"] = lambda: hopper("sync")
    rows[f"MuJoCo Hopper-v5, make_vec async, {n} envs"] = lambda: hopper("async")

    samples = {name: [] for name in rows}
    for r in range(args.rounds):
        for name, measure in rows.items():
            samples[name].append(measure())
        print(f"round {r + 1}/{args.rounds} done", file=sys.stderr, flush=True)
    table = []
    print(f"{'env':58s} {'median':>10s} {'range':>21s}   steps/s")
    for name, vals in samples.items():
        if vals[0] is None:
            print(f"{name:58s} {'skipped (no gymnasium[mujoco])':>32s}")
            table.append({"env": name, "steps_per_s": None})
            continue
        med = float(np.median(vals))
        print(f"{name:58s} {med:10,.0f} {min(vals):10,.0f}-{max(vals):<10,.0f}")
        table.append({"env": name, "median": round(med), "all": [round(v) for v in vals]})
    if args.out:
        meta = {"cpus": os.cpu_count(), "envs": n, "seconds": secs, "rounds": args.rounds}
        args.out.write_text(json.dumps({**meta, "rows": table}, indent=1) + "\n")


if __name__ == "__main__":
    sys.exit(main())
