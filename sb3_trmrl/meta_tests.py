"""What a meta-test runs: the paper's protocols (:class:`MetaTestProtocol`) and the whole spec of one meta-test,
checked once (:class:`MetaTestSpec`), which :func:`~sb3_trmrl.evaluation.evaluate_meta`, the meta-eval callback, the
video and MetaWorld's evaluator take."""

from __future__ import annotations

import dataclasses
import difflib
import importlib
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecNormalize

from sb3_trmrl.utils import SPLITS, check_choice, check_positive_int, check_seed

__all__ = ["EVALUATION_OWNED_KEYS", "META_TEST_PROTOCOLS", "MetaTestProtocol", "MetaTestSpec", "check_env_id"]

#: the trial settings that a meta-test sets itself: a run's own values of them are dropped when it is evaluated
EVALUATION_OWNED_KEYS = ("split", "task_index", "episodes_per_trial")


def check_env_id(env_id: str) -> None:
    """
    Raise a ``ValueError`` listing the TrMRL ids when ``env_id`` (``"id"`` or ``"module:id"``) is not registered.

    :param env_id: the env id
    """
    if not isinstance(env_id, str):
        raise TypeError(f"env_id must be a registered id (a string such as 'TrMRL-PointGoal-v0'), got {env_id!r}")
    module, _, name = env_id.rpartition(":")
    if module:  # gymnasium's "module:id" form imports the module first
        importlib.import_module(module)
    if name not in gym.registry:
        trmrl_ids = sorted(name for name in gym.registry if name.startswith("TrMRL-"))
        closest = difflib.get_close_matches(name, trmrl_ids, n=3, cutoff=0.5)
        hint = f"did you mean {' or '.join(repr(match) for match in closest)}? " if closest else ""
        raise ValueError(f"Unknown env id {env_id!r}; {hint}the registered TrMRL ids are {trmrl_ids!r}")


@dataclass(frozen=True)
class MetaTestProtocol:
    """
    A named meta-test protocol: how many held-out tasks, how many sequential episodes per trial, which
    actions, and which of those episodes count for the success rate (the paper's two are
    :data:`META_TEST_PROTOCOLS`).

    :param n_tasks: held-out tasks, one trial each
    :param n_episodes: sequential episodes per trial
    :param deterministic: mean actions (``False``: sampled from the policy)
    :param n_exploration_episodes: leading episodes of each trial left out of
        :meth:`~sb3_trmrl.evaluation.MetaEvalResult.evaluation_success` (they still run; a policy with memory across
        the trial adapts in them, TrMRL with ``memory="episode"`` does not)
    :param description: where the protocol comes from, in words
    """

    n_tasks: int
    n_episodes: int
    deterministic: bool
    n_exploration_episodes: int = 0
    description: str = ""

    def __post_init__(self) -> None:
        check_positive_int("n_tasks", self.n_tasks)
        check_positive_int("n_episodes", self.n_episodes)
        if not isinstance(self.deterministic, bool | np.bool_):  # "no" would be truthy: mean actions, silently
            raise TypeError(f"deterministic must be True (mean actions) or False (sampled), got {self.deterministic!r}")
        exploration = self.n_exploration_episodes
        valid = isinstance(exploration, int | np.integer) and not isinstance(exploration, bool | np.bool_)
        if not valid or not 0 <= exploration < self.n_episodes:
            raise ValueError(
                f"n_exploration_episodes must be an int in [0, n_episodes={self.n_episodes}), got {exploration!r}"
            )

    def kwargs(self) -> dict[str, Any]:
        """The keyword arguments of :func:`~sb3_trmrl.evaluation.evaluate_meta` that this protocol sets."""
        return {name: getattr(self, name) for name in _PROTOCOL_FIELDS}


_PROTOCOL_FIELDS = ("n_tasks", "n_episodes", "deterministic", "n_exploration_episodes")

#: The paper's meta-tests (its experiments; the official code's ``OnlineMetaEvaluator`` and ``MetaEvaluator``).
#: ``"paper"`` is its fast-adaptation test, :func:`~sb3_trmrl.evaluation.evaluate_meta`'s default and this project's
#: protocol everywhere; ``"paper_metaworld"`` is what the official code's MetaWorld ``MetaEvaluator`` runs (10 test
#: tasks, 10 exploration then 10 evaluation episodes, sampled actions), under which the paper reports MetaWorld success.
META_TEST_PROTOCOLS: dict[str, MetaTestProtocol] = {
    "paper": MetaTestProtocol(
        n_tasks=20,
        n_episodes=6,
        deterministic=True,
        description="the paper's fast-adaptation test: 20 held-out tasks x 6 sequential episodes, mean actions",
    ),
    "paper_metaworld": MetaTestProtocol(
        n_tasks=10,
        n_episodes=20,
        deterministic=False,
        n_exploration_episodes=10,
        description="the official code's MetaWorld MetaEvaluator: 10 held-out tasks, 10 exploration then 10 "
        "evaluation episodes, sampled actions; success over the evaluation episodes",
    ),
}


@dataclass(frozen=True)
class MetaTestSpec:
    """
    Everything one meta-test of a trained model runs on, checked once, when the spec is made: the env, the protocol,
    the task split, the seed, the env kwargs, the training normalisation and observation wrapper. A wrong value
    fails here, in one line, before any env is built or any model runs.

    >>> spec = MetaTestSpec("TrMRL-PointGoal-v0", protocol="paper", seed=3)
    >>> spec.n_tasks, spec.replace(n_tasks=5).n_tasks, spec.replace(n_tasks=5).seed
    (20, 5, 3)

    :param env_id: a ``TrMRL-*`` id (or another id registered by :func:`sb3_trmrl.register_meta_task`)
    :param protocol: a :class:`MetaTestProtocol`, or the name of one of :data:`META_TEST_PROTOCOLS`
    :param split: ``"test"`` (held-out tasks) or ``"train"``
    :param seed: seed of the envs (task k gets ``seed + k``) and of the sampled actions
    :param env_kwargs: extra env kwargs, e.g. ``{"velocity_range": (3, 4)}`` for HalfCheetahVel's OOD test (a
        read-only copy is kept; the trial settings :data:`EVALUATION_OWNED_KEYS` are the meta-test's own)
    :param normalization: the training ``VecNormalize``, or the path of its saved stats, if the model used one
    :param wrapper_class: the observation wrapper the model was trained with (baselines), or None
    """

    env_id: str
    protocol: MetaTestProtocol = META_TEST_PROTOCOLS["paper"]
    split: str = "test"
    seed: int = 0
    env_kwargs: Mapping[str, Any] = field(default_factory=dict, hash=False)
    normalization: VecNormalize | str | None = field(default=None, hash=False)
    wrapper_class: Callable[[gym.Env], gym.Env] | None = field(default=None, hash=False)

    def __post_init__(self) -> None:
        check_env_id(self.env_id)
        protocol = self.protocol
        if isinstance(protocol, str):
            check_choice("protocol", protocol, sorted(META_TEST_PROTOCOLS))
            object.__setattr__(self, "protocol", META_TEST_PROTOCOLS[protocol])
        elif not isinstance(protocol, MetaTestProtocol):
            raise TypeError(f"protocol must be a MetaTestProtocol or one of {sorted(META_TEST_PROTOCOLS)!r}, got {protocol!r}")
        check_choice("split", self.split, SPLITS)
        check_seed("seed", self.seed)
        if not isinstance(self.env_kwargs, Mapping):
            raise TypeError(f"env_kwargs must be a dict of env kwargs, got {self.env_kwargs!r}")
        for owned in EVALUATION_OWNED_KEYS:
            if owned in self.env_kwargs:
                raise ValueError(f"A meta-test sets {owned!r} itself; got env_kwargs[{owned!r}]={self.env_kwargs[owned]!r}")
        object.__setattr__(self, "env_kwargs", MappingProxyType(dict(self.env_kwargs)))
        normalization = self.normalization
        if isinstance(normalization, str | os.PathLike):
            if not os.path.isfile(normalization):
                raise FileNotFoundError(f"No VecNormalize stats at {str(normalization)!r}")
            object.__setattr__(self, "normalization", str(normalization))
        elif normalization is not None and not isinstance(normalization, VecNormalize):
            raise TypeError(f"normalization must be a VecNormalize or the path of its saved stats, got {normalization!r}")
        if self.wrapper_class is not None and not callable(self.wrapper_class):
            raise TypeError(f"wrapper_class must be a gym.Wrapper class (or another callable), got {self.wrapper_class!r}")

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickled (and deep-copied) through its constructor: the read-only env kwargs travel as a dict."""
        fields = (self.env_id, self.protocol, self.split, self.seed, dict(self.env_kwargs))
        return type(self), (*fields, self.normalization, self.wrapper_class)

    @property
    def n_tasks(self) -> int:
        """The protocol's number of held-out tasks."""
        return self.protocol.n_tasks

    @property
    def n_episodes(self) -> int:
        """The protocol's sequential episodes per trial."""
        return self.protocol.n_episodes

    @property
    def deterministic(self) -> bool:
        """Whether the protocol takes mean actions."""
        return self.protocol.deterministic

    def replace(self, **changes: Any) -> MetaTestSpec:
        """
        This spec with some settings changed, checked again: its own fields, and the protocol's (``n_tasks``,
        ``n_episodes``, ``deterministic``, ``n_exploration_episodes``, applied after a new ``protocol``). A value
        of None leaves the setting as it is (``dataclasses.replace(spec, normalization=None)`` clears one).

        :param changes: the settings to change
        :return: the new spec
        """
        changes = {name: value for name, value in changes.items() if value is not None}
        allowed = [item.name for item in dataclasses.fields(self)] + list(_PROTOCOL_FIELDS)
        unknown = sorted(set(changes) - set(allowed))
        if unknown:
            raise TypeError(f"Unknown meta-test settings {unknown!r}; the settings are {allowed!r}")
        protocol_changes = {name: changes.pop(name) for name in _PROTOCOL_FIELDS if name in changes}
        spec = dataclasses.replace(self, **changes) if changes else self
        if protocol_changes:
            protocol = dataclasses.replace(spec.protocol, description="", **protocol_changes)
            spec = dataclasses.replace(spec, protocol=protocol)
        return spec

    @classmethod
    def of(cls, spec: MetaTestSpec | str, default_protocol: MetaTestProtocol | None = None, **changes: Any) -> MetaTestSpec:
        """
        ``spec`` with ``changes`` (:meth:`replace`); an env id gives a spec of that id under ``default_protocol``
        (default: the paper's) first. What a function that takes an id or a spec, plus keywords, calls.

        :param spec: a spec, or an env id
        :param default_protocol: the protocol of a spec made from an id
        :param changes: the settings to change; None leaves one as it is
        :return: the spec
        """
        if not isinstance(spec, MetaTestSpec):
            spec = cls(spec, protocol=default_protocol or META_TEST_PROTOCOLS["paper"])
        return spec.replace(**changes)

    def described(self) -> str:
        """The env id and its kwargs, for messages."""
        return f"{self.env_id!r} with env_kwargs={dict(self.env_kwargs)!r}"
