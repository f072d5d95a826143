"""RLlib PPO on ``CatRobot-v0``, its env runners on a Ray cluster: the way to
scale past one machine.

    pip install "ray[rllib]" torch
    ray start --head                       # on this machine; others: ray start --address=HEAD:6379
    python python/examples/rllib_ppo.py --env-runners 2 [--iterations 10] [--address auto]

Each env runner is a Ray actor that imports ``catrobot`` and steps its own
envs; adding machines to the cluster (``ray start --address=...`` on each)
lets ``--env-runners`` grow past one machine's cores. The script prints the
throughput over the iterations after the first (which holds the start-up):
``train_steps_per_s``, env steps per second of wall time, sampling and
learning; ``sampling_steps_per_s``, env steps per second of RLlib's own
``env_runner_sampling_timer``; and the mean episode return.
"""

import argparse
import json
import time

import ray
from ray.rllib.algorithms.ppo import PPOConfig
from ray.tune.registry import register_env


def make_env(config):
    import catrobot

    return catrobot.CatRobotEnv(**config)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--env-runners", type=int, default=2)
    ap.add_argument("--envs-per-runner", type=int, default=8)
    ap.add_argument("--iterations", type=int, default=10)
    ap.add_argument("--address", default="auto", help="the Ray cluster ('auto': the one `ray start` made)")
    ap.add_argument("--preset", default="paper", choices=["paper", "robust"])
    args = ap.parse_args()

    ray.init(address=args.address, log_to_driver=False)
    register_env("catrobot", make_env)
    config = (
        PPOConfig()
        .environment("catrobot", env_config={"preset": args.preset})
        .env_runners(num_env_runners=args.env_runners, num_envs_per_env_runner=args.envs_per_runner)
        .training(train_batch_size_per_learner=4000, minibatch_size=500, num_epochs=10)
    )
    algo = config.build_algo()
    rows, sampling, t_prev, steps_prev = [], [], None, None
    for i in range(args.iterations):
        result = algo.train()
        runners = result["env_runners"]
        steps = runners["num_env_steps_sampled_lifetime"]
        now = time.perf_counter()
        if t_prev is not None:
            rows.append((steps - steps_prev) / (now - t_prev))
            sampling.append((steps - steps_prev) / result["timers"]["env_runner_sampling_timer"])
        t_prev, steps_prev = now, steps
        print(f"iteration {i + 1}: {steps} env steps, mean return {runners.get('episode_return_mean', float('nan')):.2f}", flush=True)
    out = {
        "env_runners": args.env_runners,
        "envs_per_runner": args.envs_per_runner,
        "iterations": args.iterations,
        "env_steps": steps_prev,
        "train_steps_per_s": round(sum(rows) / len(rows)) if rows else None,
        "sampling_steps_per_s": round(sum(sampling) / len(sampling)) if sampling else None,
        "episode_return_mean": runners.get("episode_return_mean"),
    }
    print(json.dumps(out, indent=1))
    algo.stop()
    ray.shutdown()


if __name__ == "__main__":
    main()
