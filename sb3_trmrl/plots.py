"""PNG plots: learning curves, adaptation per episode index, online per-step reward, working-memory PCA."""

from __future__ import annotations

import glob
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_trmrl.evaluation import META_EVAL_LOG, read_meta_eval_log
from sb3_trmrl.run_folders import RunFolder, read_run_config

__all__ = [
    "format_env_steps",
    "memoryless_bound",
    "memoryless_bound_of_run",
    "meta_eval_curve",
    "plot_adaptation",
    "plot_learning_curve",
    "plot_online_reward",
    "plot_run",
    "plot_working_memory_pca",
    "pyplot",
    "read_progress",
    "save_with_side_legend",
    "set_env_steps_axis",
    "task_scalar",
    "training_seconds",
]


def format_env_steps(steps: float, _position: Any = None) -> str:
    """
    A step count as a short axis label: ``800000`` -> ``"800k"``, ``2e6`` -> ``"2M"``, ``1.25e6`` -> ``"1.25M"``
    (a matplotlib ``FuncFormatter``; plain matplotlib runs labels like ``600000700000`` together below 1 M).

    :param steps: the step count
    :param _position: the tick position, unused (matplotlib passes it)
    :return: the label
    """
    for scale, suffix in ((1e6, "M"), (1e3, "k")):
        if abs(steps) >= scale:
            return f"{steps / scale:.3g}{suffix}"
    return f"{steps:.3g}"


def set_env_steps_axis(axis: Any) -> None:
    """Label ``axis``'s x axis "env steps" with :func:`format_env_steps` ticks (a matplotlib ``Axes``)."""
    from matplotlib.ticker import FuncFormatter

    axis.set_xlabel("env steps")
    axis.xaxis.set_major_formatter(FuncFormatter(format_env_steps))


def pyplot() -> Any:
    """
    ``matplotlib.pyplot`` on the file-only Agg backend (no display needed), with a clear error naming the
    extra to install when matplotlib is missing. It sets the backend for the whole process, which in a
    notebook or GUI session closes open figures and stops interactive display.

    :return: the ``matplotlib.pyplot`` module
    """
    try:
        import matplotlib
    except ImportError as error:
        raise ImportError("The plots need matplotlib: pip install 'sb3_trmrl[plots]'") from error

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_with_side_legend(figure: Any, axes: Any, output: str | os.PathLike, title: str) -> None:
    """
    Finish a one-axes figure whose legend is too long to sit inside it: small title, grid, the legend to the
    right of the axes; then write the PNG and close the figure.

    :param figure: a matplotlib figure
    :param axes: its axes
    :param output: PNG path
    :param title: the axes' title
    """
    axes.set_title(title, fontsize=9)
    axes.grid(alpha=0.3)
    axes.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    figure.tight_layout()
    figure.savefig(output, dpi=120)
    pyplot().close(figure)


def read_progress(folder: str | os.PathLike, key: str = "rollout/ep_rew_mean") -> tuple[np.ndarray, np.ndarray]:
    """
    A logged quantity over env steps from every ``progress*.csv`` of a run (resumed segments included; of a step
    logged twice, the later segment wins).

    :param folder: a run folder
    :param key: the column (``rollout/ep_rew_mean``: the training return per trial; ``rollout/success_rate``)
    :return: (timesteps, values)
    """
    import csv

    points: dict[int, float] = {}
    for path in sorted(glob.glob(str(Path(folder) / "progress*.csv")), key=os.path.getmtime):
        with open(path) as file:
            for row in csv.DictReader(file):
                if row.get(key) and row.get("time/total_timesteps"):
                    points[int(float(row["time/total_timesteps"]))] = float(row[key])
    steps = np.array(sorted(points))
    return steps, np.array([points[s] for s in steps])


def training_seconds(folder: str | os.PathLike) -> float | None:
    """
    The wall seconds a run trained: over its ``progress*.csv`` segments (one per start or resume), the sum of each
    segment's last ``time/time_elapsed``, steps redone after a kill included; None for a run that logged none.

    :param folder: a run folder
    """
    import csv

    total, found = 0.0, False
    for path in glob.glob(str(Path(folder) / "progress*.csv")):
        with open(path) as file:
            elapsed = [float(row["time/time_elapsed"]) for row in csv.DictReader(file) if row.get("time/time_elapsed")]
        if elapsed:
            total, found = total + max(elapsed), True
    return round(total, 1) if found else None


def meta_eval_title(runs: Sequence[str | os.PathLike]) -> str:
    """
    The title of the runs' meta-evaluation curves, by the split their ``meta_eval.jsonl`` records name, so that a
    validation curve (``MetaEvalCallback`` on the train split) is never titled as a held-out meta-test.

    :param runs: run folders
    :return: the title
    """
    splits = {record["split"] for run in runs for record in read_meta_eval_log(Path(run) / META_EVAL_LOG)}
    if splits == {"train"}:
        return "Validation (training-distribution tasks)"
    if splits == {"train", "test"}:
        return "Meta-evaluation (held-out or training-distribution tasks)"
    return "Meta-test (held-out tasks)"


def plot_learning_curve(
    runs: Sequence[str | os.PathLike],
    output: str | os.PathLike,
    labels: Sequence[str] | None = None,
    bound: float | None = None,
) -> None:
    """
    Training return (``rollout/ep_rew_mean``, one trial) and meta-test return over env steps (the
    ``meta_eval.jsonl`` of ``MetaEvalCallback``, titled by its split: held-out, or validation on training-distribution
    tasks); several runs of one label (seeds) are drawn as their mean with a min-max band.

    :param runs: run folders
    :param output: PNG path
    :param labels: one label per run (runs with the same label are seeds of one method)
    :param bound: the memoryless bound per episode, drawn on the meta-test axis (None: no line)
    """
    plt = pyplot()
    labels = list(labels) if labels is not None else [Path(run).name for run in runs]
    figure, (train_axis, test_axis) = plt.subplots(1, 2, figsize=(11, 4))
    for label in dict.fromkeys(labels):
        folders = [Path(run) for run, name in zip(runs, labels, strict=True) if name == label]
        for axis, curves in (
            (train_axis, [read_progress(f) for f in folders]),
            (test_axis, [meta_eval_curve(f) for f in folders]),
        ):
            curves = [(x, y) for x, y in curves if len(x)]
            if not curves:
                continue
            grid = np.unique(np.concatenate([x for x, _ in curves]))
            values = np.stack([np.interp(grid, x, y) for x, y in curves])
            (line,) = axis.plot(grid, values.mean(axis=0), label=f"{label} ({len(curves)} seed{'s' * (len(curves) > 1)})")
            if len(curves) > 1:
                axis.fill_between(grid, values.min(axis=0), values.max(axis=0), color=line.get_color(), alpha=0.2)
    if bound is not None:
        test_axis.axhline(bound, color="k", linestyle="--", label=f"memoryless bound ({bound:.2f})")
    several = len(labels) > len(set(labels))
    band = "\nline: mean over seeds, band: min-max" if several else ""
    train_axis.set(title="Training (train tasks)" + band, ylabel="return per trial")
    test_axis.set(title=meta_eval_title(runs) + band, ylabel="mean return per episode")
    for axis in (train_axis, test_axis):
        set_env_steps_axis(axis)
        axis.grid(alpha=0.3)
        if axis.lines:
            axis.legend()
    figure.tight_layout()
    figure.savefig(output, dpi=120)
    plt.close(figure)


def meta_eval_curve(folder: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """
    A run's meta-evaluation curve from its ``meta_eval.jsonl``, one point per step in step order: of a step
    evaluated twice (a run stopped after an evaluation but before its next checkpoint, then resumed from its last
    checkpoint) the later record wins, as in the training curve, since the earlier one's model was not carried on.

    :param folder: a run folder
    :return: (timesteps, mean return over the trial's episodes)
    """
    records = read_meta_eval_log(Path(folder) / META_EVAL_LOG)
    points = {int(r["timesteps"]): float(np.mean(r["returns_per_episode"])) for r in records}
    steps = np.array(sorted(points))
    return steps, np.array([points[s] for s in steps])


def plot_adaptation(
    results: dict[str, dict[str, Any]],
    output: str | os.PathLike,
    bound: float | None = None,
    spread: str = "std over tasks",
) -> None:
    """
    Mean (± a spread, by default the std over tasks) return, and success rate if any, per episode index of a
    meta-test trial.

    :param results: label -> ``MetaEvalResult.to_dict()``
    :param output: PNG path
    :param bound: the memoryless bound per episode, drawn as a dashed line (None: no line)
    :param spread: what ``returns_std_per_episode`` holds, for the title (e.g. ``"std over seeds"`` for the seed
        means of several runs)
    """
    plt = pyplot()
    with_success = any(r.get("success_per_episode") is not None for r in results.values())
    figure, axes = plt.subplots(1, 2 if with_success else 1, figsize=(11 if with_success else 6, 4), squeeze=False)
    for label, result in results.items():
        episodes = np.arange(1, result["n_episodes"] + 1)
        mean, std = np.array(result["returns_per_episode"]), np.array(result["returns_std_per_episode"])
        axes[0, 0].errorbar(episodes, mean, yerr=std, marker="o", capsize=3, label=label)
        if with_success and result.get("success_per_episode") is not None:
            axes[0, 1].plot(episodes, result["success_per_episode"], marker="o", label=label)
    if bound is not None:
        axes[0, 0].axhline(bound, color="k", linestyle="--", label=f"memoryless bound ({bound:.2f})")
    axes[0, 0].set(
        title=f"Adaptation across episodes (held-out tasks)\nerror bars: {spread}",
        xlabel="episode in trial",
        ylabel="return",
    )
    if with_success:
        axes[0, 1].set(title="Success per episode", xlabel="episode in trial", ylabel="success rate", ylim=(-0.05, 1.05))
    for axis in axes[0]:
        axis.grid(alpha=0.3)
        # below the axes, where no curve or error bar can be hidden under it
        axis.legend(loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=2, fontsize="small")
    figure.tight_layout()
    figure.savefig(output, dpi=120, bbox_inches="tight")
    plt.close(figure)


def plot_online_reward(results: dict[str, dict[str, Any]], output: str | os.PathLike, reference: float | None = None) -> None:
    """
    Mean reward at each timestep of the meta-test trial (online adaptation, the paper's per-timestep plot).

    :param results: label -> ``MetaEvalResult.to_dict()``
    :param output: PNG path
    :param reference: optional horizontal line (e.g. an oracle's mean step reward)
    """
    plt = pyplot()
    figure, axis = plt.subplots(figsize=(10, 4))
    for label, result in results.items():
        curve = np.array([np.nan if v is None else v for v in result["reward_per_step"]], dtype=np.float64)
        axis.plot(np.arange(len(curve)), curve, label=label, linewidth=1)
    if reference is not None:
        axis.axhline(reference, color="k", linestyle="--", label="reference")
    axis.set(
        title="Online adaptation: reward per timestep (mean over held-out tasks)", xlabel="timestep in trial", ylabel="reward"
    )
    axis.grid(alpha=0.3)
    axis.legend()
    figure.tight_layout()
    figure.savefig(output, dpi=120)
    plt.close(figure)


def plot_working_memory_pca(
    features: np.ndarray,
    feature_tasks: np.ndarray,
    task_values: Sequence[float],
    output: str | os.PathLike,
    label: str = "task",
) -> None:
    """
    The current token's transformer output on held-out tasks, projected on 3 principal components and
    coloured by task (the paper's Appendix C / Fig. 9).

    :param features: ``(n_points, d_model)``
    :param feature_tasks: task index of each point
    :param task_values: a scalar per task, for the colour (e.g. goal velocity)
    :param output: PNG path
    :param label: colour-bar label
    """
    from sklearn.decomposition import PCA

    plt = pyplot()
    components = PCA(n_components=3).fit(features)
    points = components.transform(features)
    colours = np.asarray(task_values, dtype=np.float64)[feature_tasks]
    figure = plt.figure(figsize=(7, 6))
    axis = figure.add_subplot(projection="3d")
    scatter = axis.scatter(points[:, 0], points[:, 1], points[:, 2], c=colours, cmap="viridis", s=4, alpha=0.7)
    ratios = components.explained_variance_ratio_
    axis.set(xlabel=f"PC1 ({ratios[0]:.0%})", ylabel=f"PC2 ({ratios[1]:.0%})", zlabel=f"PC3 ({ratios[2]:.0%})")
    axis.set_title("Working memory (current-token output), held-out tasks")
    figure.colorbar(scatter, ax=axis, shrink=0.6, label=label)
    figure.tight_layout()
    figure.savefig(output, dpi=120)
    plt.close(figure)


def memoryless_bound_of_run(folder: str | os.PathLike) -> float | None:
    """
    The memoryless bound per episode of a PointGoal run (:func:`sb3_trmrl.envs.toy.memoryless_return_bound` with the
    run's env settings), None for other envs or a folder without ``config.yml``.

    :param folder: a run folder
    """
    saved = read_run_config(folder)
    if not saved:
        return None
    return memoryless_bound(saved["env_id"], (saved.get("hyperparams") or {}).get("env_kwargs"))


def memoryless_bound(env_id: str, env_kwargs: dict[str, Any] | None = None) -> float | None:
    """
    The best return per episode that a memoryless policy can expect on ``env_id``, where it is known (PointGoal).

    :param env_id: the env id
    :param env_kwargs: the env kwargs over the id's registered ones
    :return: the bound, or None
    """
    import gymnasium as gym

    from sb3_trmrl.envs.toy import memoryless_return_bound

    if env_id.split(":")[-1] not in gym.registry:
        return None
    kwargs = {**gym.spec(env_id.split(":")[-1]).kwargs, **(env_kwargs or {})}
    if not str(kwargs.get("env_class", "")).endswith(":PointGoalEnv"):
        return None
    geometry = {key: kwargs[key] for key in ("radius", "max_step") if key in kwargs}
    return memoryless_return_bound(episode_length=int(kwargs.get("episode_length", 20)), episodes_per_trial=1, **geometry)


def plot_run(folder: str | os.PathLike) -> list[Path]:
    """
    Every plot of one run folder (written by ``sb3-trmrl train`` and ``evaluate``) into ``<folder>/plots``.

    :param folder: the run folder
    :return: the PNG paths written
    :raises FileNotFoundError: for a path that is not a folder, or a folder with nothing to plot
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"No run folder at {str(folder)!r} (plot takes the folder, e.g. logs/trmrl/<env_id>_<seed>)")
    logged = bool(read_progress(folder)[0].size or read_meta_eval_log(folder / META_EVAL_LOG))
    evaluation = RunFolder(folder).meta_test_path
    if not logged and not evaluation.exists():
        raise FileNotFoundError(f"Nothing to plot in {str(folder)!r}: no progress*.csv, {META_EVAL_LOG} or meta_test.json")
    out = folder / "plots"
    out.mkdir(exist_ok=True)
    written = []
    bound = memoryless_bound_of_run(folder)
    if logged:
        plot_learning_curve([folder], out / "learning_curve.png", labels=[folder.parent.name], bound=bound)
        written.append(out / "learning_curve.png")
    if evaluation.exists():
        with open(evaluation) as file:
            result = json.load(file)
        plot_adaptation({folder.parent.name: result}, out / "adaptation.png", bound=bound)
        plot_online_reward({folder.parent.name: result}, out / "online_reward.png")
        written += [out / "adaptation.png", out / "online_reward.png"]
        features_path = folder / "meta_test_features.npz"
        if features_path.exists():
            data = np.load(features_path)
            key, values = task_scalar(result["per_task"])
            plot_working_memory_pca(data["features"], data["feature_tasks"], values, out / "working_memory_pca.png", key)
            written.append(out / "working_memory_pca.png")
    return written


def _is_number(value: Any) -> bool:
    """Whether ``value`` is an int or float of a task description (a bool is not)."""
    return isinstance(value, int | float) and not isinstance(value, bool)


def task_scalar(per_task: list[dict[str, Any]]) -> tuple[str, list[float]]:
    """
    A scalar per task for colouring, with its label: the first numeric entry of the task descriptions (a goal
    velocity, a direction); else, from the first entry that is a numeric list of one length in every task
    (MetaWorld's ``rand_vec``: on Reach, Push and PickPlace entries 0-2 are the object's start, 3-5 the goal),
    the component that varies most across the tasks, labelled e.g. ``"rand_vec[3]"``; else the task's index.

    :param per_task: the per-task records of a meta-evaluation (each with its ``"task"`` description)
    :return: the label and one value per task
    """
    tasks = [record["task"] for record in per_task]
    for key, value in tasks[0].items():
        if _is_number(value) and key != "task_index":
            return key, [float(task[key]) for task in tasks]
    for key, value in tasks[0].items():
        lists = [task.get(key) for task in tasks]
        if all(isinstance(v, list) and v and len(v) == len(value) and all(map(_is_number, v)) for v in lists):
            vectors = np.asarray(lists, dtype=np.float64)
            component = int(np.argmax(vectors.std(axis=0)))
            if vectors[:, component].std() > 0:
                return f"{key}[{component}]", vectors[:, component].tolist()
    return "task index", [float(k) for k in range(len(tasks))]
