"""The meta-test itself (held-out tasks × sequential episodes, frozen parameters): its rollout and its result. What
it runs on, :class:`~sb3_trmrl.meta_tests.MetaTestSpec`, lives in :mod:`sb3_trmrl.meta_tests` (importable from here too)."""

from __future__ import annotations

import copy
import json
import os
from collections.abc import Callable, Iterator
from dataclasses import MISSING, asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.preprocessing import preprocess_obs
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecNormalize

from sb3_trmrl.meta_tests import (
    EVALUATION_OWNED_KEYS,
    META_TEST_PROTOCOLS,
    MetaTestProtocol,
    MetaTestSpec,
    check_env_id,
)

__all__ = [
    "EVALUATION_OWNED_KEYS",
    "META_EVAL_LOG",
    "META_TEST_PROTOCOLS",
    "MetaEvalResult",
    "MetaTestProtocol",
    "MetaTestSpec",
    "check_env_id",
    "envs_for_model",
    "evaluate_meta",
    "frozen_normalization",
    "make_eval_vec_env",
    "meta_eval_rank",
    "read_meta_eval_log",
    "spread_indices",
    "task_rollout",
    "tasks_vec_env",
]


@dataclass
class MetaEvalResult:
    """
    Outcome of :func:`evaluate_meta`. Means and standard deviations are over tasks, per episode index.

    :param env_id: the evaluated env id
    :param split: task split
    :param n_tasks: number of tasks (one trial each)
    :param n_episodes: sequential episodes per trial
    :param returns_per_episode: mean return of the k-th episode of a trial
    :param returns_std_per_episode: its standard deviation over tasks
    :param success_per_episode: success rate of the k-th episode (None when the env reports no success)
    :param success_std_per_episode: its standard deviation over tasks
    :param reward_per_step: mean reward at each timestep of a trial (the online-adaptation curve; NaN where
        no task's trial lasted that long)
    :param per_task: for each task, its description, per-episode returns and successes
    :param deterministic: whether the actions were the policy's mean (None: not recorded, a result saved
        before sb3_trmrl recorded it)
    :param seed: the envs' seed (task k got ``seed + k``) and the action sampler's
    :param env_kwargs: the extra env kwargs evaluated on (e.g. the OOD ``velocity_range``), None for none; stored
        as JSON would hold them (tuples as lists, other non-JSON values as their ``repr``)
    :param n_exploration_episodes: leading episodes of each trial that :meth:`evaluation_success` leaves out
    :param features: optional current-token transformer outputs, ``(n_records, d_model)`` (for the PCA plot)
    :param feature_tasks: the task index of each row of ``features``
    """

    env_id: str
    split: str
    n_tasks: int
    n_episodes: int
    returns_per_episode: list[float]
    returns_std_per_episode: list[float]
    success_per_episode: list[float] | None
    success_std_per_episode: list[float] | None
    reward_per_step: list[float]
    per_task: list[dict[str, Any]]
    deterministic: bool | None = None
    seed: int | None = None
    env_kwargs: dict[str, Any] | None = None
    n_exploration_episodes: int = 0
    features: np.ndarray | None = field(default=None, repr=False)
    feature_tasks: np.ndarray | None = field(default=None, repr=False)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (without the features)."""
        data = asdict(self)
        data.pop("features")
        data.pop("feature_tasks")
        data["reward_per_step"] = [None if np.isnan(value) else value for value in self.reward_per_step]
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> MetaEvalResult:
        """
        The result saved by :meth:`to_dict` (e.g. the JSON of ``sb3-trmrl evaluate --output``), without features.

        :param data: a dict from :meth:`to_dict`
        :raises ValueError: naming the keys of a meta-test result that ``data`` lacks
        """
        data = dict(data)
        required = [item.name for item in fields(cls) if item.default is MISSING and item.default_factory is MISSING]
        missing = [key for key in required if key not in data]
        if missing:
            raise ValueError(f"Not a saved meta-test result: it lacks {missing!r}")
        data["reward_per_step"] = [np.nan if value is None else value for value in data["reward_per_step"]]
        return cls(**data)

    def score(self) -> float:
        """The mean success over the trial's episodes, else (no success reported) the mean return."""
        per_episode = self.success_per_episode if self.success_per_episode is not None else self.returns_per_episode
        return float(np.mean(per_episode))

    def save(self, path: str | os.PathLike) -> Path:
        """
        Write :meth:`to_dict` as JSON to ``path`` (atomically: a kill leaves the old file or none, never half of one)
        and, when the result holds features, ``<stem>_features.npz`` beside it (what ``sb3-trmrl plot`` reads for the
        PCA plot).

        :param path: the JSON path
        :return: the path
        """
        from sb3_trmrl.checkpoints import write_atomically

        path = Path(path)
        write_atomically(path, lambda file: file.write(json.dumps(self.to_dict(), indent=2).encode()))
        if self.features is not None and self.feature_tasks is not None:
            np.savez_compressed(
                path.with_name(path.stem + "_features.npz"), features=self.features, feature_tasks=self.feature_tasks
            )
        return path

    def evaluation_success(self) -> float | None:
        """
        The success rate over the evaluation episodes: every task's episodes after its first
        ``n_exploration_episodes`` (all of them when that is 0); None when the env reports no success.
        """
        if self.success_per_episode is None:
            return None
        return float(np.mean(self.success_per_episode[self.n_exploration_episodes :]))

    def table(self) -> str:
        """A per-episode-index table as text."""
        actions = {True: ", mean actions", False: ", sampled actions", None: ""}[self.deterministic]
        kwargs = f", env_kwargs={self.env_kwargs!r}" if self.env_kwargs else ""
        lines = [
            f"{self.env_id} ({self.split} split{kwargs}): {self.n_tasks} tasks x {self.n_episodes} episodes{actions}",
            "episode  return (mean ± std)  success",
        ]
        for k, (mean, std) in enumerate(zip(self.returns_per_episode, self.returns_std_per_episode, strict=True)):
            success = "" if self.success_per_episode is None else f"{self.success_per_episode[k]:.2f}"
            lines.append(f"{k + 1:>7}  {mean:>10.2f} ± {std:<8.2f}  {success}")
        if self.n_exploration_episodes and self.success_per_episode is not None:
            first = self.n_exploration_episodes + 1
            lines.append(f"success over evaluation episodes {first}-{self.n_episodes}: {self.evaluation_success():.3f}")
        return "\n".join(lines)


def spread_indices(n_available: int, n_tasks: int) -> list[int]:
    """
    ``n_tasks`` task indices spread evenly over a list of ``n_available`` tasks (cycling when there are fewer).

    >>> spread_indices(20, 5), spread_indices(2, 5)
    ([2, 6, 10, 14, 18], [0, 1, 0, 1, 0])
    """
    if n_tasks >= n_available:
        return [k % n_available for k in range(n_tasks)]
    return [int((k + 0.5) * n_available / n_tasks) for k in range(n_tasks)]


def make_eval_vec_env(
    env_id: str,
    n_tasks: int,
    n_episodes: int,
    split: str = "test",
    env_kwargs: dict[str, Any] | None = None,
    wrapper_class: Callable[[gym.Env], gym.Env] | None = None,
) -> DummyVecEnv:
    """
    One env per task, each trial ``n_episodes`` long. With a finite task list (every test split), env k always
    plays the k-th of ``n_tasks`` tasks spread evenly over the list (:func:`spread_indices`, so a few tasks
    still cover the distribution, and ML45's classes); a continuous train split draws each env's tasks from
    its own seed.

    :param env_id: a ``TrMRL-*`` id
    :param n_tasks: number of tasks
    :param n_episodes: episodes per trial
    :param split: task split
    :param env_kwargs: extra kwargs for ``gym.make`` (e.g. ``velocity_range=(3, 4)`` for OOD)
    :param wrapper_class: wrapper applied to each env (a baseline's observation wrapper), or None
    :return: the vectorised envs
    """
    protocol = MetaTestProtocol(n_tasks, n_episodes, deterministic=True)
    return tasks_vec_env(MetaTestSpec(env_id, protocol, split, env_kwargs=env_kwargs or {}, wrapper_class=wrapper_class))


def tasks_vec_env(spec: MetaTestSpec) -> DummyVecEnv:
    """
    The envs of a meta-test, one per task (:func:`make_eval_vec_env`), without normalisation.

    :param spec: the meta-test
    :return: the vectorised envs
    """
    env_id, split = spec.env_id, spec.split

    def make(task_index: int | None) -> Callable[[], gym.Env]:
        def factory() -> gym.Env:
            env = gym.make(env_id, split=split, task_index=task_index, episodes_per_trial=spec.n_episodes, **spec.env_kwargs)
            return env if spec.wrapper_class is None else spec.wrapper_class(env)

        return factory

    probe = gym.make(env_id, **spec.env_kwargs)
    try:
        sampler = probe.get_wrapper_attr("task_sampler")
    except AttributeError:
        raise ValueError(
            f"{env_id!r} is not a meta-task id (its env has no task_sampler): give a TrMRL-* id or one registered by"
            " sb3_trmrl.register_meta_task"
        ) from None
    finally:
        probe.close()
    tasks = sampler.tasks(split)
    n_tasks = spec.n_tasks
    indices: list[int | None] = [None] * n_tasks if tasks is None else list(spread_indices(len(tasks), n_tasks))
    return DummyVecEnv([make(index) for index in indices])


def evaluate_meta(
    model: BaseAlgorithm,
    env_id: str | MetaTestSpec,
    n_tasks: int | None = None,
    n_episodes: int | None = None,
    split: str | None = None,
    deterministic: bool | None = None,
    seed: int | None = None,
    env_kwargs: dict[str, Any] | None = None,
    normalization: VecNormalize | str | None = None,
    record_features: bool = False,
    wrapper_class: Callable[[gym.Env], gym.Env] | None = None,
    n_exploration_episodes: int | None = None,
    protocol: MetaTestProtocol | str | None = None,
) -> MetaEvalResult:
    """
    The paper's meta-test protocol: for each of ``n_tasks`` held-out tasks, one trial of ``n_episodes``
    sequential episodes with frozen parameters (the paper's fast-adaptation test, ``protocol="paper"``: 20 tasks ×
    6 episodes, deterministic; the official code's MetaWorld protocol is ``protocol="paper_metaworld"``).

    Give a :class:`~sb3_trmrl.meta_tests.MetaTestSpec`, or an env id and the settings that differ from the paper's
    protocol: the keywords change the spec's settings (None leaves one as the spec, or the paper's protocol for an
    id, has it), and the whole is checked once before any env is built.

    Tasks run side by side in one ``DummyVecEnv`` (see :func:`make_eval_vec_env` for which tasks), so the
    policy sees one batch per step. Same seed → same numbers, stochastic actions included (they are drawn
    from a forked torch RNG seeded with ``seed``, which leaves the caller's RNG untouched).

    :param model: a trained SB3 model (TrMRLPolicy or a baseline whose observation space matches the env)
    :param env_id: a ``TrMRL-*`` id, or the meta-test's spec
    :param n_tasks: number of held-out tasks (the paper's: 20)
    :param n_episodes: sequential episodes per task (6)
    :param split: ``"test"`` (held-out tasks, the default) or ``"train"``
    :param deterministic: use the mean action (True)
    :param seed: seed of the envs (task k gets ``seed + k``; 0)
    :param env_kwargs: extra env kwargs, e.g. ``{"velocity_range": (3, 4)}`` for HalfCheetahVel's OOD test
    :param normalization: the training ``VecNormalize`` (or a path to its saved stats), if the model used one
    :param record_features: also return the policy's features of each observation (TrMRL: the current token's
        transformer output, for the working-memory PCA; an MLP baseline's are its flattened input)
    :param wrapper_class: the observation wrapper the model was trained with (baselines), or None
    :param n_exploration_episodes: leading episodes of each trial that the result's
        :meth:`~MetaEvalResult.evaluation_success` leaves out (they run all the same; 0)
    :param protocol: a :class:`~sb3_trmrl.meta_tests.MetaTestProtocol` or the name of one of
        :data:`~sb3_trmrl.meta_tests.META_TEST_PROTOCOLS`, before the keywords above change it
    :return: the per-episode and per-step results
    """
    if not isinstance(model, BaseAlgorithm):
        raise TypeError(f"model must be a trained SB3 model (PPO.load(path), say), got {model!r}")
    spec = MetaTestSpec.of(
        env_id,
        protocol=protocol,
        n_tasks=n_tasks,
        n_episodes=n_episodes,
        deterministic=deterministic,
        n_exploration_episodes=n_exploration_episodes,
        split=split,
        seed=seed,
        env_kwargs=env_kwargs,
        normalization=normalization,
        wrapper_class=wrapper_class,
    )
    tasks_env = tasks_vec_env(spec)
    vec_env: VecEnv = tasks_env
    try:
        vec_env = envs_for_model(model, tasks_env, spec.normalization, spec.described(), "Evaluate")
    except BaseException:
        tasks_env.close()
        raise
    devices = [model.device.index or 0] if model.device.type == "cuda" else []
    with th.random.fork_rng(devices=devices):
        th.manual_seed(spec.seed)
        result = _run_trials(model, vec_env, tasks_env, spec, record_features)
    result.deterministic, result.seed = spec.deterministic, spec.seed
    result.n_exploration_episodes = spec.protocol.n_exploration_episodes
    # JSON-normal (tuples as lists, other non-JSON values as their repr), so that a saved result reloads as it was
    result.env_kwargs = json.loads(json.dumps(dict(spec.env_kwargs), default=repr)) if spec.env_kwargs else None
    return result


def task_rollout(
    model: BaseAlgorithm,
    vec_env: VecEnv,
    seed: int = 0,
    deterministic: bool = True,
    before_step: Callable[[int], None] | None = None,
) -> Iterator[tuple[Any, np.ndarray, np.ndarray, list[dict[str, Any]], np.ndarray]]:
    """
    Play one trial per env of ``vec_env`` (one env per task, :func:`make_eval_vec_env`) with frozen parameters,
    carrying a recurrent model's state, until every env has finished its trial: the loop of :func:`evaluate_meta`
    and of :func:`sb3_trmrl.video.record_trial`.

    :param model: the trained model
    :param vec_env: the tasks' envs (with frozen normalisation, if any)
    :param seed: env seed (task k gets ``seed + k``); the envs are reset on the first ``next``
    :param deterministic: mean actions
    :param before_step: called with the step index before each step's actions are chosen (a video renders there)
    :return: per step, the observation the actions were taken on, then the step's rewards, dones and infos, and
        which envs were still in their trial before the step (a copy; an env leaves after its done)
    """
    vec_env.seed(seed)
    obs = vec_env.reset()
    active = np.ones(vec_env.num_envs, dtype=bool)
    state, episode_start, step = None, np.ones(vec_env.num_envs, dtype=bool), 0
    while active.any():
        if before_step is not None:
            before_step(step)
        step += 1
        actions, state = model.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)  # type: ignore[arg-type]
        next_obs, rewards, dones, infos = vec_env.step(actions)
        episode_start = dones
        yield obs, rewards, dones, infos, active.copy()
        active &= ~dones
        obs = next_obs


def _run_trials(
    model: BaseAlgorithm, vec_env: VecEnv, tasks_env: DummyVecEnv, spec: MetaTestSpec, record_features: bool
) -> MetaEvalResult:
    n_tasks = vec_env.num_envs
    step_rewards: list[np.ndarray] = []
    final_infos: list[dict[str, Any]] = [{} for _ in range(n_tasks)]
    features, feature_tasks = [], []
    task_descriptions: list[dict[str, Any]] = []
    for obs, rewards, dones, infos, active in task_rollout(model, vec_env, spec.seed, spec.deterministic):
        if not task_descriptions:  # the rollout's reset has run; no trial ends on its first step
            task_descriptions = [info["task"] for info in tasks_env.reset_infos]
        if record_features:
            features.append(_current_features(model, obs)[active])
            feature_tasks.append(np.flatnonzero(active))
        step_rewards.append(np.where(active, rewards, np.nan))  # raw rewards: a frozen VecNormalize leaves them
        for k in np.flatnonzero(active & dones):
            final_infos[k] = infos[k]
    vec_env.close()
    return _summarise(
        spec.env_id,
        spec.split,
        spec.n_episodes,
        task_descriptions,
        final_infos,
        np.stack(step_rewards),
        features,
        feature_tasks,
    )


def envs_for_model(
    model: BaseAlgorithm, vec_env: VecEnv, normalization: VecNormalize | str | None, described: str, verb: str
) -> VecEnv:
    """
    ``vec_env`` for ``model``: its observation space checked against the model's first (the stats would only assert
    it), then under the run's frozen ``normalization``, if any (:func:`frozen_normalization`).

    :param model: the trained model
    :param vec_env: the envs built for it
    :param normalization: the training VecNormalize or the path of its stats, or None
    :param described: how the envs were built, for the message (the id, its kwargs)
    :param verb: what the caller does, for the message (``"Evaluate"``, ``"Record"``)
    :return: the envs, normalised when ``normalization`` is given
    :raises ValueError: when the spaces differ
    """
    if vec_env.observation_space != model.observation_space:
        raise ValueError(
            f"The model's observation space {model.observation_space!r} does not match {described}: "
            f"{vec_env.observation_space!r}. {verb} with the env (and kwargs) it was trained on."
        )
    return vec_env if normalization is None else frozen_normalization(normalization, vec_env)


def frozen_normalization(normalization: VecNormalize | str, vec_env: VecEnv) -> VecNormalize:
    """
    ``vec_env`` under a trained run's VecNormalize statistics, frozen for evaluation: no updates, raw rewards.

    :param normalization: the stats (a ``.pkl`` path or a VecNormalize whose ``obs_rms`` is copied)
    :param vec_env: the evaluation envs
    :return: the normalised envs
    :raises FileNotFoundError: for a path that does not exist
    :raises ValueError: for a file that is not VecNormalize stats, or stats of another observation space
    """
    if isinstance(normalization, str | os.PathLike):
        path = str(normalization)
        if not os.path.isfile(path):
            raise FileNotFoundError(f"No VecNormalize stats at {path!r}")
        try:
            frozen = VecNormalize.load(path, vec_env)
        except AssertionError as error:  # VecNormalize's check of the saved space against the envs'
            raise ValueError(f"The VecNormalize stats {path!r} were saved for another observation space: {error}") from None
        except Exception as error:  # a model zip, a truncated file: pickle's many errors
            raise ValueError(f"{path!r} is not a VecNormalize stats file ({type(error).__name__}: {error})") from None
    elif not isinstance(normalization, VecNormalize):
        raise TypeError(f"normalization must be a VecNormalize or the path of its saved stats, got {normalization!r}")
    else:
        frozen = VecNormalize(
            vec_env,
            norm_obs=normalization.norm_obs,
            norm_obs_keys=normalization.norm_obs_keys,
            clip_obs=normalization.clip_obs,
        )
        frozen.obs_rms = copy.deepcopy(normalization.obs_rms)
    frozen.training, frozen.norm_reward = False, False
    return frozen


def _current_features(model: BaseAlgorithm, obs: Any) -> np.ndarray:
    """The policy's features of the current observations (TrMRL: the current token's transformer output)."""
    policy = model.policy
    extractor = getattr(policy, "pi_features_extractor", policy.features_extractor)
    with th.no_grad():
        obs_tensor, _ = policy.obs_to_tensor(obs)
        return extractor(preprocess_obs(obs_tensor, policy.observation_space)).cpu().numpy()


def _summarise(
    env_id: str,
    split: str,
    n_episodes: int,
    tasks: list[dict[str, Any]],
    final_infos: list[dict[str, Any]],
    step_rewards: np.ndarray,
    features: list[np.ndarray],
    feature_tasks: list[np.ndarray],
) -> MetaEvalResult:
    returns = np.array([info["episode_returns"] for info in final_infos], dtype=np.float64)  # (n_tasks, n_episodes)
    has_success = all("episode_successes" in info for info in final_infos)
    successes = np.array([info["episode_successes"] for info in final_infos], dtype=np.float64) if has_success else None
    per_task = [
        {"task": task, "returns": returns[k].tolist(), "successes": None if successes is None else successes[k].tolist()}
        for k, task in enumerate(tasks)
    ]
    with np.errstate(all="ignore"):
        reward_curve = np.nanmean(step_rewards, axis=1) if step_rewards.size else np.array([])
    return MetaEvalResult(
        env_id=env_id,
        split=split,
        n_tasks=len(tasks),
        n_episodes=n_episodes,
        returns_per_episode=returns.mean(axis=0).tolist(),
        returns_std_per_episode=returns.std(axis=0).tolist(),
        success_per_episode=None if successes is None else successes.mean(axis=0).tolist(),
        success_std_per_episode=None if successes is None else successes.std(axis=0).tolist(),
        reward_per_step=reward_curve.tolist(),
        per_task=per_task,
        features=np.concatenate(features) if features else None,
        feature_tasks=np.concatenate(feature_tasks) if feature_tasks else None,
    )


#: the file name of a run folder's :class:`MetaEvalCallback` log (``train`` writes it beside ``model.zip``)
META_EVAL_LOG = "meta_eval.jsonl"


def read_meta_eval_log(path: str | os.PathLike) -> list[dict[str, Any]]:
    """
    The records of a :class:`MetaEvalCallback` log (``meta_eval.jsonl`` in a run folder): one dict per
    evaluation, in the order evaluated (``timesteps``, ``score``, ``split``, ``n_tasks``, ``n_episodes``, ``seed``
    and the result's ``to_dict()``).

    :param path: the JSON-lines file
    :return: its records; none when the file does not exist (a run that has not meta-evaluated yet)
    """
    if not os.path.exists(path):
        return []
    with open(path) as file:
        return [json.loads(line) for line in file if line.strip()]


def meta_eval_rank(record: dict[str, Any]) -> tuple[float, float]:
    """
    How :class:`MetaEvalCallback` ranks its evaluations, highest best: the ``score`` (mean success, else mean
    return over the trial's episodes), then the mean return, so that of two models with the same success rate
    (frequent on MetaWorld, whose success saturates) the one with the higher return is kept.

    :param record: a record of its log (:func:`read_meta_eval_log`): ``score`` and ``returns_per_episode``
    :return: the sort key
    """
    return float(record["score"]), float(np.mean(record["returns_per_episode"]))
