"""A finished point's results as its study keeps them: a report or status on any machine sees every machine's points.

A worker records each point it finishes as a user attribute of the grid's study (:func:`result_key`): the training
curve, the held-out meta-test, the training time and speed, and the source of a copied run. The storage then holds the
whole study, so the report needs no run folder: the workers of a shared grid may keep theirs on their own disks, and a
committed journal file rebuilds its report on a clean clone (a run folder on the reading machine comes first: it is
the run). While a point trains, its trial records each progress
line's env steps and speed (:data:`PROGRESS_ATTR`), which ``--status`` shows for points on other machines. A worker
also stores the results of finished points that its storage lacks (points finished before results were stored) from
their run folders.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import optuna

from sb3_trmrl.ablations.grid import AblationStudy

__all__ = ["PROGRESS_ATTR", "PointResult", "curve_key", "point_results", "result_key", "store_results", "stored_result"]

#: the user attribute of a point's running trial with its last progress line's env steps and speed
PROGRESS_ATTR = "progress"


def result_key(label: str, seed: int) -> str:
    """
    The study's user attribute that holds a finished point's :class:`PointResult`.

    >>> result_key("12", 0)
    'result 12 seed 0'
    """
    return f"result {label} seed {seed}"


def curve_key(env_id: str) -> str:
    """
    The logged quantity that an ablation's curves plot: the training success rate on MetaWorld ids, else the training
    return per trial.

    >>> curve_key("TrMRL-ML1-Reach-Fresh-v0"), curve_key("TrMRL-HalfCheetahVel-v0")
    ('rollout/success_rate', 'rollout/ep_rew_mean')

    :param env_id: the grid's env id
    """
    return "rollout/success_rate" if "ML1" in env_id or "ML45" in env_id else "rollout/ep_rew_mean"


@dataclass(frozen=True)
class PointResult:
    """
    What a report and the status need of one finished point.

    :param steps: env steps of the training curve
    :param values: the curve (:func:`curve_key`) at those steps
    :param meta_test: the held-out meta-test, as ``meta_test.json`` holds it (:class:`~sb3_trmrl.evaluation.MetaEvalResult`)
    :param train_seconds: wall seconds of training, summed over resumed segments (None when none was logged)
    :param fps: the last logged training speed (env steps per second)
    :param same_run_as: for a copy of another study's run, that run's folder relative to the log folder
    """

    steps: list[int]
    values: list[float]
    meta_test: dict[str, Any]
    train_seconds: float | None = None
    fps: float | None = None
    same_run_as: str | None = None

    def score(self) -> float:
        """The held-out meta-test's score (mean over its episodes)."""
        from sb3_trmrl.evaluation import MetaEvalResult

        return MetaEvalResult.from_dict(self.meta_test).score()

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> PointResult:
        """
        :raises ValueError: naming the keys that ``data`` lacks
        """
        missing = sorted({"steps", "values", "meta_test"} - set(data))
        if missing:
            raise ValueError(f"A point's stored result lacks {missing!r}: it holds {sorted(data)!r}")
        return cls(**{key: data[key] for key in cls.__dataclass_fields__ if key in data})

    @classmethod
    def from_run_folder(cls, folder: str | os.PathLike, env_id: str) -> PointResult | None:
        """
        A finished run folder's result (None before its model, its meta-test and a first curve point exist).

        :param folder: the point's run folder
        :param env_id: the grid's env id (it picks the curve)
        """
        from sb3_trmrl.plots import read_progress, training_seconds
        from sb3_trmrl.run_folders import read_run_config

        folder = Path(folder)
        if not (folder / "model.zip").exists() or not (folder / "meta_test.json").exists():
            return None
        steps, values = read_progress(folder, curve_key(env_id))
        keep = [index for index, value in enumerate(values) if math.isfinite(value)]
        if not keep:
            return None
        _, fps = read_progress(folder, "time/fps")
        return cls(
            steps=[int(steps[index]) for index in keep],
            values=[round(float(values[index]), 6) for index in keep],
            meta_test=json.loads((folder / "meta_test.json").read_text()),
            train_seconds=training_seconds(folder),
            fps=float(fps[-1]) if len(fps) else None,
            same_run_as=read_run_config(folder).get("same_run_as") or None,
        )


def point_results(grid: AblationStudy, study: optuna.Study | None) -> dict[tuple[str, int], PointResult]:
    """
    The finished points of a grid: each point's result as its run folder on this machine holds it (the folder is the
    run: a meta-test written again by ``sb3-trmrl evaluate`` counts), else as its study stores it (a point finished on
    another machine, a run folder removed).

    :param grid: the ablation grid
    :param study: its Optuna study (None: the run folders only)
    :return: (variant, seed) -> result, for the finished points only
    """
    stored = {} if study is None else study.user_attrs
    results = {}
    for label in grid.labels:
        for seed in grid.seeds:
            result = _folder_result(grid, label, seed)
            if result is None and (data := stored.get(result_key(label, seed))) is not None:
                try:
                    result = PointResult.from_dict(data)
                    result.score()
                except Exception as error:  # a damaged entry stops no report
                    print(f"ablate: the stored result of {label}, seed {seed} cannot be read ({error}); skipped", flush=True)
                    result = None
            if result is not None:
                results[label, seed] = result
    return results


def _folder_result(grid: AblationStudy, label: str, seed: int) -> PointResult | None:
    """A point's result from its run folder, None (with a warning) for a folder that cannot be read."""
    folder = grid.run_folder(label, seed)
    try:
        result = PointResult.from_run_folder(folder, grid.env_id)
        if result is not None:
            result.score()  # a meta-test that cannot be read is no result
        return result
    except Exception as error:  # a damaged or foreign folder stops no report and no worker
        print(f"ablate: {folder} holds no readable result ({type(error).__name__}: {error}); skipped", flush=True)
        return None


def store_results(
    grid: AblationStudy, study: optuna.Study, points: list[tuple[str, int]] | None = None
) -> list[tuple[str, int]]:
    """
    Store in the study the result of each finished point whose run folder on this machine holds one that the study
    lacks or holds otherwise (a meta-test written again). A failure to store is printed, not raised: it costs no
    finished point.

    :param grid: the ablation grid
    :param study: its Optuna study
    :param points: the (variant, seed) points to look at (default: the grid's)
    :return: the points stored
    """
    stored, written = study.user_attrs, []
    for label, seed in points if points is not None else [(v, seed) for v in grid.labels for seed in grid.seeds]:
        result = _folder_result(grid, label, seed)
        if result is None or stored.get(result_key(label, seed)) == result.to_dict():
            continue
        try:
            study.set_user_attr(result_key(label, seed), result.to_dict())
        except Exception as error:  # a storage error: the report reads this machine's folder meanwhile
            print(f"ablate: the result of {label}, seed {seed} was not stored ({type(error).__name__}: {error})", flush=True)
            continue
        written.append((label, seed))
    return written


def stored_result(study: optuna.Study, label: str, seed: int) -> PointResult | None:
    """
    A point's result as its study stores it, or None.

    :param study: the grid's Optuna study
    :param label: the variant
    :param seed: the seed
    """
    data = study.user_attrs.get(result_key(label, seed))
    return None if data is None else PointResult.from_dict(data)
