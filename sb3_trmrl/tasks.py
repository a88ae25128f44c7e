"""Task samplers: the train distribution and the fixed held-out test tasks of each meta-task family."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np

from sb3_trmrl.utils import SPLITS, check_choice, check_positive_int

__all__ = ["ContinuousTaskSampler", "DiscreteTaskSampler", "ListTaskSampler", "MetaTaskEnv", "TaskSampler"]


class TaskSampler(ABC):
    """
    A meta-task family's task set: a train distribution and a fixed list of held-out test tasks.

    Tasks are opaque to the trial wrapper: it draws them with :meth:`sample`, hands them to the env's
    ``set_task`` and logs :meth:`describe` (a JSON-serialisable dict) in every step's ``info["task"]``.
    """

    @abstractmethod
    def tasks(self, split: str) -> Sequence[Any] | None:
        """
        The finite task list of ``split``, or ``None`` for a continuous distribution (train split only).

        :param split: ``"train"`` or ``"test"``
        """

    def sample_continuous(self, rng: np.random.Generator) -> Any:
        """
        Draw one task from the continuous train distribution (only called when ``tasks("train")`` is ``None``; a
        sampler with a continuous train split overrides it).

        :param rng: the env's seeded generator
        """
        raise NotImplementedError(
            f"{type(self).__name__} lists its train tasks: it has no continuous distribution to draw from"
        )

    @abstractmethod
    def describe(self, task: Any) -> dict[str, Any]:
        """
        JSON-serialisable description of ``task``, e.g. ``{"goal_velocity": 1.3}``.

        :param task: a task of this sampler
        """

    def close(self) -> None:  # noqa: B027  (an optional hook with a no-op default, not abstract)
        """Release what the sampler holds (nothing by default; an env that owns a sampler calls this in ``close``)."""

    def sample(self, split: str, rng: np.random.Generator) -> Any:
        """
        Draw one task of ``split`` with ``rng``: uniformly from the finite list, else from the distribution.

        :param split: ``"train"`` or ``"test"``
        :param rng: the env's seeded generator
        """
        check_choice("split", split, SPLITS)
        tasks = self.tasks(split)
        if tasks is None:
            return self.sample_continuous(rng)
        return tasks[int(rng.integers(len(tasks)))]

    def get(self, split: str, index: int) -> Any:
        """
        The ``index``-th task of a finite split (held-out test tasks always are); wraps around its length.

        :param split: ``"train"`` or ``"test"``
        :param index: task index, ``>= 0``
        """
        check_choice("split", split, SPLITS)
        tasks = self.tasks(split)
        if tasks is None:
            raise ValueError(f"The {split!r} split of {type(self).__name__} is a continuous distribution: no task_index")
        if not isinstance(index, int | np.integer) or index < 0:
            raise ValueError(f"task_index must be an int >= 0, got {index!r}")
        return tasks[int(index) % len(tasks)]


class ContinuousTaskSampler(TaskSampler):
    """
    A scalar task parameter: train ~ U[low, high], test = ``n_test_tasks`` evenly spread bin midpoints.

    >>> sampler = ContinuousTaskSampler("goal_velocity", 0.0, 3.0, n_test_tasks=3)
    >>> sampler.tasks("test")
    [0.5, 1.5, 2.5]
    >>> sampler.describe(0.5)
    {'goal_velocity': 0.5}

    :param name: key of the parameter in ``info["task"]``
    :param low: lower bound of the train distribution
    :param high: upper bound of the train distribution
    :param n_test_tasks: number of held-out test tasks
    """

    def __init__(self, name: str, low: float, high: float, n_test_tasks: int = 20) -> None:
        low, high = float(low), float(high)
        if not np.isfinite(low) or not np.isfinite(high) or low > high:
            raise ValueError(f"{name} range must be finite with low <= high, got ({low!r}, {high!r})")
        check_positive_int("n_test_tasks", n_test_tasks)
        self.name, self.low, self.high = name, low, high
        width = (high - low) / n_test_tasks
        self._test = [float(low + (k + 0.5) * width) for k in range(n_test_tasks)]

    def tasks(self, split: str) -> list[float] | None:
        check_choice("split", split, SPLITS)
        return None if split == "train" else self._test

    def sample_continuous(self, rng: np.random.Generator) -> float:
        return float(rng.uniform(self.low, self.high))

    def describe(self, task: Any) -> dict[str, Any]:
        return {self.name: float(task)}


class DiscreteTaskSampler(TaskSampler):
    """
    A few discrete task values (e.g. a direction ±1): train and test are the same list, since nothing is held out.

    :param name: key of the parameter in ``info["task"]``
    :param values: the task values
    """

    def __init__(self, name: str, values: Sequence[float]) -> None:
        self.name, self._values = name, [float(v) for v in values]
        if not self._values:
            raise ValueError(f"DiscreteTaskSampler {name!r} needs at least one task value, got {values!r}")

    def tasks(self, split: str) -> list[float]:
        check_choice("split", split, SPLITS)
        return self._values

    def describe(self, task: Any) -> dict[str, Any]:
        return {self.name: float(task)}


class ListTaskSampler(TaskSampler):
    """
    Finite, disjoint train and test lists of arbitrary task objects (MetaWorld goals or classes).

    :param train: the train tasks
    :param test: the held-out test tasks
    :param describe: function giving the JSON description of a task
    """

    def __init__(self, train: Sequence[Any], test: Sequence[Any], describe: Any) -> None:
        self._splits = {"train": list(train), "test": list(test)}
        empty = [split for split, tasks in self._splits.items() if not tasks]
        if empty:
            raise ValueError(f"ListTaskSampler needs tasks in both splits; {empty!r} is empty")
        self._describe = describe

    def tasks(self, split: str) -> list[Any]:
        check_choice("split", split, SPLITS)
        return self._splits[split]

    def describe(self, task: Any) -> dict[str, Any]:
        return self._describe(task)


@runtime_checkable
class MetaTaskEnv(Protocol):
    """What :class:`sb3_trmrl.wrappers.TrialWrapper` needs of the env it wraps: a sampler and ``set_task``."""

    task_sampler: TaskSampler

    def set_task(self, task: Any) -> None:
        """Make ``task`` the task of the following inner episodes (applied at the next reset)."""
