"""Learning benchmark: TrMRL vs memoryless MLP vs oracle vs RL² on one env, same budget and protocol.

Each run is a point (``sb3_trmrl.points``), trained as the ablation grid trains its points, in
``<runs-folder>/<method>/<env_id>_<seed>_<digest>``, the digest naming its settings (budget, ``--env-kwargs`` and
``--params`` included): a finished run is skipped, an interrupted one continues from its latest checkpoint, so the job
can be stopped and restarted across sessions, and runs of two variants never share a folder; each finished run's
meta-test is cached in its folder (``benchmark_eval/``, keyed on the model file and the package's source). Results
(JSON + PNG plots) go to ``benchmarks/results/``; runs (checkpoints, logs) to ``benchmarks/runs/`` (not committed).

Usage:
  python benchmarks/learning.py TrMRL-HalfCheetahVel-v0 --budget 2000000 --runs trmrl:0,1,2 mlp:0,1,2 oracle:0,1,2 rl2:0 \\
      --ood "velocity_range:(3,4)" --output benchmarks/results/halfcheetahvel.json

A variant of the envs (``--env-kwargs``, for training and meta-test alike):
  python benchmarks/learning.py TrMRL-ML1-Reach-v0 --budget 2000000 --runs trmrl:0 mlp:0 \\
      --env-kwargs "train_goals:'fresh'" episodes_per_trial:1 --runs-folder benchmarks/runs_fresh \\
      --output benchmarks/results/ml1_reach_fresh.json

A variant of the hyper-parameters (``--params``, replacing the config entry's in every listed run):
  python benchmarks/learning.py TrMRL-HalfCheetahVel-v0 --budget 2000000 --runs trmrl:3 \\
      --params "policy_kwargs:dict(preset='cpu', init_std=0.5, value_function='shared')" \\
      --runs-folder benchmarks/runs_shared_vf --output benchmarks/results/halfcheetahvel_shared_vf.json

A time limit (``--max-time 2.5h``, for a session or a batch job) stops training at the first policy update after
it, with a checkpoint there; the command then writes no results and exits with status 75 (``EX_TEMPFAIL``: run it
again to resume), e.g. ``until python benchmarks/learning.py ... --max-time 3h; [ $? -ne 75 ]; do :; done`` in a
job script.

Checkpoint selection without the held-out tasks (``--validation-tasks N``): the runs meta-evaluate every
``budget / 20`` steps on N training-distribution tasks (``MetaEvalCallback`` on the train split, which keeps
``best/``), and the report gets a second row per method, ``<method>_best``: that ``best/`` model under the same
held-out protocol, with the step it was picked at and the validation curve. Without the option the runs monitor
5 held-out tasks x 2 episodes, and their ``best/`` (picked on held-out tasks) is never reported:
  python benchmarks/learning.py TrMRL-ML1-Reach-Fresh-v0 --budget 2000000 --runs trmrl:3,4 --validation-tasks 50 \\
      --runs-folder benchmarks/runs_reach_fresh_val --output benchmarks/results/ml1_reach_fresh_validated.json
"""

from __future__ import annotations

import argparse
import csv
import functools
import hashlib
import json
import platform
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

import sb3_trmrl
from sb3_trmrl import ENV_IDS
from sb3_trmrl.arguments import duration, key_values
from sb3_trmrl.evaluation import (
    META_EVAL_LOG,
    META_TEST_PROTOCOLS,
    MetaEvalResult,
    evaluate_meta,
    meta_eval_rank,
    read_meta_eval_log,
)
from sb3_trmrl.meta_tests import MetaTestSpec
from sb3_trmrl.metaworld_evaluation import evaluate_metaworld, metaworld_benchmark
from sb3_trmrl.plots import plot_adaptation, plot_learning_curve, plot_online_reward, plot_working_memory_pca, task_scalar
from sb3_trmrl.points import Point, train_point
from sb3_trmrl.run_folders import RunFolder, saved_model_steps
from sb3_trmrl.training import Run

#: the default run folder (``--runs-folder``)
RUNS = Path("benchmarks/runs")


def _point(args: argparse.Namespace, method: str, seed: int, env_kwargs: dict[str, Any], params: dict[str, Any]) -> Point:
    """The run of ``method:seed`` under the command's budget, ``--env-kwargs`` and ``--params``."""
    return Point(args.env_id, method, seed, args.budget, params=params, env_kwargs=env_kwargs)


def _folder(args: argparse.Namespace, method: str, seed: int, env_kwargs: dict[str, Any], params: dict[str, Any]) -> Path:
    """The run folder of ``method:seed``: ``<runs-folder>/<method>/<env_id>_<seed>_<digest of its settings>``."""
    return _point(args, method, seed, env_kwargs, params).folder(args.runs_folder).path


def _finished(folder: Path, budget: int) -> bool:
    """Whether the run in ``folder`` has trained to ``budget`` steps (its final model's own step count)."""
    return RunFolder(folder).is_finished(budget)


#: sb3_trmrl modules that cannot change a meta-test result, left out of the cache key (any other module,
#: including a new one, is in it)
EVALUATION_INDEPENDENT = frozenset({"__main__.py", "cli.py", "plots.py", "video.py", "zoo.py"})


@functools.cache
def _package_hash() -> str:
    """
    A digest of sb3_trmrl's source (the code imported by this process) minus :data:`EVALUATION_INDEPENDENT`,
    so that cached evaluations die with any change to the code that produced them.
    """
    digest = hashlib.sha1()
    root = Path(sb3_trmrl.__file__).parent
    for path in sorted(root.rglob("*.py")):
        if path.relative_to(root).as_posix() not in EVALUATION_INDEPENDENT:
            digest.update(path.read_bytes())
    return digest.hexdigest()


#: the model ``MetaEvalCallback`` keeps, relative to the run folder
BEST_MODEL = Path("best") / "best_model.zip"


def _cache_file(folder: Path, parts: list[Any], model: Path | None = None) -> tuple[str, Path]:
    """
    The cache key of an evaluation of one of ``folder``'s models (``parts`` + the model file + the code) and its
    file; ``model`` is the final ``model.zip`` by default, else a path relative to ``folder`` (e.g. :data:`BEST_MODEL`).
    """
    stat = (folder / (model or "model.zip")).stat()
    named = [] if model is None else [model.as_posix()]  # the final model's keys predate the option: unchanged
    key = json.dumps([*parts, *named, stat.st_mtime_ns, stat.st_size, _package_hash()])
    return key, folder / "benchmark_eval" / f"{hashlib.sha1(key.encode()).hexdigest()[:16]}.json"


def _evaluate(
    folder: Path,
    env_id: str,
    env_kwargs: dict[str, Any] | None,
    features: bool,
    model: Path | None = None,
    protocol: str = "paper",
) -> MetaEvalResult:
    """
    The meta-test of a finished run, cached in the run folder: a re-run of the benchmark (another seed added)
    re-evaluates only the models (``model.zip``, ``best/``) that changed since (same protocol, same seed, same numbers).
    Any change to the package's code invalidates the cache.

    :param model: the run's model to evaluate, relative to ``folder`` (default: the final ``model.zip``), with
        the VecNormalize stats saved beside it
    :param protocol: a :data:`~sb3_trmrl.evaluation.META_TEST_PROTOCOLS` name (default: the paper's 20 x 6 test)
    """
    run = Run.from_folder(folder)
    parts = [env_id, repr(sorted((env_kwargs or {}).items())), features]
    # the paper test's keys predate the option: unchanged; another protocol's name its settings too
    named = [] if protocol == "paper" else [protocol, META_TEST_PROTOCOLS[protocol].kwargs()]
    key, cache = _cache_file(folder, [*parts, *named], model)
    if cache.exists():
        saved = json.loads(cache.read_text())
        result = MetaEvalResult.from_dict(saved["result"])
        if features:
            arrays = np.load(cache.with_suffix(".npz"))
            result.features, result.feature_tasks = arrays["features"], arrays["feature_tasks"]
        return result
    path = folder / model if model is not None else None
    spec = run.meta_test_spec(path, env_id=env_id, protocol=protocol)
    spec = spec.replace(env_kwargs={**spec.env_kwargs, **(env_kwargs or {})})
    result = evaluate_meta(run.load_model(path, device="cpu"), spec, record_features=features)
    cache.parent.mkdir(exist_ok=True)
    if features and result.features is not None and result.feature_tasks is not None:
        np.savez(cache.with_suffix(".npz"), features=result.features, feature_tasks=result.feature_tasks)
    cache.write_text(json.dumps({"key": key, "result": result.to_dict()}))
    return result


def is_metaworld(env_id: str) -> bool:
    """Whether ``env_id`` is a MetaWorld meta-task (``TrMRL-ML1-*``, ``TrMRL-ML45-v0``), by its registered env class."""
    return ENV_IDS.get(env_id, ("", {}))[0].startswith("sb3_trmrl.envs.metaworld:")


def _add_paper_metaworld_success(entry: dict[str, Any], folder: Path, env_id: str, model: Path | None = None) -> None:
    """
    On a MetaWorld env, add to a report row the success of the official code's MetaWorld meta-test
    (``META_TEST_PROTOCOLS["paper_metaworld"]``: 10 held-out tasks, 10 exploration then 10 evaluation episodes,
    sampled actions), the protocol under which the paper reports MetaWorld success: ``paper_metaworld_success``
    (over the evaluation episodes) and ``paper_metaworld_success_per_episode`` (all 20 episode indices).

    :param entry: the report row, added to in place
    :param folder: the run folder
    :param env_id: the env of the meta-test
    :param model: as in :func:`_evaluate`
    """
    if not is_metaworld(env_id):
        return
    result = _evaluate(folder, env_id, None, features=False, model=model, protocol="paper_metaworld")
    entry.setdefault("paper_metaworld_success", []).append(result.evaluation_success())
    entry.setdefault("paper_metaworld_success_per_episode", []).append(result.success_per_episode)


def _metaworld_name(env_id: str, run: Run) -> str | None:
    """
    MetaWorld's own name for the benchmark of a ``TrMRL-ML1-*`` / ``TrMRL-ML45-v0`` run, or ``None`` when
    MetaWorld's evaluator does not apply: another env, or a model that does not read TrMRL windows with the
    window cleared per episode (the baselines' wrapped observations, RL²'s recurrent state, ``memory="trial"``),
    which ``MetaWorldAgent`` cannot drive.
    """
    if not is_metaworld(env_id):
        return None
    if run.wrapper_class() is not None or run.algo != "ppo" or run.eval_env_kwargs().get("memory", "episode") != "episode":
        return None
    return metaworld_benchmark(MetaTestSpec(env_id, env_kwargs=run.eval_env_kwargs()))[0]


def _evaluate_metaworld(folder: Path, env_id: str, model: Path | None = None) -> dict[str, Any] | None:
    """
    MetaWorld's own evaluator (``metaworld.evaluation``, 50 episodes per held-out task class) on a finished
    ML1/ML45 run, cached like :func:`_evaluate`; ``None`` for the other envs.

    :param model: as in :func:`_evaluate`
    """
    run = Run.from_folder(folder)
    name = _metaworld_name(env_id, run)
    if name is None:
        return None
    key, cache = _cache_file(folder, ["metaworld.evaluation", name], model)
    if cache.exists():
        return dict(json.loads(cache.read_text())["result"])
    path = folder / model if model is not None else None
    loaded = run.load_model(path, device="cpu")
    result = evaluate_metaworld(loaded, run.meta_test_spec(path, env_id=env_id), num_episodes=50)
    summary = {"name": name, "num_episodes": 50, "mean_success_rate": float(result["mean_success_rate"])}
    summary["mean_return"] = float(result["mean_return"])
    cache.parent.mkdir(exist_ok=True)
    cache.write_text(json.dumps({"key": key, "result": summary}))
    return summary


def mean_online_curves(by_method: dict[str, list[dict[str, Any]]], n_episodes_shown: int = 2) -> dict[str, dict[str, Any]]:
    """
    The online-adaptation curves averaged over each method's seeds and cut to the first
    ``n_episodes_shown / n_episodes`` of the trial (the first episodes, exactly so when no episode ends early),
    so that the plot stays readable. Curves of different lengths are padded with NaN (no task running).
    """
    merged = {}
    for method, results in by_method.items():
        curves = [np.array([np.nan if v is None else v for v in r["reward_per_step"]], dtype=np.float64) for r in results]
        shown = max(
            -(-len(curve) * min(n_episodes_shown, r["n_episodes"]) // r["n_episodes"])
            for curve, r in zip(curves, results, strict=True)
        )
        padded = np.full((len(curves), max(len(c) for c in curves)), np.nan)
        for row, curve in zip(padded, curves, strict=True):
            row[: len(curve)] = curve
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN steps stay NaN
            mean = np.nanmean(padded, axis=0)[:shown]
        label = f"{method} (mean of {len(curves)} seed{'s' if len(curves) > 1 else ''})"
        merged[label] = {"reward_per_step": [None if np.isnan(v) else float(v) for v in mean]}
    return merged


def _mean_adaptation(by_method: dict[str, list[dict[str, Any]]]) -> dict[str, dict[str, Any]]:
    """
    The per-episode-index returns (and success) of each method, pooled over its seeds' held-out tasks: the
    mean over every (seed, task) trial and, as error bars, their standard deviation ("std over trials"), so
    that the plot shows one line per method and every bar means the same thing.
    """
    merged = {}
    for method, results in by_method.items():
        returns = np.array([task["returns"] for r in results for task in r["per_task"]], dtype=np.float64)
        successes = [task["successes"] for r in results for task in r["per_task"]]
        has_success = all(s is not None for s in successes)
        n_seeds = len(results)
        merged[f"{method} ({n_seeds} seed{'s' if n_seeds > 1 else ''} x {len(returns) // n_seeds} tasks)"] = {
            "n_episodes": results[0]["n_episodes"],
            "returns_per_episode": returns.mean(axis=0).tolist(),
            "returns_std_per_episode": returns.std(axis=0).tolist(),
            "success_per_episode": np.mean(successes, axis=0).tolist() if has_success else None,
        }
    return merged


#: how ``MetaEvalCallback`` keeps ``best/`` (:func:`~sb3_trmrl.evaluation.meta_eval_rank`), and how it did before
RANK_RULE = "the first of the models with the highest score, then mean return"
FORMER_RANK_RULE = "the first of the models with the highest score (MetaEvalCallback before ties went by the return)"


def _selection(folder: Path) -> dict[str, Any] | None:
    """
    How the run's ``best/`` model was picked, if it was picked without the held-out tasks: every meta-evaluation
    in ``meta_eval.jsonl`` ran on the train split (``--validation-tasks``). ``MetaEvalCallback`` keeps the first
    model with the highest :func:`~sb3_trmrl.evaluation.meta_eval_rank` (score, then mean return), so that is
    the evaluation named here, and ``best/`` must be its model.

    :param folder: a run's folder
    :return: ``None`` if the run has no meta-evaluations or any of them ran on the held-out tasks (its ``best/``
        would be picked on the meta-test tasks themselves), else ``steps`` and ``score`` of the pick, the ``rule``
        it was kept by (:data:`RANK_RULE`, or :data:`FORMER_RANK_RULE` for a run trained before it), the
        validation's ``n_tasks``, ``n_episodes`` and ``seed``, its frequency ``every`` (steps between the first
        two evaluations) and the whole validation curve (``curve``: step, score pairs in step order, one per step,
        the later of a step evaluated twice, as :func:`~sb3_trmrl.plots.meta_eval_curve` draws it)
    :raises SystemExit: if the evaluations are on the train split but ``best/`` is missing or holds the model of
        another step (a run killed between logging an evaluation and saving its model), or the evaluations do
        not all share one rule (tasks, episodes, seed: a run resumed with other settings)
    """
    log = folder / META_EVAL_LOG
    records = read_meta_eval_log(log)
    if not records or any(record["split"] != "train" for record in records):
        return None
    rules = {(record["n_tasks"], record["n_episodes"], record.get("seed")) for record in records}
    if len(rules) > 1:
        raise SystemExit(f"{log} mixes validation rules (n_tasks, n_episodes, seed) {sorted(rules, key=str)}: one per run")
    if not (folder / BEST_MODEL).exists():
        raise SystemExit(f"{folder} was validated on the train split but has no {BEST_MODEL}")
    best, rule = max(records, key=meta_eval_rank), RANK_RULE  # max keeps the first of equal ranks, as the callback
    saved = saved_model_steps(folder / BEST_MODEL)
    former = max(records, key=lambda record: record["score"])
    if saved != best["timesteps"] and saved == former["timesteps"]:  # kept before ties went by the return
        best, rule = former, FORMER_RANK_RULE
    if saved != best["timesteps"]:
        raise SystemExit(
            f"{folder / BEST_MODEL} is the model of {saved} steps, but the best validation in {log} is at "
            f"{best['timesteps']} steps: the run was stopped between the two, and its best/ is not that pick"
        )
    # one point per step, in step order, the later record winning (a step evaluated again after a stop and resume)
    curve = {int(record["timesteps"]): float(record["score"]) for record in records}
    steps = sorted(curve)
    return {
        "steps": int(best["timesteps"]),
        "score": float(best["score"]),
        "rule": rule,
        "n_tasks": int(best["n_tasks"]),
        "n_episodes": int(best["n_episodes"]),
        "seed": best.get("seed"),
        "every": steps[1] - steps[0] if len(steps) > 1 else steps[0],
        "curve": [[step, curve[step]] for step in steps],
    }


def _check_validation(folder: Path, n_tasks: int, n_episodes: int) -> dict[str, Any] | None:
    """
    Refuse a run whose checkpoint selection is not the command's ``--validation-tasks`` /
    ``--validation-episodes`` (one results file, one selection rule); run before resuming and before reporting.

    :param folder: a run folder (a run with no meta-evaluations yet passes)
    :param n_tasks: the command's ``--validation-tasks`` (0: the runs monitor held-out tasks)
    :param n_episodes: the command's ``--validation-episodes``
    :return: the run's :func:`_selection` (``None``: not validated on the train split, or not evaluated yet)
    :raises SystemExit: naming the folder, what its meta-evaluations were and the options that would match
    """
    records = read_meta_eval_log(folder / META_EVAL_LOG)
    if not records:
        return None
    selection = _selection(folder)
    if n_tasks == 0:
        if selection is not None:
            raise SystemExit(
                f"{folder} was validated on {selection['n_tasks']} training-distribution tasks x "
                f"{selection['n_episodes']} episodes: give --validation-tasks {selection['n_tasks']} "
                f"--validation-episodes {selection['n_episodes']}"
            )
        return None
    if selection is None:
        splits = sorted({record["split"] for record in records})
        raise SystemExit(
            f"{folder} was meta-evaluated on the {'/'.join(splits)} split (its best/ is picked on held-out tasks): "
            f"it cannot report a pick validated on {n_tasks} training-distribution tasks; give it its own --runs-folder"
        )
    if (selection["n_tasks"], selection["n_episodes"]) != (n_tasks, n_episodes):
        raise SystemExit(
            f"{folder} was validated on {selection['n_tasks']} tasks x {selection['n_episodes']} episodes, not "
            f"--validation-tasks {n_tasks} --validation-episodes {n_episodes}"
        )
    return selection


def _validation_kwargs(n_tasks: int, n_episodes: int | None) -> dict[str, Any]:
    """
    The ``train`` keyword arguments of ``--validation-tasks`` / ``--validation-episodes``.

    :param n_tasks: training-distribution tasks per validation (0: none, the default held-out monitoring)
    :param n_episodes: episodes per validation task (``None``: 1)
    :return: ``meta_eval_split="train"`` with those tasks and episodes, or nothing for 0 tasks
    :raises SystemExit: for fewer than 0 tasks or 1 episode, or episodes given without tasks
    """
    if n_tasks == 0 and n_episodes is not None:
        raise SystemExit(f"--validation-episodes {n_episodes} needs --validation-tasks (a number of tasks > 0)")
    episodes = 1 if n_episodes is None else n_episodes
    if n_tasks < 0 or episodes < 1:
        raise SystemExit(f"--validation-tasks {n_tasks} --validation-episodes {episodes}: need tasks >= 0 and episodes >= 1")
    if not n_tasks:
        return {}
    return {"meta_eval_split": "train", "meta_eval_tasks": n_tasks, "meta_eval_episodes": episodes}


def _add_validated_row(
    methods: dict[str, Any],
    method: str,
    seed: int,
    folder: Path,
    env_id: str,
    selection: dict[str, Any],
    ood: dict[str, Any] | None,
) -> dict[str, Any]:
    """
    Meta-test a validated run's ``best/`` model and add it to ``methods[f"{method}_best"]``: its returns and
    success per episode index, its OOD returns and MetaWorld evaluation where the final model has them, the step
    it was picked at, its validation score and the whole validation curve, under a ``selection`` line saying how
    it was picked.

    :param methods: the report's methods, added to in place
    :param method: the run's method
    :param seed: the run's seed
    :param folder: the run folder
    :param env_id: the env of the meta-test
    :param selection: the run's :func:`_selection`
    :param ood: OOD env kwargs, or ``None``
    :return: the held-out meta-test's ``to_dict()`` (for the plots)
    """
    best = _evaluate(folder, env_id, None, features=False, model=BEST_MODEL)
    row = methods.setdefault(f"{method}_best", {"seeds": [], "meta_test_returns": [], "meta_test_success": []})
    row["selection"] = (
        f"best/ (MetaEvalCallback): {selection['rule']}, of meta-evaluations every "
        f"{selection['every']} steps on {selection['n_tasks']} training-distribution tasks x "
        f"{selection['n_episodes']} episodes, seed {selection['seed']} (score: mean success, else mean return)"
    )
    row["seeds"].append(seed)
    row["meta_test_returns"].append(best.returns_per_episode)
    if best.success_per_episode is not None:
        row["meta_test_success"].append(best.success_per_episode)
    if ood is not None:
        row.setdefault("ood_returns", []).append(
            _evaluate(folder, env_id, ood, features=False, model=BEST_MODEL).returns_per_episode
        )
    metaworld_result = _evaluate_metaworld(folder, env_id, model=BEST_MODEL)
    if metaworld_result is not None:
        row.setdefault("metaworld_evaluation", []).append(metaworld_result)
    _add_paper_metaworld_success(row, folder, env_id, model=BEST_MODEL)
    row.setdefault("selected_steps", []).append(selection["steps"])
    row.setdefault("validation_score", []).append(selection["score"])
    row.setdefault("validation_curve", []).append(selection["curve"])
    return best.to_dict()


def _wall_time(folder: Path) -> float:
    """Training wall time of a run: the last ``time/time_elapsed`` of each of its progress*.csv segments."""
    total = 0.0
    for path in folder.glob("progress*.csv"):
        with open(path) as file:
            rows = list(csv.DictReader(file))
        elapsed = [float(row["time/time_elapsed"]) for row in rows if row.get("time/time_elapsed")]
        total += max(elapsed, default=0.0)
    return total


def summarize(methods: dict[str, Any]) -> dict[str, dict[str, float]]:
    """
    :param methods: a report's ``methods`` (per method: ``meta_test_returns`` and, optionally,
        ``meta_test_success``, one list per seed, one value per episode index)
    :return: per method, the seed mean of episode 1 and of all episodes (return, and success if any)
    """
    summary = {}
    for method, entry in methods.items():
        summary[method] = {
            "episode_1_mean": float(np.mean([returns[0] for returns in entry["meta_test_returns"]])),
            "episodes_mean": float(np.mean(entry["meta_test_returns"])),
        }
        if entry.get("meta_test_success"):
            summary[method]["episode_1_success_mean"] = float(np.mean([s[0] for s in entry["meta_test_success"]]))
            summary[method]["success_mean"] = float(np.mean(entry["meta_test_success"]))
        if entry.get("paper_metaworld_success"):
            summary[method]["paper_metaworld_success_mean"] = float(np.mean(entry["paper_metaworld_success"]))
    return summary


#: the exit status of a command stopped by ``--max-time`` (sysexits.h's ``EX_TEMPFAIL``: try again)
TIME_LIMIT_STATUS = 75


def _train_runs(
    args: argparse.Namespace,
    runs: list[tuple[str, int]],
    env_kwargs: dict[str, Any],
    params: dict[str, Any],
    validation: dict[str, Any],
    start: float,
) -> None:
    """
    Train (or resume) every listed run that has not finished, within ``--max-time`` of ``start``.

    :param args: the command's arguments
    :param runs: (method, seed) pairs
    :param env_kwargs: ``--env-kwargs``
    :param params: ``--params``
    :param validation: :func:`_validation_kwargs`
    :param start: ``time.monotonic()`` when the command started
    :raises SystemExit: with :data:`TIME_LIMIT_STATUS` if the time limit left a run unfinished
    """
    root: Path = args.runs_folder
    validation_episodes = validation.get("meta_eval_episodes", 1)
    started = False
    for method, seed in runs:
        folder = _folder(args, method, seed, env_kwargs, params)
        if args.eval_only or _finished(folder, args.budget):
            continue
        left = None if args.max_time is None else max(args.max_time - (time.monotonic() - start), 0.0)
        if left == 0 and started:  # the first run always trains (at least one update), so that reruns progress
            break
        started = True
        resume = bool(RunFolder(folder).checkpoints())
        if resume:  # before any training: a resumed run keeps the selection rule it started with
            _check_validation(folder, args.validation_tasks, validation_episodes)
        print(f"== {method} seed {seed}: {'resuming' if resume else 'training'} to {args.budget} steps", flush=True)
        train_point(
            _point(args, method, seed, env_kwargs, params),
            root,
            save_freq=100_000,
            progress_bar=False,
            verbose=0,
            meta_eval_freq=max(args.budget // 20, 1),
            **validation,
            device="cpu",
            max_time_s=left,
        )
    unfinished = [f"{m}:{s}" for m, s in runs if not _finished(_folder(args, m, s, env_kwargs, params), args.budget)]
    if args.max_time is not None and unfinished and not args.eval_only:
        print(
            f"-- --max-time {args.max_time:g} s reached, {', '.join(unfinished)} not finished: no results written; "
            "rerun the command to resume",
            flush=True,
        )
        sys.exit(TIME_LIMIT_STATUS)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("env_id")
    parser.add_argument("--budget", type=int, required=True, help="env steps per run")
    parser.add_argument("--runs", nargs="+", required=True, help="method:seed,seed,... (methods: trmrl, mlp, oracle, rl2)")
    parser.add_argument("--ood", default=None, help="OOD env kwargs, key:value (e.g. velocity_range:(3,4))")
    parser.add_argument(
        "--env-kwargs", nargs="*", default=[], help="env kwargs of every run (training and meta-test), key:value literals"
    )
    parser.add_argument(
        "--params",
        nargs="*",
        default=[],
        help="hyper-parameters replacing the config entry's in every run, key:value (Python literals, anything else "
        "a string, like the zoo's -params), "
        "e.g. \"policy_kwargs:dict(preset='cpu', value_function='shared')\"",
    )
    parser.add_argument("--runs-folder", type=Path, default=RUNS, help="where the runs live (one per variant)")
    parser.add_argument("--output", required=True)
    parser.add_argument("--eval-only", action="store_true", help="evaluate the finished runs, train nothing")
    parser.add_argument(
        "--validation-tasks",
        type=int,
        default=0,
        help="meta-evaluate during training on this many training-distribution tasks (not the held-out ones) and "
        "also report the best of those models as '<method>_best' (0: monitor on 5 held-out tasks x 2 episodes, "
        "report the final model only)",
    )
    parser.add_argument("--validation-episodes", type=int, default=None, help="episodes per validation task (default 1)")
    parser.add_argument(
        "--max-time",
        type=duration,
        default=None,
        help="train for at most this long in all (3600, 90m, 2.5h), stopping at a checkpoint; then write no results "
        f"and exit with status {TIME_LIMIT_STATUS}: rerun the command to resume",
    )
    args = parser.parse_args()
    start = time.monotonic()
    _package_hash()  # now, before any training: the cache keys must name the code this process has imported
    try:
        ood = key_values([args.ood], strings=False) if args.ood else None
        env_kwargs, params = key_values(args.env_kwargs, strings=False), key_values(args.params)
    except ValueError as error:
        raise SystemExit(f"learning.py: error: {error}") from None
    if "env_kwargs" in params:
        raise SystemExit("Give env kwargs with --env-kwargs, not --params env_kwargs:...")
    runs = [(method, int(seed)) for spec in args.runs for method, seeds in [spec.split(":")] for seed in seeds.split(",")]
    validation = _validation_kwargs(args.validation_tasks, args.validation_episodes)
    validation_episodes = validation.get("meta_eval_episodes", 1)
    _train_runs(args, runs, env_kwargs, params, validation, start)

    methods: dict[str, Any] = {}
    by_method: dict[str, list[dict[str, Any]]] = {}  # each finished run's MetaEvalResult.to_dict(), by method
    folders = {(m, s): _folder(args, m, s, env_kwargs, params) for m, s in runs}
    finished = [run for run in runs if _finished(folders[run], args.budget)]
    for method, seed in runs:
        folder = folders[method, seed]
        if (method, seed) not in finished:
            print(f"-- {method} seed {seed} not finished: left out of the results", flush=True)
            continue
        selection = _check_validation(folder, args.validation_tasks, validation_episodes)  # before any evaluation
        result = _evaluate(folder, args.env_id, None, features=method == "trmrl" and seed == runs[0][1])
        entry = methods.setdefault(method, {"seeds": [], "meta_test_returns": [], "meta_test_success": [], "ood_returns": []})
        if not entry["seeds"]:  # the online-adaptation curve (reward per timestep) of the method's first seed
            entry["reward_per_step_first_seed"] = result.to_dict()["reward_per_step"]
        entry["seeds"].append(seed)
        entry["meta_test_returns"].append(result.returns_per_episode)
        if result.success_per_episode is not None:
            entry["meta_test_success"].append(result.success_per_episode)
        metaworld_result = _evaluate_metaworld(folder, args.env_id)
        if metaworld_result is not None:
            entry.setdefault("metaworld_evaluation", []).append(metaworld_result)
        _add_paper_metaworld_success(entry, folder, args.env_id)
        if ood is not None:
            entry["ood_returns"].append(_evaluate(folder, args.env_id, ood, features=False).returns_per_episode)
        by_method.setdefault(method, []).append(result.to_dict())
        if selection is not None:  # best/, picked on training-distribution tasks: a second row for the method
            by_method.setdefault(f"{method}_best", []).append(
                _add_validated_row(methods, method, seed, folder, args.env_id, selection, ood)
            )
        if result.features is not None and result.feature_tasks is not None:
            key, values = task_scalar(result.per_task)
            plot_working_memory_pca(
                result.features, result.feature_tasks, values, Path(args.output).with_suffix(".pca.png"), key
            )
    output = Path(args.output)
    wall_time = {f"{m}:{s}": _wall_time(folders[m, s]) for m, s in finished}
    report = {
        "env_id": args.env_id,
        "budget_steps": args.budget,
        "env_kwargs": env_kwargs,
        **({"ood": ood} if ood is not None else {}),
        **({"params": params} if params else {}),
        "protocol": "20 held-out tasks x 6 sequential episodes, deterministic actions, frozen parameters, seed 0",
        **(
            {"paper_metaworld_protocol": META_TEST_PROTOCOLS["paper_metaworld"].description + ", seed 0"}
            if is_metaworld(args.env_id)
            else {}
        ),
        "commands": "python "
        + " ".join(a for a in sys.argv if a != "--eval-only")
        + "  (all runs: benchmarks/run_learning.sh)",
        "wall_time_s": wall_time,
        "machine": f"{platform.machine()}, {th.get_num_threads()} torch threads, torch {th.__version__}, "
        f"sb3_trmrl {sb3_trmrl.__version__}",
        "methods": {m: {k: v for k, v in e.items() if v or k == "seeds"} for m, e in methods.items()},
        "summary": summarize(methods),
    }
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(json.dumps(report, indent=2))
    print(json.dumps(report["summary"], indent=2))
    if finished:
        plot_learning_curve([folders[run] for run in finished], output.with_suffix(".learning.png"), [m for m, _ in finished])
        plot_adaptation(_mean_adaptation(by_method), output.with_suffix(".adaptation.png"), spread="std over trials")
        plot_online_reward(mean_online_curves(by_method), output.with_suffix(".online.png"))


if __name__ == "__main__":
    main()
