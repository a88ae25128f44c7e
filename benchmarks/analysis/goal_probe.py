"""Can a network read ML1-Reach's hidden goal out of TrMRL's window? A supervised probe, no RL.

It rolls out a trained run's policy (sampled actions, as in training) on the 50 train goals and on the 50
held-out goals, records every observation the policy sees with its episode's goal, and fits regressors from
either the *current token* alone (what one transition says) or the *whole 5-token window* to the goal's
position: least squares, and an MLP (256, 256) trained with Adam. It reports, on the held-out goals, the
error of the predicted goal and the share of steps whose prediction lies within Reach's 5 cm success radius,
against predicting the train goals' mean. Only steps with a full window count. This separates "the
information is not there / not learnable from these inputs" from "RL did not find the behaviour".

Usage:
  python benchmarks/analysis/goal_probe.py benchmarks/runs/trmrl/TrMRL-ML1-Reach-v0_0 \\
      --output benchmarks/results/ml1_reach.goal_probe.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecNormalize

from sb3_trmrl.evaluation import frozen_normalization, make_eval_vec_env
from sb3_trmrl.layout import MASK_KEY, TRANSITIONS_KEY
from sb3_trmrl.training import Run

SUCCESS_RADIUS_M = 0.05  # Reach's success threshold
GOALS_PER_SPLIT = 50  # metaworld.ML1's train and test goals per task


def collect(
    run: Run,
    model: BaseAlgorithm,
    split: str,
    n_episodes: int,
    seed: int,
    benchmark_seed: int | None = None,
    held_out: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """
    :param run: a finished ``TrMRL-ML1-Reach-v0`` run
    :param model: its model (reseeded with ``seed`` here)
    :param split: ``"train"`` or ``"test"`` goals (all 50 of the split, one trial each)
    :param n_episodes: episodes per goal
    :param seed: env and action-sampling seed
    :param benchmark_seed: ``metaworld.ML1``'s seed, which draws the 50 goals (None: the run's own)
    :param held_out: goals ``(n, 3)`` these must not include (checked before any rollout)
    :return: raw full windows ``(n, N, D)`` and their goals ``(n, 3)``
    """
    model.set_random_seed(seed)
    env_kwargs = run.eval_env_kwargs() | ({} if benchmark_seed is None else {"benchmark_seed": benchmark_seed})
    tasks_env = make_eval_vec_env(run.env_id, GOALS_PER_SPLIT, n_episodes, split, env_kwargs, run.wrapper_class())
    stats = run.normalization()
    vec_env = frozen_normalization(stats, tasks_env) if stats is not None else tasks_env
    vec_env.seed(seed)
    obs = vec_env.reset()
    goals = np.array([env.unwrapped.goal_position for env in tasks_env.envs])  # type: ignore[attr-defined]
    if held_out is not None and np.linalg.norm(goals[:, None] - held_out[None], axis=-1).min() < 1e-6:
        # metaworld.ML1(seed=b) draws its test goals with seed b + 1, so seed 1's train goals are seed 0's test goals
        raise ValueError(f"benchmark seed {benchmark_seed}'s train goals include held-out goals; leave it out")
    windows, targets = [], []
    active = np.ones(GOALS_PER_SPLIT, dtype=bool)
    while active.any():
        raw = vec_env.get_original_obs() if isinstance(vec_env, VecNormalize) else obs
        assert isinstance(raw, dict)
        full = active & (raw[MASK_KEY].sum(axis=1) == raw[MASK_KEY].shape[1])
        windows.append(raw[TRANSITIONS_KEY][full])
        targets.append(goals[full])
        actions, _ = model.predict(obs, deterministic=False)  # type: ignore[arg-type]
        obs, _, dones, _ = vec_env.step(actions)
        active &= ~dones  # a trial's end: DummyVecEnv resets it into a new trial, which is not recorded
    vec_env.close()
    return np.concatenate(windows).astype(np.float32), np.concatenate(targets).astype(np.float32)


def _standardise(train: np.ndarray, test: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    mean, std = train.mean(axis=0), train.std(axis=0)
    std[std < 1e-6] = 1.0
    return (train - mean) / std, (test - mean) / std


def _scores(predicted: np.ndarray, goals: np.ndarray) -> dict[str, float]:
    error = np.linalg.norm(predicted - goals, axis=1)
    return {
        "median_error_m": float(np.median(error)),
        "rmse_m": float(np.sqrt(np.mean(error**2))),
        "within_5cm": float(np.mean(error < SUCCESS_RADIUS_M)),
    }


def probe(x_train: np.ndarray, y_train: np.ndarray, x_test: np.ndarray, y_test: np.ndarray, steps: int) -> dict[str, Any]:
    """Least squares and an MLP from ``x`` to the goal; scores on the held-out goals."""
    x_train, x_test = _standardise(x_train, x_test)
    design = np.c_[np.ones(len(x_train)), x_train]
    coef, *_ = np.linalg.lstsq(design, y_train, rcond=None)
    linear = _scores(np.c_[np.ones(len(x_test)), x_test] @ coef, y_test)
    th.manual_seed(0)
    y_mean, y_std = y_train.mean(axis=0), y_train.std(axis=0)
    net = th.nn.Sequential(
        th.nn.Linear(x_train.shape[1], 256), th.nn.ReLU(), th.nn.Linear(256, 256), th.nn.ReLU(), th.nn.Linear(256, 3)
    )
    optimiser = th.optim.Adam(net.parameters(), lr=1e-3)
    xs, ys = th.as_tensor(x_train), th.as_tensor((y_train - y_mean) / y_std)
    generator = th.Generator().manual_seed(0)
    for _ in range(steps):
        batch = th.randint(len(xs), (512,), generator=generator)
        loss = th.nn.functional.mse_loss(net(xs[batch]), ys[batch])
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
    with th.no_grad():
        fit = _scores(net(xs).numpy() * y_std + y_mean, y_train)
        held_out = _scores(net(th.as_tensor(x_test)).numpy() * y_std + y_mean, y_test)
    return {"least_squares": linear, "mlp": held_out, "mlp_on_its_train_data": fit}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", help="run folder of a TrMRL-ML1-Reach-v0 model")
    parser.add_argument("--train-episodes", type=int, default=4, help="episodes per train goal")
    parser.add_argument("--test-episodes", type=int, default=2, help="episodes per held-out goal")
    parser.add_argument("--steps", type=int, default=4000, help="MLP optimiser steps")
    parser.add_argument(
        "--train-benchmark-seeds",
        type=int,
        nargs="*",
        default=[],
        help="also record the train goals of these metaworld.ML1 seeds (50 more goals each); the held-out goals "
        "stay the run's own",
    )
    parser.add_argument("--output", required=True)
    args = parser.parse_args()
    start = time.perf_counter()
    run = Run.from_folder(args.run)
    model = run.load_model(device="cpu")
    w_test, g_test = collect(run, model, "test", args.test_episodes, seed=1)
    parts = [collect(run, model, "train", args.train_episodes, seed=0)]
    parts += [
        collect(run, model, "train", args.train_episodes, seed=0, benchmark_seed=b, held_out=g_test)
        for b in args.train_benchmark_seeds
    ]
    w_train, g_train = np.concatenate([w for w, _ in parts]), np.concatenate([g for _, g in parts])
    seeds = args.train_benchmark_seeds
    report: dict[str, Any] = {
        "run": args.run,
        "command": f"python benchmarks/analysis/goal_probe.py {args.run} --train-episodes {args.train_episodes} "
        f"--test-episodes {args.test_episodes} --steps {args.steps} "
        + (f"--train-benchmark-seeds {' '.join(map(str, seeds))} " if seeds else "")
        + f"--output {args.output}",
        "train_goals": GOALS_PER_SPLIT * len(parts),
        "samples": {"train": len(w_train), "test": len(w_test)},
        "mean_goal": _scores(np.broadcast_to(g_train.mean(axis=0), g_test.shape), g_test),
    }
    for name, take in (("current_token", lambda w: w[:, -1]), ("window", lambda w: w.reshape(len(w), -1))):
        report[name] = probe(take(w_train), g_train, take(w_test), g_test, args.steps)
    report["wall_time_s"] = round(time.perf_counter() - start, 1)
    print(json.dumps({k: v for k, v in report.items() if k != "command"}, indent=2))
    Path(args.output).write_text(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
