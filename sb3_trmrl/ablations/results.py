"""A finished point's results, as its run folder and its study keep them: a report on any machine sees every point.

The trial that finishes a point records its result on itself (:data:`RESULT_ATTR`): the training curve, the held-out
meta-test, the training time and speed. The storage then holds the whole grid, so a report needs no run folder: the
workers of a shared grid may keep their folders on their own disks, and a committed journal file rebuilds its report
on a clean clone. A run folder on the reading machine comes first: it is the run (a meta-test written again by
``sb3-trmrl evaluate`` counts). While a point trains, its trial records each progress line's env steps, speed and
time (:data:`PROGRESS_ATTR`), which ``--status`` shows for points on other machines.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from typing import Any

import optuna
from optuna.trial import TrialState

from sb3_trmrl.ablations.grid import AblationStudy, point_trials
from sb3_trmrl.run_folders import RunFolder

__all__ = ["PROGRESS_ATTR", "RESULT_ATTR", "PointResult", "curve_key", "point_results"]

#: the user attribute of a point's running trial with its last progress line's env steps, speed and wall time
PROGRESS_ATTR = "progress"
#: the user attribute of a point's complete trial with the point's :class:`PointResult`
RESULT_ATTR = "result"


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
    """

    steps: list[int]
    values: list[float]
    meta_test: dict[str, Any]
    train_seconds: float | None = None
    fps: float | None = None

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
    def from_run_folder(cls, run: RunFolder, env_id: str) -> PointResult | None:
        """
        A finished run folder's result (None before its model, its meta-test and a first curve point exist).

        :param run: the point's run folder
        :param env_id: the grid's env id (it picks the curve)
        """
        from sb3_trmrl.plots import read_progress, training_seconds

        folder = run.path
        if not run.is_finished() or not run.meta_test_path.exists():
            return None
        steps, values = read_progress(folder, curve_key(env_id))
        keep = [index for index, value in enumerate(values) if math.isfinite(value)]
        if not keep:
            return None
        _, fps = read_progress(folder, "time/fps")
        return cls(
            steps=[int(steps[index]) for index in keep],
            values=[round(float(values[index]), 6) for index in keep],
            meta_test=json.loads(run.meta_test_path.read_text()),
            train_seconds=training_seconds(folder),
            fps=float(fps[-1]) if len(fps) else None,
        )


def point_results(grid: AblationStudy, study: optuna.Study | None) -> dict[tuple[str, int], PointResult]:
    """
    The finished points of a grid: each point's result as its run folder on this machine holds it, else as the
    newest complete trial of the point records it (a point finished on another machine, a run folder removed).

    :param grid: the ablation grid
    :param study: its Optuna study (None: the run folders only)
    :return: (variant, seed) -> result, for the finished points only
    """
    trials = {} if study is None else point_trials(study)
    results = {}
    for label in grid.labels:
        for seed in grid.seeds:
            result = _folder_result(grid, label, seed)
            for trial in reversed(trials.get((label, seed), [])) if result is None else []:
                if trial.state != TrialState.COMPLETE or RESULT_ATTR not in trial.user_attrs:
                    continue
                try:
                    result = PointResult.from_dict(trial.user_attrs[RESULT_ATTR])
                    result.score()
                    break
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
        print(f"ablate: {folder.path} holds no readable result ({type(error).__name__}: {error}); skipped", flush=True)
        return None
