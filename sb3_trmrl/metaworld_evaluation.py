"""MetaWorld's own evaluators (``metaworld.evaluation``) driven by an sb3_trmrl model.

MetaWorld's test envs with ``recurrent_info_in_obs=True`` (and raw rewards) observe exactly one TrMRL token,
``[s_t, a_{t-1}, r_{t-1}, done_{t-1}]``; :class:`MetaWorldAgent` keeps each env's window of the last N of
them (cleared when an episode ends, as in the paper's code) and asks the model for actions. The numbers
are then MetaWorld's: success rate and returns per test task, with its terminate-on-success protocol.

Both MetaWorld evaluators count the first episodes to *finish* across parallel envs and end an episode at
its first success, so they over-represent short, successful episodes (benchmarks/results/README.md, ML1-Reach);
compare their numbers only with numbers computed the same way. :func:`sb3_trmrl.evaluate_meta` scores
every task's episodes.
"""

from __future__ import annotations

import pickle
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecNormalize

from sb3_trmrl.layout import MASK_KEY, TRANSITIONS_KEY, check_window_space
from sb3_trmrl.meta_tests import MetaTestSpec
from sb3_trmrl.utils import check_choice, check_positive_int, check_seed

__all__ = ["METAWORLD_PROTOCOLS", "MetaWorldAgent", "evaluate_metaworld", "metaworld_benchmark"]

#: ``evaluation``: MetaWorld's multi-task evaluator on the test tasks; ``metalearning``: its meta-RL protocol
#: (``metalearning_evaluation``: adaptation episodes on fixed goals, then evaluation episodes on the same goals)
METAWORLD_PROTOCOLS = ("evaluation", "metalearning")


class MetaWorldAgent:
    """
    ``metaworld.evaluation.Agent`` (``eval_action`` / ``reset``) around a model trained on a ``TrMRL-ML*`` id.

    :param model: the trained model (window observation space)
    :param n_envs: number of MetaWorld envs evaluated side by side
    :param normalization: the training ``VecNormalize`` stats (a path or the object), if the model used them
    :param deterministic: use the mean action
    """

    def __init__(
        self, model: BaseAlgorithm, n_envs: int, normalization: VecNormalize | str | None = None, deterministic: bool = True
    ) -> None:
        self.model, self.deterministic = model, deterministic
        self.n_transitions, self.token_dim = check_window_space(model.observation_space)
        if isinstance(normalization, str):
            with open(normalization, "rb") as file:  # VecNormalize.load without a venv: only normalize_obs is needed
                normalization = pickle.load(file)
        self.normalization: VecNormalize | None = normalization  # type: ignore[assignment]
        self._tokens = np.zeros((n_envs, self.n_transitions, self.token_dim), dtype=np.float32)
        self._n_valid = np.zeros(n_envs, dtype=np.int64)

    def reset(self, env_mask: np.ndarray) -> None:
        """Clear the windows of the envs whose episode ended (``env_mask`` True)."""
        self._tokens[env_mask] = 0.0
        self._n_valid[env_mask] = 0

    # metaworld.evaluation.MetaLearningAgent: TrMRL adapts in context (its window), so parameters never change.
    def init(self) -> None:
        """Start a meta-evaluation round: empty every window."""
        self.reset(np.ones(len(self._tokens), dtype=bool))

    def adapt_action(self, observations: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """An action during MetaWorld's adaptation rollouts (the same policy; no auxiliary outputs)."""
        return self.eval_action(observations), {}

    def step(self, timestep: Any) -> None:
        """Clear the windows of the envs whose adaptation episode ended."""
        self.reset(np.logical_or(timestep.terminated, timestep.truncated))

    def adapt(self) -> None:
        """No parameter update: the frozen model is the meta-learner."""

    def eval_action(self, observations: np.ndarray) -> np.ndarray:
        """Push the current tokens and return the model's actions, ``(n_envs, 4)``."""
        tokens = np.asarray(observations, dtype=np.float32)
        if tokens.shape[1] != self.token_dim:
            raise ValueError(
                f"MetaWorld observations have {tokens.shape[1]} dims but the model's tokens {self.token_dim}: build the envs "
                "with recurrent_info_in_obs=True and normalize_reward_in_recurrent_info=False"
            )
        full = self._n_valid >= self.n_transitions
        self._tokens[full, :-1] = self._tokens[full, 1:]
        rows = np.minimum(self._n_valid, self.n_transitions - 1)
        self._tokens[np.arange(len(tokens)), rows] = tokens
        self._n_valid = np.minimum(self._n_valid + 1, self.n_transitions)
        window = {
            TRANSITIONS_KEY: self._tokens.copy(),
            MASK_KEY: (np.arange(self.n_transitions) < self._n_valid[:, None]).astype(np.float32),
        }
        if self.normalization is not None:
            window = self.normalization.normalize_obs(window)  # type: ignore[assignment]
        actions, _ = self.model.predict(window, deterministic=self.deterministic)  # type: ignore[arg-type]
        return actions


def metaworld_benchmark(spec: MetaTestSpec) -> tuple[str, int]:
    """
    The MetaWorld benchmark of a meta-test of a ``TrMRL-ML1-*`` or ``TrMRL-ML45-v0`` id: its ML1 task (``"reach-v3"``)
    or ``"ML45"``, and the env's ``benchmark_seed`` (which fixes its train and test goals: MetaWorld's seed).

    :param spec: a meta-test on the test split, with no observation wrapper (MetaWorld's evaluator applies none)
    :return: the name and the benchmark seed
    :raises ValueError: for another env, split or wrapper
    """
    registered = gym.spec(spec.env_id.rpartition(":")[2]).kwargs
    env_class = str(registered.get("env_class", ""))
    in_effect = {**registered, **spec.env_kwargs}
    task_name = in_effect.get("task_name")
    if env_class.endswith(":MetaWorldML45Env"):
        name = "ML45"
    elif env_class.endswith(":MetaWorldML1Env") and task_name:
        name = str(task_name)
    else:
        raise ValueError(
            f"MetaWorld's evaluator runs ML1 tasks and ML45: {spec.env_id!r} (env_class {env_class!r}, task_name "
            f"{task_name!r}) is neither"
        )
    if spec.split != "test":
        raise ValueError(f"MetaWorld's evaluator runs the test split only, got split={spec.split!r}")
    if spec.wrapper_class is not None:
        raise ValueError(
            f"MetaWorld's evaluator builds its own envs: an observation wrapper cannot apply, got {spec.wrapper_class!r}"
        )
    return name, int(in_effect.get("benchmark_seed", 0))


def evaluate_metaworld(
    model: BaseAlgorithm,
    name: str | MetaTestSpec,
    num_episodes: int = 50,
    meta_batch_size: int | None = None,
    seed: int | None = None,
    normalization: VecNormalize | str | None = None,
    protocol: str = "evaluation",
    num_evals: int = 10,
    adaptation_episodes: int = 10,
    evaluation_episodes: int = 3,
) -> dict[str, Any]:
    """
    MetaWorld's evaluator on the held-out test tasks of ML1 ``name`` (e.g. ``"reach-v3"``) or ``"ML45"``.

    :param model: a model trained on ``TrMRL-ML1-*`` / ``TrMRL-ML45-v0`` (default ``benchmark_seed`` 0 = ``seed``)
    :param name: an ML1 task name or ``"ML45"``, or a :class:`~sb3_trmrl.meta_tests.MetaTestSpec` of a
        ``TrMRL-ML1-*`` or ``TrMRL-ML45-v0`` id on its test split, which gives the task, the benchmark seed (the env's
        ``benchmark_seed``, whose goals the model was meta-tested on) and the normalisation (MetaWorld's evaluator
        builds its own test envs and runs its own protocol, ``protocol`` here: the spec's protocol, seed and window
        kwargs do not apply)
    :param num_episodes: episodes per test task class (``protocol="evaluation"``)
    :param meta_batch_size: number of envs (default: 10 for ML1, 5 for ML45; must divide into the classes)
    :param seed: MetaWorld's benchmark and env seed (the goals of ``metaworld.ML1(name, seed)``; default: a spec's
        env's ``benchmark_seed``, else 0)
    :param normalization: the training ``VecNormalize`` stats, if any
    :param protocol: one of :data:`METAWORLD_PROTOCOLS`
    :param num_evals: meta-evaluation rounds, each on newly sampled goals (``protocol="metalearning"``)
    :param adaptation_episodes: adaptation episodes per env and round (``"metalearning"``)
    :param evaluation_episodes: evaluation episodes per task class and round (``"metalearning"``)
    :return: ``{"protocol", "mean_success_rate", "mean_return", "success_rate_per_task"}``, plus
        ``"returns_per_task"`` for ``"evaluation"``
    """
    import metaworld
    from metaworld.evaluation import evaluation, metalearning_evaluation

    check_choice("protocol", protocol, METAWORLD_PROTOCOLS)
    if isinstance(name, MetaTestSpec):
        spec = name
        name, benchmark_seed = metaworld_benchmark(spec)
        seed = benchmark_seed if seed is None else seed
        normalization = spec.normalization if normalization is None else normalization
    seed = check_seed("seed", 0 if seed is None else seed)
    for key, value in [
        ("num_episodes", num_episodes),
        ("num_evals", num_evals),
        ("adaptation_episodes", adaptation_episodes),
        ("evaluation_episodes", evaluation_episodes),
    ]:
        check_positive_int(key, value)
    meta_batch_size = meta_batch_size or (5 if name == "ML45" else 10)
    envs: Any = metaworld.make_ml_envs_test(
        name, seed=seed, meta_batch_size=meta_batch_size, recurrent_info_in_obs=True, normalize_reward_in_recurrent_info=False
    )
    try:
        agent = MetaWorldAgent(model, envs.num_envs, normalization)
        if protocol == "metalearning":
            success, mean_return, success_per_task = metalearning_evaluation(
                agent,
                envs,
                num_evals=num_evals,
                adaptation_episodes=adaptation_episodes,
                evaluation_episodes=evaluation_episodes,
            )
            return {
                "protocol": protocol,
                "mean_success_rate": success,
                "mean_return": mean_return,
                "success_rate_per_task": {task: float(rate) for task, rate in success_per_task.items()},
            }
        envs.call("sample_tasks")  # the pseudorandom task selector sets its tasks only then
        success, mean_return, success_per_task, returns = evaluation(agent, envs, num_episodes=num_episodes)
    finally:
        envs.close()
    return {
        "protocol": protocol,
        "mean_success_rate": success,
        "mean_return": mean_return,
        "success_rate_per_task": success_per_task,
        "returns_per_task": returns,
    }
