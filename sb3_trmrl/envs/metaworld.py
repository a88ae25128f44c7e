"""MetaWorld ML1 and ML45 (v3 envs, hidden goal) as meta-task envs, built from ``metaworld.ML1`` / ``metaworld.ML45``.

The gym ids ``Meta-World/ML1-train`` / ``make_vec`` are not used: in MetaWorld 3.1.1 the ML1 train id yields
the *test* goals (a MetaWorld 3.1.1 quirk). Instead each env holds the benchmark's own task lists:
ML1 has 50 train and 50 different held-out test goal variations of one task; ML45 has 45 train classes x 50
variations and 5 held-out classes x 50 variations. A benchmark is built once per process and
``(name, seed)`` (ML45 takes about 30 s). The goal is hidden: the last 3 observation dims are zeros.

ML1 can also meta-train on a fresh goal per trial (``train_goals="fresh"``, drawn the way MetaWorld draws its
50), a deviation from MetaWorld's protocol that keeps the 50 held-out test goals.
"""

from __future__ import annotations

import pickle
from functools import cache
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle

try:
    import metaworld
    from metaworld.sawyer_xyz_env import SawyerXYZEnv
except ImportError as error:  # pragma: no cover - depends on the installed extras
    raise ImportError(
        "The TrMRL MetaWorld envs need MetaWorld: pip install 'sb3_trmrl[metaworld]' (metaworld==3.1.1 with mujoco==3.3.0)"
    ) from error

from sb3_trmrl.tasks import ListTaskSampler, TaskSampler
from sb3_trmrl.utils import SPLITS, check_choice

__all__ = ["ML1_TASK_NAMES", "TRAIN_GOALS", "FreshGoalTaskSampler", "MetaWorldML1Env", "MetaWorldML45Env", "get_benchmark"]

#: the valid ``train_goals`` values of :class:`MetaWorldML1Env`
TRAIN_GOALS = ("benchmark", "fresh")

#: the valid ``task_name`` values of :class:`MetaWorldML1Env` (all v3 envs)
ML1_TASK_NAMES: list[str] = sorted(metaworld.ML1.ENV_NAMES)


@cache
def get_benchmark(name: str, seed: int = 0) -> metaworld.Benchmark:
    """
    ``metaworld.ML1(name, seed=seed)``, or ``metaworld.ML45(seed=seed)`` for ``name="ML45"``, built once per process.

    :param name: an ML1 task name (e.g. ``"reach-v3"``) or ``"ML45"``
    :param seed: the benchmark seed, which fixes the goal variations
    :return: the (shared, do not modify) benchmark
    """
    if name == "ML45":
        return metaworld.ML45(seed=seed)
    return metaworld.ML1(name, seed=seed)


def _description(task: Any, split: str, task_index: int | None) -> dict[str, Any]:
    """The JSON description of a MetaWorld task (``info["task"]``)."""
    rand_vec = pickle.loads(task.data)["rand_vec"]
    return {"task_name": task.env_name, "split": split, "task_index": task_index, "rand_vec": [float(v) for v in rand_vec]}


class _Describe:
    """A task's description by its split and index in the lists (a class, not a closure, so that it pickles)."""

    def __init__(self, splits: dict[str, list[Any]]) -> None:
        self.index = {task.data: (split, k) for split, tasks in splits.items() for k, task in enumerate(tasks)}

    def __call__(self, task: Any) -> dict[str, Any]:
        return _description(task, *self.index[task.data])


def _task_sampler(benchmark: metaworld.Benchmark) -> ListTaskSampler:
    """The train / test task lists of ``benchmark``; a task is described by its class, split, index and ``rand_vec``."""
    splits = {"train": benchmark.train_tasks, "test": benchmark.test_tasks}
    return ListTaskSampler(splits["train"], splits["test"], _Describe(splits))


class FreshGoalTaskSampler(TaskSampler):
    """
    An ML1 benchmark's 50 held-out test goals, with a train distribution instead of its 50 train goals.

    A train task is a new goal variation drawn as ``metaworld.ML1`` draws its goals: an env of the class with
    an unfrozen task vector is reset, which samples MetaWorld's random reset space under the task's own
    rejection rule (Reach: object and goal at least 15 cm apart in the plane), and the resulting ``rand_vec``
    replaces that of a train task. Each draw is seeded from the trial wrapper's generator. A continuous
    distribution almost surely contains goals within a few cm of every held-out goal, as the MuJoCo tasks'
    does; a held-out goal itself is drawn with probability 0.

    :param benchmark: an ML1 benchmark
    """

    def __init__(self, benchmark: metaworld.Benchmark) -> None:
        self._listed = _task_sampler(benchmark)
        self._listed_data = frozenset(task.data for split in SPLITS for task in self._listed.tasks(split))
        self._template = benchmark.train_tasks[0]
        self._template_data = data = pickle.loads(self._template.data)
        self._drawer: SawyerXYZEnv = data["env_cls"]()
        # What metaworld._make_tasks does to draw a goal: unfreeze the task vector and reset.
        self._drawer._freeze_rand_vec = False
        self._drawer._set_task_called = True
        self._drawer.seeded_rand_vec = True  # draw with the env's seeded generator, not numpy's global one
        inner_kwargs = {k: v for k, v in data.items() if k not in ("env_cls", "rand_vec", "partially_observable")}
        self._drawer._set_task_inner(**inner_kwargs)

    def tasks(self, split: str) -> list[Any] | None:
        check_choice("split", split, SPLITS)
        return None if split == "train" else self._listed.tasks("test")

    def sample_continuous(self, rng: np.random.Generator) -> Any:
        self._drawer.seed(int(rng.integers(2**31)))
        self._drawer.reset()
        data = {**self._template_data, "rand_vec": np.array(self._drawer._last_rand_vec)}
        return metaworld.Task(env_name=self._template.env_name, data=pickle.dumps(data))

    def describe(self, task: Any) -> dict[str, Any]:
        if task.data in self._listed_data:
            return self._listed.describe(task)
        return _description(task, "train", None)  # a drawn goal: no index

    def close(self) -> None:
        """Close the goal-drawing env."""
        self._drawer.close()


class _MetaWorldEnv(gym.Env, EzPickle):
    """
    Shared part of the ML1 and ML45 envs: a float32 view of the current MetaWorld env, seeded by ``reset(seed=...)``.

    :param benchmark: the MetaWorld benchmark
    :param render_mode: passed to the MetaWorld envs (``"human"``, ``"rgb_array"`` or ``"depth_array"``)
    :param task_sampler: the env's tasks (default: the benchmark's train and test lists)
    """

    metadata: dict[str, Any] = {key: SawyerXYZEnv.metadata[key] for key in ("render_modes", "render_fps")}  # noqa: RUF012
    _env: SawyerXYZEnv  # the MetaWorld env of the current task's class

    def __init__(
        self, benchmark: metaworld.Benchmark, render_mode: str | None = None, task_sampler: TaskSampler | None = None
    ) -> None:
        super().__init__()
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"Unknown render_mode {render_mode!r}; expected one of {self.metadata['render_modes']!r}")
        self.render_mode = render_mode
        self.benchmark = benchmark
        self.task_sampler = _task_sampler(benchmark) if task_sampler is None else task_sampler
        self._classes = {**benchmark.train_classes, **benchmark.test_classes}
        self._envs: dict[str, SawyerXYZEnv] = {}
        self.set_task(benchmark.train_tasks[0])  # a MetaWorld env cannot step or reset before set_task
        bounds = self._env.sawyer_observation_space  # the same for every v3 env with a hidden goal
        self.observation_space = spaces.Box(bounds.low.astype(np.float32), bounds.high.astype(np.float32), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)

    def set_task(self, task: Any) -> None:
        """
        Switch to the MetaWorld env of the task's class (created on first use) and set the task (applied at the next reset).

        :param task: a ``metaworld.Task`` of :attr:`task_sampler`
        """
        if task.env_name not in self._envs:
            env = self._classes[task.env_name](render_mode=self.render_mode)  # type: ignore[arg-type]  # checked in __init__
            if self._np_random is not None:  # keep a later-created env reproducible under reset(seed=...)
                env.seed(int(self.np_random.integers(2**31)))
            self._envs[task.env_name] = env
        self._env = self._envs[task.env_name]
        self._env.set_task(task)

    @property
    def goal_position(self) -> np.ndarray:
        """The current task's goal position (x, y, z), hidden from the observation: for analysis, not for policies."""
        return np.array(self._env._target_pos, dtype=np.float64)

    @property
    def hand_position(self) -> np.ndarray:
        """The gripper's tool-centre point (x, y, z), where MetaWorld measures the hand-goal distance."""
        return np.array(self._env.tcp_center, dtype=np.float64)

    @property
    def object_position(self) -> np.ndarray:
        """
        The task's (first) object (x, y, z): the puck Push moves to the goal, where Push and PickPlace measure
        ``info["obj_to_target"]`` from; Reach has a puck too, which plays no part in its task.
        """
        return np.array(self._env._get_pos_objects()[:3], dtype=np.float64)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None:  # MetaWorld's reset ignores its seed argument
            self._env.seed(seed)
        obs, info = self._env.reset()
        return obs.astype(np.float32), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self._env.step(action)
        return obs.astype(np.float32), float(reward), bool(terminated), bool(truncated), info

    def render(self) -> Any:
        return self._env.render()

    def close(self) -> None:
        for env in self._envs.values():
            env.close()
        self.task_sampler.close()


class MetaWorldML1Env(_MetaWorldEnv):
    """
    MetaWorld ML1: one manipulation task with 50 train and 50 held-out test goal variations (goal hidden).

    ``info["task"]`` is ``{"task_name", "split", "task_index", "rand_vec"}``; ``rand_vec`` is MetaWorld's task
    vector (for most tasks the object's initial position then the goal position). Steps return MetaWorld's
    info (with ``success``); an inner episode is truncated at 500 steps.

    :param task_name: a v3 task name such as ``"reach-v3"`` (see :data:`ML1_TASK_NAMES`)
    :param benchmark_seed: seed of ``metaworld.ML1``, which fixes the train and test goals
    :param render_mode: ``"human"``, ``"rgb_array"``, ``"depth_array"`` or None
    :param train_goals: ``"benchmark"`` (ML1's 50 train goals, MetaWorld's protocol) or ``"fresh"`` (a new goal
        per trial from the task's goal distribution, see :class:`FreshGoalTaskSampler`; a deviation from
        MetaWorld's protocol). The test split is ML1's 50 held-out goals either way.
    """

    def __init__(
        self,
        task_name: str | None = None,
        benchmark_seed: int = 0,
        render_mode: str | None = None,
        train_goals: str = "benchmark",
    ) -> None:
        if task_name not in ML1_TASK_NAMES:
            hint = " Pass one, e.g. gym.make('TrMRL-ML1-v0', task_name='reach-v3')." if task_name is None else ""
            raise ValueError(f"Unknown ML1 task_name {task_name!r}; expected one of {ML1_TASK_NAMES!r}.{hint}")
        check_choice("train_goals", train_goals, TRAIN_GOALS)
        self.task_name, self.train_goals, self.benchmark_seed = task_name, train_goals, int(benchmark_seed)
        benchmark = get_benchmark(task_name, self.benchmark_seed)
        sampler = FreshGoalTaskSampler(benchmark) if train_goals == "fresh" else None
        super().__init__(benchmark, render_mode, sampler)
        # pickle / deepcopy rebuild the env from its own arguments (MetaWorld's envs and benchmarks are not picklable)
        EzPickle.__init__(self, task_name, benchmark_seed, render_mode, train_goals)


class MetaWorldML45Env(_MetaWorldEnv):
    """
    MetaWorld ML45: train on 45 task classes x 50 variations, test on 5 held-out classes x 50 variations (goal hidden).

    One MetaWorld env per class, created when a task of that class is first set. ``info["task"]`` is as in
    :class:`MetaWorldML1Env`; ``task_name`` tells the class.

    :param benchmark_seed: seed of ``metaworld.ML45``, which fixes the variations
    :param render_mode: ``"human"``, ``"rgb_array"``, ``"depth_array"`` or None
    """

    def __init__(self, benchmark_seed: int = 0, render_mode: str | None = None) -> None:
        self.benchmark_seed = int(benchmark_seed)
        super().__init__(get_benchmark("ML45", self.benchmark_seed), render_mode)
        EzPickle.__init__(self, benchmark_seed, render_mode)  # pickle / deepcopy rebuild it from its arguments
