"""Env steps/s of TrMRL-HalfCheetahVel-v0 vs bare HalfCheetah-v5, random actions, measured side by side.

Usage: python benchmarks/env_throughput.py [--steps 20000] [--repeats 5] [--output benchmarks/results/throughput/env.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time

import gymnasium as gym
import numpy as np

import sb3_trmrl  # noqa: F401  (registers the ids)


def steps_per_second(env: gym.Env, actions: np.ndarray) -> float:
    """Time ``len(actions)`` steps (resetting at episode ends) and return steps/s."""
    env.reset(seed=0)
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return len(actions) / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--output", default="benchmarks/results/throughput/env.json")
    args = parser.parse_args()
    envs = {
        "bare_half_cheetah_v5": gym.make("HalfCheetah-v5", max_episode_steps=200),
        "trmrl_half_cheetah_vel": gym.make("TrMRL-HalfCheetahVel-v0"),
    }
    actions = np.random.default_rng(0).uniform(-1, 1, size=(args.steps, 6)).astype(np.float32)
    rates: dict[str, list[float]] = {name: [] for name in envs}
    for _ in range(args.repeats):  # interleaved, so both see the same machine load
        for name, env in envs.items():
            rates[name].append(steps_per_second(env, actions))
    medians = {name: float(np.median(values)) for name, values in rates.items()}
    result = {
        "command": "python " + " ".join(sys.argv),
        "machine": f"{platform.processor() or platform.machine()}, {platform.system()}, python {platform.python_version()}",
        "steps_per_repeat": args.steps,
        "repeats": args.repeats,
        "steps_per_s_median": medians,
        "steps_per_s_all": rates,
        "ratio_trmrl_over_bare": medians["trmrl_half_cheetah_vel"] / medians["bare_half_cheetah_v5"],
    }
    print(json.dumps(result, indent=2))
    with open(args.output, "w") as file:
        json.dump(result, file, indent=2)


if __name__ == "__main__":
    main()
