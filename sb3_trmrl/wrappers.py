"""Trials (several inner episodes of one task = one gymnasium episode) and the transition-window observation."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding

from sb3_trmrl.layout import MASK_KEY, TRANSITIONS_KEY, TransitionLayout, current_token
from sb3_trmrl.tasks import MetaTaskEnv
from sb3_trmrl.utils import SPLITS, check_choice, check_positive_int

__all__ = [
    "MEMORY_MODES",
    "TRIAL_ENDS",
    "CurrentTokenWrapper",
    "TaskObservationWrapper",
    "TransitionWindowWrapper",
    "TrialWrapper",
    "make_meta_env",
    "task_vector",
]

MEMORY_MODES = ("episode", "trial")
TRIAL_ENDS = ("terminated", "truncated")


class TrialWrapper(gym.Wrapper):
    """
    Turn a meta-task env into trials: one gymnasium episode = ``episodes_per_trial`` inner episodes of one task.

    The task is drawn at each (outer) reset from this wrapper's seeded generator (``split="test"`` draws from
    the fixed held-out tasks; ``task_index`` or ``reset(options={"task_index": k})`` picks the k-th one).
    Inner episodes end when the inner env terminates (e.g. an Ant fall) or truncates, or after
    ``episode_length``; they are reset here, without ending the gymnasium episode. As in the paper's
    code, the trial's end is a termination by default (no value bootstrap).

    Every step's info carries ``task`` (JSON description), ``episode_in_trial`` (index of the inner episode
    the returned observation belongs to) and, on the step that reset the inner env, ``inner_reset=True``
    and ``inner_terminated``. The last step of a trial adds ``episode_returns``, and when the inner env
    reports ``info["success"]`` (MetaWorld), ``episode_successes`` and ``is_success`` (success of the last
    inner episode, which SB3 logs as ``rollout/success_rate``).

    :param env: a meta-task env (see :class:`sb3_trmrl.tasks.MetaTaskEnv`)
    :param episodes_per_trial: inner episodes per trial (K)
    :param episode_length: length of an inner episode (None: only the inner env decides)
    :param split: ``"train"`` or ``"test"`` task set
    :param task_index: always use this task of the split (for evaluation); None draws one per trial
    :param trial_end: ``"terminated"`` (paper: no bootstrap at a trial's end) or ``"truncated"``
    """

    def __init__(
        self,
        env: gym.Env,
        episodes_per_trial: int = 2,
        episode_length: int | None = None,
        split: str = "train",
        task_index: int | None = None,
        trial_end: str = "terminated",
    ) -> None:
        super().__init__(env)
        if not isinstance(env, MetaTaskEnv):
            raise TypeError(f"TrialWrapper needs an env with `task_sampler` and `set_task`, got {env!r}")
        self.episodes_per_trial = check_positive_int("episodes_per_trial", episodes_per_trial)
        self.episode_length = None if episode_length is None else check_positive_int("episode_length", episode_length)
        check_choice("split", split, SPLITS)
        check_choice("trial_end", trial_end, TRIAL_ENDS)
        self.split, self.trial_end = split, trial_end
        self.task_sampler = env.task_sampler
        self.task_index = task_index
        if task_index is not None:
            self.task_sampler.get(split, task_index)  # validates the index early
        self._task_rng, _ = seeding.np_random()
        self._task: Any = None
        self._task_info: dict[str, Any] = {}
        self._episode = 0
        self._step_in_episode = 0
        self._returns: list[float] = []
        self._successes: list[bool] = []
        self._current_return = 0.0
        self._current_success = False

    @property
    def task(self) -> Any:
        """The current trial's task."""
        return self._task

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        if seed is not None:
            self._task_rng, _ = seeding.np_random(seed)
        task_index = (options or {}).get("task_index", self.task_index)
        if task_index is None:
            self._task = self.task_sampler.sample(self.split, self._task_rng)
        else:
            self._task = self.task_sampler.get(self.split, task_index)
        self._task_info = self.task_sampler.describe(self._task)
        self.env.set_task(self._task)  # type: ignore[attr-defined]
        obs, info = self.env.reset(seed=seed)
        self._episode = 0
        self._returns, self._successes = [], []
        self._start_inner_episode()
        info["task"], info["episode_in_trial"] = self._task_description(), 0
        return obs, info

    def _task_description(self) -> dict[str, Any]:
        # A fresh copy per step: users (and gymnasium's checker) may keep or modify the infos they get.
        return {key: list(value) if isinstance(value, list) else value for key, value in self._task_info.items()}

    def _start_inner_episode(self) -> None:
        self._step_in_episode = 0
        self._current_return = 0.0
        self._current_success = False

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._step_in_episode += 1
        self._current_return += float(reward)
        if "success" in info:
            self._current_success = self._current_success or bool(info["success"] >= 1.0)
        info["task"], info["episode_in_trial"] = self._task_description(), self._episode
        horizon_hit = self.episode_length is not None and self._step_in_episode >= self.episode_length
        if not (terminated or truncated or horizon_hit):
            return obs, reward, False, False, info

        self._returns.append(self._current_return)
        if "success" in info:
            self._successes.append(self._current_success)
        self._episode += 1
        if self._episode >= self.episodes_per_trial:
            info["episode_returns"] = list(self._returns)
            if self._successes:
                info["episode_successes"] = list(self._successes)
                info["is_success"] = self._successes[-1]
            end_by_termination = self.trial_end == "terminated"
            return obs, reward, end_by_termination, not end_by_termination, info

        info["inner_reset"], info["inner_terminated"] = True, bool(terminated)
        info["final_inner_observation"] = obs
        obs, _ = self.env.reset()
        self._start_inner_episode()
        info["episode_in_trial"] = self._episode
        return obs, reward, False, False, info


class TransitionWindowWrapper(gym.Wrapper):
    """
    Observe the last ``n_transitions`` tokens ``[s_t, a_{t-1}, r_{t-1}, done_{t-1}]`` plus a validity mask.

    The layout is :class:`sb3_trmrl.layout.TransitionLayout`: oldest token first, the current token last,
    zero right-padding after it (mask 0). An episode's first token has zero action, reward and done. With
    ``memory="episode"`` (the paper's code) the window is cleared at every inner episode start; with
    ``memory="trial"`` it is carried across the inner episodes of a trial and the first token of inner
    episode k > 0 holds the last action and reward of episode k-1 with ``done = 1``.

    >>> from sb3_trmrl.envs.toy import PointGoalEnv
    >>> env = TransitionWindowWrapper(TrialWrapper(PointGoalEnv(), episode_length=20), n_transitions=4)
    >>> obs, _ = env.reset(seed=0)
    >>> obs["transitions"].shape, obs["mask"].tolist()
    ((4, 6), [1.0, 0.0, 0.0, 0.0])

    :param env: env with flat Box observations and actions (usually a :class:`TrialWrapper`)
    :param n_transitions: window length N (the paper's ``wm_size``: 5)
    :param memory: ``"episode"`` or ``"trial"``
    """

    def __init__(self, env: gym.Env, n_transitions: int = 5, memory: str = "episode") -> None:
        super().__init__(env)
        self.n_transitions = check_positive_int("n_transitions", n_transitions)
        check_choice("memory", memory, MEMORY_MODES)
        self.memory = memory
        obs_space, action_space = env.observation_space, env.action_space
        if not isinstance(obs_space, spaces.Box) or not isinstance(action_space, spaces.Box):
            raise TypeError(
                f"TransitionWindowWrapper needs Box observation and action spaces, got {obs_space!r} and {action_space!r}"
            )
        self.layout = TransitionLayout(int(np.prod(obs_space.shape)), int(np.prod(action_space.shape)))
        self.observation_space = self.layout.observation_space(self.n_transitions)
        self._tokens = np.zeros((self.n_transitions, self.layout.token_dim), dtype=np.float32)
        self._n_valid = 0

    def _clear(self) -> None:
        self._tokens[:] = 0.0
        self._n_valid = 0

    def _push(self, obs: Any, action: Any, reward: float, done: float) -> dict[str, np.ndarray]:
        if self._n_valid < self.n_transitions:
            row = self._n_valid
            self._n_valid += 1
        else:
            self._tokens[:-1] = self._tokens[1:]
            row = self.n_transitions - 1
        self.layout.write_token(self._tokens[row], obs, action, reward, done)
        mask = np.zeros(self.n_transitions, dtype=np.float32)
        mask[: self._n_valid] = 1.0
        return {TRANSITIONS_KEY: self._tokens.copy(), MASK_KEY: mask}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._clear()
        return self._push(obs, None, 0.0, 0.0), info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        if info.get("inner_reset", False):
            if self.memory == "episode":
                self._clear()
                return self._push(obs, None, 0.0, 0.0), reward, terminated, truncated, info
            return self._push(obs, action, float(reward), 1.0), reward, terminated, truncated, info
        return self._push(obs, action, float(reward), 0.0), reward, terminated, truncated, info


class CurrentTokenWrapper(gym.ObservationWrapper):
    """
    Reduce a window observation to its current token, a flat Box for the baselines.

    ``state_only=True`` keeps only ``s_t`` (a memoryless MLP's input); ``state_only=False`` keeps the whole token
    ``[s_t, a_{t-1}, r_{t-1}, done_{t-1}]`` (RL²'s input: use ``n_transitions=1, memory="trial"`` and a recurrent policy).

    >>> import gymnasium as gym, sb3_trmrl
    >>> CurrentTokenWrapper(gym.make("TrMRL-PointGoal-v0"), state_only=True).observation_space.shape
    (2,)

    :param env: an env whose stack contains a :class:`TransitionWindowWrapper`
    :param state_only: keep only the state part of the token
    """

    def __init__(self, env: gym.Env, state_only: bool = False) -> None:
        super().__init__(env)
        self.layout: TransitionLayout = env.get_wrapper_attr("layout")
        self._part = self.layout.state if state_only else slice(0, self.layout.token_dim)
        size = self.layout.obs_dim if state_only else self.layout.token_dim
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float32)

    def observation(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        return current_token(observation)[self._part].copy()


def task_vector(description: dict[str, Any]) -> np.ndarray:
    """
    The numbers of a task description (scalars and number lists, in key order; indices and names skipped).

    >>> task_vector({"goal_velocity": 1.5}).tolist()
    [1.5]
    >>> task_vector({"task_name": "reach-v3", "task_index": 3, "rand_vec": [0.5, 0.25]}).tolist()
    [0.5, 0.25]
    """
    values: list[float] = []
    for key, value in description.items():
        if key == "task_index" or isinstance(value, bool | str):
            continue
        values.extend(float(v) for v in (value if isinstance(value, list | tuple) else [value]))
    return np.asarray(values, dtype=np.float32)


class TaskObservationWrapper(gym.Wrapper):
    """
    The oracle baseline's observation: the current state ``s_t`` followed by the task's parameters
    (:func:`task_vector` of ``info["task"]``, zero-padded to the longest of the env's tasks), a flat Box for a
    memoryless MLP: the reference upper bound. On ML45 it sees the goal vector but not the task class.

    :param env: an env whose stack contains a :class:`TrialWrapper` and a :class:`TransitionWindowWrapper`
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.layout: TransitionLayout = env.get_wrapper_attr("layout")
        sampler = env.get_wrapper_attr("task_sampler")
        # The longest task vector of both splits: MetaWorld's rand_vec length differs between ML45 classes.
        tasks = [*(sampler.tasks("train") or []), *sampler.tasks("test")]
        self._n_task = max(len(task_vector(sampler.describe(task))) for task in tasks)
        shape = (self.layout.obs_dim + self._n_task,)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=shape, dtype=np.float32)
        self._task = np.zeros(self._n_task, dtype=np.float32)

    def _observation(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        return np.concatenate([current_token(observation)[self.layout.state], self._task])

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        observation, info = self.env.reset(seed=seed, options=options)
        self._task = np.zeros(self._n_task, dtype=np.float32)
        values = task_vector(info["task"])
        self._task[: len(values)] = values  # zero-padded to the longest task vector
        return self._observation(observation), info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        observation, reward, terminated, truncated, info = self.env.step(action)
        return self._observation(observation), reward, terminated, truncated, info


def make_meta_env(
    env: gym.Env,
    episodes_per_trial: int,
    episode_length: int | None,
    n_transitions: int = 5,
    memory: str = "episode",
    split: str = "train",
    task_index: int | None = None,
    trial_end: str = "terminated",
) -> TransitionWindowWrapper:
    """
    Wrap a meta-task env into trials with the transition-window observation (what every ``TrMRL-*`` id returns).

    :param env: the meta-task env
    :param episodes_per_trial: inner episodes per trial
    :param episode_length: length of an inner episode
    :param n_transitions: window length N
    :param memory: ``"episode"`` or ``"trial"``
    :param split: ``"train"`` or ``"test"``
    :param task_index: fixed task of the split, or None
    :param trial_end: ``"terminated"`` or ``"truncated"``
    :return: the wrapped env
    """
    trial = TrialWrapper(env, episodes_per_trial, episode_length, split, task_index, trial_end)
    return TransitionWindowWrapper(trial, n_transitions, memory)
