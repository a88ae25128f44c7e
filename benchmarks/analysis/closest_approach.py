"""How close a trained MetaWorld run gets to its goals: the smallest ``obj_to_target`` of each task's episode.

``obj_to_target`` is the hand-goal distance for Reach and the object-goal distance for Push and PickPlace.
MetaWorld counts an episode a success when that distance ever falls under the task's threshold (5 cm for
Reach and Push); this tells a near miss from a policy that heads elsewhere. Same tasks, seeds and frozen
normalisation as ``evaluate_meta`` (one trial per task, deterministic). It also reports the distance at the
first step, so that a policy that pushes the object away from its goal shows, and where the end effector and the
object are at the trial's end (one step before it) against the goals: a policy that adapts spreads its final
positions like the goals, one that parks at the usual goal region does not.

``--model`` measures a checkpoint (with the VecNormalize stats saved beside it) instead of the final model.

Usage:
  python benchmarks/analysis/closest_approach.py benchmarks/runs/trmrl/TrMRL-ML1-Reach-v0_0 --n-tasks 20 \\
      --output benchmarks/results/ml1_reach.closest.json
  python benchmarks/analysis/closest_approach.py benchmarks/runs_push_fresh/trmrl/TrMRL-ML1-Push-v0_0 \\
      --model benchmarks/runs_push_fresh/trmrl/TrMRL-ML1-Push-v0_0/checkpoints/rl_model_800000_steps.zip \\
      --output benchmarks/results/ml1_push_fresh.checkpoint_800k.closest.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from sb3_trmrl.evaluation import frozen_normalization, make_eval_vec_env, task_rollout
from sb3_trmrl.training import Run


def closest_approach(
    folder: str, split: str, n_tasks: int, seed: int = 0, model_path: str | None = None
) -> dict[str, list[float]]:
    """
    :param folder: a run folder of a ``TrMRL-ML1-*`` env
    :param split: ``"train"`` or ``"test"``
    :param n_tasks: tasks, spread over the split's goals as in ``evaluate_meta``
    :param seed: env seed (task k gets ``seed + k``)
    :param model_path: the model to measure, with the VecNormalize stats saved beside it (default: the final model)
    :return: per task, the distance to the goal (m) at the first step and its smallest value, whether the trial
        succeeded, and at the step before the trial's last (the last state the env still holds): the distance,
        the end-effector position, the object's position and the goal
    """
    run = Run.from_folder(folder)
    model = run.load_model(model_path, device="cpu")
    tasks_env = make_eval_vec_env(run.env_id, n_tasks, 1, split, run.eval_env_kwargs(), run.wrapper_class())
    stats = run.normalization(model_path)
    vec_env = frozen_normalization(stats, tasks_env) if stats is not None else tasks_env
    first = np.full(n_tasks, np.nan)
    closest = np.full(n_tasks, np.inf)
    final = np.zeros(n_tasks)
    success = np.zeros(n_tasks, dtype=bool)
    final_hand, final_object, goals = np.zeros((n_tasks, 3)), np.zeros((n_tasks, 3)), np.zeros((n_tasks, 3))
    for _, _, dones, infos, active in task_rollout(model, vec_env, seed):
        for k in np.flatnonzero(active):
            distance = float(infos[k]["obj_to_target"])
            if np.isnan(first[k]):
                first[k] = distance
            closest[k] = min(closest[k], distance)
            success[k] |= bool(infos[k].get("success", 0.0) >= 1.0)
            if not dones[k]:  # once done, DummyVecEnv has reset the env: keep the state of the step before
                metaworld_env = tasks_env.envs[k].unwrapped  # a MetaWorldML1Env
                final_hand[k], goals[k] = metaworld_env.hand_position, metaworld_env.goal_position  # type: ignore[attr-defined]
                final_object[k] = metaworld_env.object_position  # type: ignore[attr-defined]
                final[k] = distance
    vec_env.close()
    return {
        "first_m": first.tolist(),
        "closest_m": closest.tolist(),
        "final_m": final.tolist(),
        "success": success.astype(float).tolist(),
        "final_hand": final_hand.tolist(),
        "final_object": final_object.tolist(),
        "final_hand_to_object_m": np.linalg.norm(final_hand - final_object, axis=1).tolist(),
        "goal": goals.tolist(),
    }


def has_fresh_train_goals(run: Run) -> bool:
    """Whether a run meta-trained on fresh goals: its env kwargs or its id's registered ones say so."""
    return run.env_kwargs_in_effect().get("train_goals") == "fresh"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", help="run folder")
    parser.add_argument("--n-tasks", type=int, default=20)
    parser.add_argument("--model", help="a checkpoint or other model of the run (default: its final model.zip)")
    parser.add_argument("--output", required=True)
    args = parser.parse_args()
    model = ["--model", args.model] if args.model is not None else []
    report: dict[str, object] = {
        "run": args.run,
        **({"model": args.model} if args.model is not None else {}),
        "command": "python benchmarks/analysis/closest_approach.py "
        + " ".join([args.run, "--n-tasks", str(args.n_tasks), *model, "--output", args.output]),
    }
    fresh = has_fresh_train_goals(Run.from_folder(args.run))
    for split in ("test",) if fresh else ("train", "test"):  # fresh train goals: no fixed list to spread tasks over
        result = closest_approach(args.run, split, args.n_tasks, model_path=args.model)
        closest = np.array(result["closest_m"])
        goals = np.array(result["goal"])
        summary = {
            **result,
            "median_closest_m": float(np.median(closest)),
            "quartiles_closest_m": [float(q) for q in np.quantile(closest, [0.25, 0.75])],
            "median_first_m": float(np.median(result["first_m"])),
            "median_final_m": float(np.median(result["final_m"])),
            "median_final_hand_to_object_m": float(np.median(result["final_hand_to_object_m"])),
            "success_rate": float(np.mean(result["success"])),
            "final_hand_std_m": np.std(result["final_hand"], axis=0).tolist(),
            "final_object_std_m": np.std(result["final_object"], axis=0).tolist(),
            "goal_std_m": goals.std(axis=0).tolist(),
            "median_goal_to_mean_goal_m": float(np.median(np.linalg.norm(goals - goals.mean(axis=0), axis=1))),
        }
        report[split] = summary
        print(
            f"{split}: success {np.mean(result['success']):.2f}, distance at the first step median "
            f"{summary['median_first_m']:.3f} m, closest approach median {np.median(closest):.3f} m, "
            f"quartiles {np.quantile(closest, 0.25):.3f}-{np.quantile(closest, 0.75):.3f} m; final distance median "
            f"{summary['median_final_m']:.3f} m (hand to object "
            f"{summary['median_final_hand_to_object_m']:.3f} m), goals to their mean "
            f"{summary['median_goal_to_mean_goal_m']:.3f} m; std per axis of the final hand "
            f"{np.round(summary['final_hand_std_m'], 3)} m, of the final object "
            f"{np.round(summary['final_object_std_m'], 3)} m, of the goals {np.round(summary['goal_std_m'], 3)} m"
        )
    Path(args.output).write_text(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
