"""Are a trial's later episodes worse than its first? Paired differences over many meta-test trials.

The meta-test (``evaluate_meta``: 20 held-out tasks x 6 sequential episodes) reports one mean return per
episode index. With 20 tasks those means differ by a few tens between episode indices even for a policy whose
episodes are alike in distribution (a short window cleared at every episode start): each episode starts from
its own random initial state, and returns spread by ±60-130 across tasks on HalfCheetahVel. This script
repeats the meta-test with several evaluation seeds (new initial states, the same held-out tasks) and reports,
per episode index k, the mean of return(k) - return(1) with a 95 % interval. The trials of one task are not
independent (the same task in every seed), so the unit is the task: each task's difference is averaged over
the seeds, and the interval is Student's t over those per-task means (n_tasks - 1 degrees of freedom), a
statement about held-out tasks drawn like these. The interval's lower end is how much worse episode k could
be; "no worse than episode 1" within a margin δ needs that end above -δ (an upper end >= 0 alone is only
absence of evidence).

Usage:
  python benchmarks/analysis/episode_differences.py benchmarks/runs_hcv_envs20/trmrl/TrMRL-HalfCheetahVel-v0_3 \\
      --eval-seeds 5 --output benchmarks/results/halfcheetahvel_envs20.episode_differences.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from sb3_trmrl.evaluation import evaluate_meta
from sb3_trmrl.plots import pyplot, save_with_side_legend
from sb3_trmrl.training import Run

#: evaluation seed s uses env seeds ``s * SEED_STRIDE + k`` (task k): no two trials share an env seed
SEED_STRIDE = 1000


def episode_differences(returns: np.ndarray) -> dict[str, Any]:
    """
    >>> out = episode_differences(np.array([[[0.0, 1.0, -1.0], [2.0, 3.0, 1.0]]]))
    >>> out["mean"], out["ci_low"][0] == out["ci_high"][0] == 1.0, out["n_tasks"]
    ([1.0, -1.0], True, 2)

    :param returns: ``(n_eval_seeds, n_tasks, n_episodes)`` returns of every (evaluation seed, task) trial
    :return: per episode index k >= 2, the mean over tasks of return(k) - return(1) (each task's averaged over
        the seeds), its standard error over tasks and the ends of the 95 % Student-t interval
    """
    from scipy import stats

    if returns.ndim != 3 or returns.shape[1] < 2 or returns.shape[2] < 2:
        raise ValueError(f"Need (seeds, >= 2 tasks, >= 2 episodes) returns, got shape {returns.shape}")
    per_task = (returns[:, :, 1:] - returns[:, :, :1]).mean(axis=0)  # (n_tasks, n_episodes - 1)
    n_tasks = len(per_task)
    mean = per_task.mean(axis=0)
    stderr = per_task.std(axis=0, ddof=1) / np.sqrt(n_tasks)
    quantile = float(stats.t.ppf(0.975, n_tasks - 1))
    return {
        "n_tasks": n_tasks,
        "n_eval_seeds": int(returns.shape[0]),
        "mean": mean.tolist(),
        "stderr": stderr.tolist(),
        "ci_low": (mean - quantile * stderr).tolist(),
        "ci_high": (mean + quantile * stderr).tolist(),
    }


def run_differences(folder: Path, n_tasks: int, eval_seeds: int) -> dict[str, Any]:
    """
    :param folder: a finished run folder (any method)
    :param n_tasks: held-out tasks per meta-test (at most :data:`SEED_STRIDE`)
    :param eval_seeds: meta-tests, with evaluation seeds ``0, SEED_STRIDE, 2 * SEED_STRIDE, ...``
    :return: the run's per-trial returns, per-seed episode means and the paired differences
    """
    if not 1 <= n_tasks <= SEED_STRIDE:
        raise ValueError(f"n_tasks must be in [1, {SEED_STRIDE}] (else two trials share an env seed), got {n_tasks}")
    run = Run.from_folder(folder)
    model = run.load_model(device="cpu")
    trials: list[list[list[float]]] = []
    for index in range(eval_seeds):
        result = evaluate_meta(model, run.meta_test_spec(n_tasks=n_tasks, seed=index * SEED_STRIDE))
        trials.append([task["returns"] for task in result.per_task])
    returns = np.array(trials, dtype=np.float64)
    return {
        "run": str(folder),
        "env_id": run.env_id,
        "method": run.method,
        "seed": run.seed,
        "label": f"{run.method} seed {run.seed} ({Path(folder).resolve().parent.parent.name})",
        "eval_seeds": [index * SEED_STRIDE for index in range(eval_seeds)],
        "returns": returns.tolist(),
        "returns_per_episode_by_eval_seed": returns.mean(axis=1).tolist(),
        "returns_per_episode": returns.mean(axis=(0, 1)).tolist(),
        "differences_from_episode_1": episode_differences(returns),
    }


def plot(results: list[dict[str, Any]], output: Path, title: str) -> None:
    """Mean return(k) - return(1) per episode index k with its 95 % interval, one line per run."""
    plt = pyplot()

    figure, axes = plt.subplots(figsize=(8.5, 4.5))
    axes.axhline(0.0, color="black", linewidth=1)
    for shift, result in enumerate(results):
        diff = result["differences_from_episode_1"]
        episodes = np.arange(2, len(diff["mean"]) + 2) + 0.06 * (shift - (len(results) - 1) / 2)
        mean = np.array(diff["mean"])
        error = [mean - np.array(diff["ci_low"]), np.array(diff["ci_high"]) - mean]
        axes.errorbar(episodes, mean, yerr=error, marker="o", capsize=3, label=result["label"])
    axes.set_xlabel("episode k in trial")
    axes.set_ylabel("return(k) - return(1), mean, 95 % interval over tasks")
    save_with_side_legend(figure, axes, output, title)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path, help="finished run folders")
    parser.add_argument("--n-tasks", type=int, default=20)
    parser.add_argument("--eval-seeds", type=int, default=5, help="meta-tests per run, each with new initial states")
    parser.add_argument("--output", type=Path, required=True, help="a .json; the plot goes next to it as .png")
    args = parser.parse_args()
    if args.eval_seeds < 1:
        raise SystemExit(f"--eval-seeds must be >= 1, got {args.eval_seeds}")
    results = []
    for folder in args.runs:
        result = run_differences(folder, args.n_tasks, args.eval_seeds)
        diff = result["differences_from_episode_1"]
        intervals = ", ".join(
            f"ep{k + 2} {m:+.1f} [{lo:+.1f}, {hi:+.1f}]"
            for k, (m, lo, hi) in enumerate(zip(diff["mean"], diff["ci_low"], diff["ci_high"], strict=True))
        )
        print(f"{result['label']}: {intervals}", flush=True)
        results.append(result)
    n_trials = args.eval_seeds * args.n_tasks
    report = {
        "protocol": f"{args.n_tasks} held-out tasks x 6 episodes, deterministic, frozen parameters, evaluation seeds "
        f"{results[0]['eval_seeds']} ({n_trials} trials per run); return(k) - return(1) averaged per task over the "
        f"seeds, 95 % Student-t interval over the {args.n_tasks} tasks",
        "command": "python " + " ".join(sys.argv),
        "runs": results,
    }
    args.output.write_text(json.dumps(report, indent=2) + "\n")
    env_ids = sorted({result["env_id"] for result in results})
    title = f"{', '.join(env_ids)}: later episodes against episode 1, {n_trials} trials per run"
    plot(results, args.output.with_suffix(".png"), title)
    print(f"Wrote {args.output} and {args.output.with_suffix('.png')}")


if __name__ == "__main__":
    main()
