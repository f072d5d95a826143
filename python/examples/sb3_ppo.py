"""Stable-Baselines3 PPO on ``CatRobot-v0``, on the candle trainer's budget.

    pip install stable-baselines3
    python python/examples/sb3_ppo.py [--steps 600064] [--envs 8] [--seed 1] [--out DIR]

SB3's own defaults for PPO, with ``VecNormalize`` on observations and
rewards as its docs advise for continuous control. At the end the
deterministic policy flies the exact 2 m drop, and the script prints its wall
time, flip, both tilts and E as JSON (``DIR/sb3_ppo.json`` with ``--out``).
"""

import argparse
import json
import pathlib
import time

import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

import catrobot  # noqa: F401  (registers CatRobot-v0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=600_064, help="the candle default run's env steps")
    ap.add_argument("--envs", type=int, default=8)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", type=pathlib.Path)
    args = ap.parse_args()

    envs = VecNormalize(make_vec_env("CatRobot-v0", n_envs=args.envs, seed=args.seed))
    model = PPO("MlpPolicy", envs, seed=args.seed, device="cpu", verbose=0)
    start = time.perf_counter()
    model.learn(total_timesteps=args.steps, progress_bar=False)
    wall_s = time.perf_counter() - start

    # One episode of the exact drop (the paper preset has one release).
    envs.training = False
    obs = envs.reset()
    while True:
        action, _ = model.predict(obs, deterministic=True)
        obs, _, done, infos = envs.step(action)
        if done[0]:
            info = infos[0]
            break
    result = {
        "steps": args.steps,
        "envs": args.envs,
        "seed": args.seed,
        "wall_s": round(wall_s, 1),
        "flip_deg": info["flip_deg"],
        "tilt_front_deg": info["tilt_front_deg"],
        "tilt_back_deg": info["tilt_back_deg"],
        "energy_j": info["energy_j"],
        "landing_ready": bool(info["landing_ready"]),
        "success": bool(info["success"]),
        "torch_threads": __import__("torch").get_num_threads(),
    }
    print(json.dumps(result, indent=1))
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "sb3_ppo.json").write_text(json.dumps(result, indent=1) + "\n")
        model.save(args.out / "sb3_ppo_model")
    assert np.isfinite(result["energy_j"])


if __name__ == "__main__":
    main()
