"""The README's meta-test on a run's checkpoints: how the full 20-task result moves from checkpoint to checkpoint.

The meta-test during training (``MetaEvalCallback``) uses 5 tasks × 2 episodes to stay cheap; this runs the full
protocol (``evaluate_meta``: 20 held-out tasks × 6 episodes, deterministic, seed 0 by default) on each
``checkpoints/rl_model_{steps}_steps.zip`` of a run, with the checkpoint's own VecNormalize stats and the run's
env kwargs, so that a single checkpoint's number can be read against its neighbours'. Writes one JSON and, for two
checkpoints or more, a PNG (episode-1 success, or return for envs without success, against steps).

``--split train`` runs the same protocol on training-distribution tasks instead (for a fresh-goal ML1 run, goals
drawn fresh from the train distribution, never the held-out ones): a validation curve to select a checkpoint by
without looking at the held-out tasks.

Usage:
  python benchmarks/analysis/checkpoint_curve.py benchmarks/runs_fresh_n20/trmrl/TrMRL-ML1-Reach-v0_0 \\
      --from-steps 1000000 --output benchmarks/results/ml1_reach_fresh_n20.checkpoints.json
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from pathlib import Path
from typing import Any

from sb3_trmrl.evaluation import evaluate_meta
from sb3_trmrl.plots import pyplot, set_env_steps_axis
from sb3_trmrl.training import Run
from sb3_trmrl.utils import SPLITS


def checkpoints(folder: Path, from_steps: int = 0, to_steps: int | None = None) -> list[tuple[int, Path]]:
    """
    The run's checkpoints, by step count.

    :param folder: a run folder
    :param from_steps: the first step count to include
    :param to_steps: the last step count to include (default: all)
    :return: ``(steps, path)`` pairs in step order
    :raises SystemExit: if no checkpoint is in that range
    """
    found = []
    for path in (folder / "checkpoints").glob("rl_model_*_steps.zip"):
        match = re.fullmatch(r"rl_model_(\d+)_steps\.zip", path.name)
        if match and from_steps <= int(match.group(1)) <= (to_steps if to_steps is not None else sys.maxsize):
            found.append((int(match.group(1)), path))
    if not found:
        upto = f" to {to_steps}" if to_steps is not None else " on"
        raise SystemExit(f"No checkpoint of {folder} from {from_steps} steps{upto}")
    return sorted(found)


def evaluate_checkpoints(
    folder: Path, steps_and_paths: list[tuple[int, Path]], n_tasks: int, n_episodes: int, seed: int, split: str = "test"
) -> list[dict[str, Any]]:
    """
    :param folder: the run folder
    :param steps_and_paths: the checkpoints to evaluate (:func:`checkpoints`)
    :param n_tasks: tasks of the split
    :param n_episodes: sequential episodes per task
    :param seed: the meta-test's seed
    :param split: ``"test"`` (held-out tasks) or ``"train"`` (validation on the training distribution)
    :return: per checkpoint, its steps, per-episode returns and successes, and the evaluation's wall time
    """
    run = Run.from_folder(folder)
    rows = []
    for steps, path in steps_and_paths:
        start = time.perf_counter()
        spec = run.meta_test_spec(path, n_tasks=n_tasks, n_episodes=n_episodes, split=split, seed=seed)
        result = evaluate_meta(run.load_model(path, device="cpu"), spec)
        row = {
            "steps": steps,
            "returns_per_episode": result.returns_per_episode,
            "success_per_episode": result.success_per_episode,
            "wall_time_s": round(time.perf_counter() - start, 1),
        }
        success = "" if result.success_per_episode is None else f", success {result.success_per_episode[0]:.2f}"
        print(f"{steps:>9} steps: episode 1 return {result.returns_per_episode[0]:.1f}{success}", flush=True)
        rows.append(row)
    return rows


def plot(rows: list[dict[str, Any]], output: Path, title: str, split: str = "test") -> None:
    """Episode-1 success (or return, for envs without success) against steps."""
    plt = pyplot()

    has_success = all(row["success_per_episode"] is not None for row in rows)
    values = [row["success_per_episode"][0] if has_success else row["returns_per_episode"][0] for row in rows]
    figure, axes = plt.subplots(figsize=(6, 3.5))
    axes.plot([row["steps"] for row in rows], values, marker="o")
    set_env_steps_axis(axes)
    which = "held-out" if split == "test" else "train-split"
    axes.set_ylabel(f"{which} success, episode 1" if has_success else f"{which} return, episode 1")
    if has_success:
        axes.set_ylim(-0.02, 1.02)
    axes.set_title(title, fontsize=9)
    axes.grid(alpha=0.3)
    figure.tight_layout()
    figure.savefig(output, dpi=120)
    plt.close(figure)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("folder", type=Path, help="a run folder with checkpoints/")
    parser.add_argument("--from-steps", type=int, default=0)
    parser.add_argument("--to-steps", type=int, default=None)
    parser.add_argument("--n-tasks", type=int, default=20)
    parser.add_argument("--n-episodes", type=int, default=6)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--split", choices=SPLITS, default="test", help="train: a validation curve")
    parser.add_argument("--output", type=Path, required=True, help="a .json file; the plot goes next to it as .png")
    args = parser.parse_args()
    run = Run.from_folder(args.folder)
    rows = evaluate_checkpoints(
        args.folder,
        checkpoints(args.folder, args.from_steps, args.to_steps),
        args.n_tasks,
        args.n_episodes,
        args.seed,
        args.split,
    )
    report = {
        "run": str(args.folder),
        "env_id": run.env_id,
        "env_kwargs": run.eval_env_kwargs(),
        "split": args.split,
        "protocol": f"{args.n_tasks} {'held-out' if args.split == 'test' else 'train-split'} tasks x {args.n_episodes}"
        " sequential episodes, deterministic actions, "
        f"frozen parameters, seed {args.seed}; each checkpoint with its own VecNormalize stats",
        "command": "python " + " ".join(sys.argv),
        "checkpoints": rows,
    }
    args.output.write_text(json.dumps(report, indent=2) + "\n")
    if len(rows) < 2:  # one point is no curve
        print(f"Wrote {args.output}")
        return
    plot(
        rows,
        args.output.with_suffix(".png"),
        f"{run.env_id} {run.eval_env_kwargs()}, {run.method} seed {run.seed}",
        args.split,
    )
    print(f"Wrote {args.output} and {args.output.with_suffix('.png')}")


if __name__ == "__main__":
    main()
