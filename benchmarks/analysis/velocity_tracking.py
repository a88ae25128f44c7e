"""How fast a trained HalfCheetahVel run actually runs on each held-out goal velocity.

The meta-test return mixes two abilities: inferring the goal velocity v* (adaptation) and running at it
(locomotion). This separates them: on the meta-test's held-out tasks (same tasks, seeds and frozen
normalisation as ``evaluate_meta``; one episode each, deterministic) it records the cheetah's forward velocity
and reports, per task, v* and the mean velocity over the episode's steps 51-200 (after the run-up). A policy
that infers v* but cannot run fast follows v* with a slope under 1 and levels off at its top speed.

Usage:
  python benchmarks/analysis/velocity_tracking.py benchmarks/runs/trmrl/TrMRL-HalfCheetahVel-v0_{0,1,2,3} \\
      benchmarks/runs/rl2/TrMRL-HalfCheetahVel-v0_{0,1} --output benchmarks/results/halfcheetahvel.velocity.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from sb3_trmrl.arguments import key_values
from sb3_trmrl.evaluation import frozen_normalization, task_rollout, tasks_vec_env
from sb3_trmrl.plots import pyplot, save_with_side_legend
from sb3_trmrl.training import Run

#: Steps of an episode before the velocity counts (the cheetah accelerates from rest).
RUN_UP = 50


def velocity_tracking(folder: Path, n_tasks: int, env_kwargs: dict[str, Any], seed: int = 0) -> dict[str, Any]:
    """
    :param folder: a finished ``TrMRL-HalfCheetahVel-v0`` run folder (any method)
    :param n_tasks: held-out tasks, spread over the test split as in ``evaluate_meta``
    :param env_kwargs: env kwargs on top of the run's own (e.g. ``velocity_range=(3, 4)`` for OOD)
    :param seed: env seed (task k gets ``seed + k``)
    :return: per task the goal velocity and the mean velocity after the run-up, and their summary: the
        least-squares slope and intercept of velocity on v*, the mean absolute error and the top speed
    """
    run = Run.from_folder(folder)
    spec = run.meta_test_spec(n_tasks=n_tasks, n_episodes=1)
    tasks_env = tasks_vec_env(spec.replace(env_kwargs={**spec.env_kwargs, **env_kwargs}))
    vec_env = frozen_normalization(spec.normalization, tasks_env) if spec.normalization is not None else tasks_env
    goals = np.zeros(n_tasks)
    velocities: list[list[float]] = [[] for _ in range(n_tasks)]
    for _, _, _, infos, active in task_rollout(run.load_model(device="cpu"), vec_env, seed):
        for k in np.flatnonzero(active):
            goals[k] = float(infos[k]["task"]["goal_velocity"])
            velocities[k].append(float(infos[k]["x_velocity"]))
    vec_env.close()
    mean_velocity = np.array([np.mean(v[RUN_UP:]) for v in velocities])
    slope, intercept = np.polyfit(goals, mean_velocity, 1)
    return {
        "run": str(folder),
        "method": run.method,
        "seed": run.seed,
        "label": f"{run.method} seed {run.seed} ({Path(folder).resolve().parent.parent.name})",
        "goal_velocity": goals.tolist(),
        "mean_velocity": mean_velocity.tolist(),
        "slope": float(slope),
        "intercept": float(intercept),
        "mean_abs_error": float(np.mean(np.abs(mean_velocity - goals))),
        "top_speed": float(mean_velocity.max()),
    }


def plot(results: list[dict[str, Any]], output: Path, title: str) -> None:
    """Mean velocity against goal velocity, one colour per method, the identity line as perfect tracking."""
    plt = pyplot()

    methods = list(dict.fromkeys(result["method"] for result in results))
    figure, axes = plt.subplots(figsize=(8.5, 4.5))
    low = min(min(result["goal_velocity"]) for result in results)
    high = max(max(result["goal_velocity"]) for result in results)
    axes.plot([low, high], [low, high], color="black", linewidth=1, label="v = v* (perfect tracking)")
    markers = "osd^v<>"
    for result in results:
        color = f"C{methods.index(result['method'])}"
        marker = markers[result["seed"] % len(markers)]
        label = f"{result['label']}, slope {result['slope']:.2f}"
        axes.scatter(result["goal_velocity"], result["mean_velocity"], color=color, marker=marker, s=18, label=label)
    axes.set_xlabel("goal velocity v* (held-out task)")
    axes.set_ylabel(f"mean velocity, steps {RUN_UP + 1}-200")
    save_with_side_legend(figure, axes, output, title)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path, help="finished TrMRL-HalfCheetahVel-v0 run folders")
    parser.add_argument("--n-tasks", type=int, default=20)
    parser.add_argument("--env-kwargs", nargs="*", default=[], help="key:value, e.g. velocity_range:(3,4) for OOD")
    parser.add_argument("--output", type=Path, required=True, help="a .json; the plot goes next to it as .png")
    args = parser.parse_args()
    try:
        env_kwargs = key_values(args.env_kwargs, strings=False)
    except ValueError as error:
        raise SystemExit(f"velocity_tracking.py: error: {error}") from None
    results = []
    for folder in args.runs:
        if Run.from_folder(folder).env_id != "TrMRL-HalfCheetahVel-v0":
            raise SystemExit(f"{folder} is not a TrMRL-HalfCheetahVel-v0 run")
        result = velocity_tracking(folder, args.n_tasks, env_kwargs)
        print(
            f"{result['label']}: slope {result['slope']:.2f}, intercept {result['intercept']:.2f}, "
            f"mean |v - v*| {result['mean_abs_error']:.2f}, top speed {result['top_speed']:.2f}",
            flush=True,
        )
        results.append(result)
    report = {
        "env_kwargs": env_kwargs,
        "protocol": f"{args.n_tasks} held-out tasks, one episode each, deterministic actions, seed 0; velocity "
        f"averaged over steps {RUN_UP + 1}-200",
        "command": "python " + " ".join(sys.argv),
        "runs": results,
    }
    args.output.write_text(json.dumps(report, indent=2) + "\n")
    title = f"TrMRL-HalfCheetahVel-v0 {env_kwargs or ''}: velocity reached on held-out goal velocities"
    plot(results, args.output.with_suffix(".png"), title)
    print(f"Wrote {args.output} and {args.output.with_suffix('.png')}")


if __name__ == "__main__":
    main()
