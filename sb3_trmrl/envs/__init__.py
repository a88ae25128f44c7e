"""Registration table of the ``TrMRL-*`` meta-task env ids and their one factory, :func:`make_trial_env`."""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

import gymnasium as gym
from gymnasium.envs.registration import load_env_creator

from sb3_trmrl.utils import SPLITS, check_choice, check_positive_int
from sb3_trmrl.wrappers import MEMORY_MODES, TRIAL_ENDS, TransitionWindowWrapper, make_meta_env

__all__ = ["ENV_IDS", "effective_env_kwargs", "make_trial_env", "register_envs", "register_meta_task"]

_MUJOCO = {"episodes_per_trial": 2, "episode_length": 200}
_METAWORLD = {"episodes_per_trial": 10, "episode_length": 500}
#: ML1-Reach meta-trained on a fresh goal per trial with a 20-transition window, one episode per trial: the
#: MetaWorld setup that learns on a 2-core CPU (two deviations from the paper; docs/environments.md, "Fresh ML1 goals")
_REACH_FRESH = {
    **_METAWORLD,
    "task_name": "reach-v3",
    "train_goals": "fresh",
    "episodes_per_trial": 1,
    "n_transitions": 20,
}

#: env id -> (meta-task env class path, registration kwargs)
ENV_IDS: dict[str, tuple[str, dict[str, Any]]] = {
    "TrMRL-PointGoal-v0": ("sb3_trmrl.envs.toy:PointGoalEnv", {"episodes_per_trial": 2, "episode_length": 20}),
    "TrMRL-HalfCheetahVel-v0": ("sb3_trmrl.envs.mujoco:HalfCheetahVelEnv", _MUJOCO),
    "TrMRL-HalfCheetahDir-v0": ("sb3_trmrl.envs.mujoco:HalfCheetahDirEnv", _MUJOCO),
    "TrMRL-AntDir-v0": ("sb3_trmrl.envs.mujoco:AntDirEnv", _MUJOCO),
    "TrMRL-ML1-Reach-v0": ("sb3_trmrl.envs.metaworld:MetaWorldML1Env", {**_METAWORLD, "task_name": "reach-v3"}),
    "TrMRL-ML1-Reach-Fresh-v0": ("sb3_trmrl.envs.metaworld:MetaWorldML1Env", _REACH_FRESH),
    "TrMRL-ML1-Push-v0": ("sb3_trmrl.envs.metaworld:MetaWorldML1Env", {**_METAWORLD, "task_name": "push-v3"}),
    "TrMRL-ML1-PickPlace-v0": ("sb3_trmrl.envs.metaworld:MetaWorldML1Env", {**_METAWORLD, "task_name": "pick-place-v3"}),
    "TrMRL-ML1-v0": ("sb3_trmrl.envs.metaworld:MetaWorldML1Env", _METAWORLD),
    "TrMRL-ML45-v0": ("sb3_trmrl.envs.metaworld:MetaWorldML45Env", _METAWORLD),
}


def make_trial_env(
    env_class: str | Callable[..., gym.Env],
    n_transitions: int = 5,
    memory: str = "episode",
    episodes_per_trial: int = 2,
    episode_length: int | None = 200,
    split: str = "train",
    task_index: int | None = None,
    trial_end: str = "terminated",
    **env_kwargs: Any,
) -> TransitionWindowWrapper:
    """
    Build a meta-task env and wrap it into trials with the transition-window observation.

    This is the entry point of every ``TrMRL-*`` id; ``gym.make(id, **kwargs)`` forwards its kwargs here.

    >>> env = make_trial_env("sb3_trmrl.envs.toy:PointGoalEnv", n_transitions=3, episode_length=20)
    >>> env.observation_space["transitions"].shape
    (3, 6)

    :param env_class: the meta-task env (see :class:`sb3_trmrl.tasks.MetaTaskEnv`): its class or factory, or
        ``"module:Class"``
    :param n_transitions: window length N (paper: 5)
    :param memory: ``"episode"`` (window cleared at each inner episode, the paper's code) or ``"trial"``
    :param episodes_per_trial: inner episodes per trial K (paper: 2 MuJoCo, 10 MetaWorld)
    :param episode_length: inner episode length (paper: 200 MuJoCo, 500 MetaWorld)
    :param split: ``"train"`` or ``"test"`` (fixed held-out tasks)
    :param task_index: use the k-th task of the split in every trial (evaluation), or None to draw one per trial
    :param trial_end: ``"terminated"`` (paper: the trial's end is not bootstrapped) or ``"truncated"``
    :param env_kwargs: task-specific kwargs of the env class (``velocity_range``, ``task_name``, ...)
    :return: the env
    """
    # Validate the cheap arguments before building a possibly slow simulator.
    _check_window_settings(
        {
            "n_transitions": n_transitions,
            "episodes_per_trial": episodes_per_trial,
            "memory": memory,
            "split": split,
            "trial_end": trial_end,
        }
    )
    try:
        creator = load_env_creator(env_class) if isinstance(env_class, str) else env_class
    except (AttributeError, ImportError, ValueError) as error:  # a typo in "module:Class", or no colon
        raise ValueError(f"env_class {env_class!r} cannot be imported (give 'module:Class'): {error}") from None
    _check_env_kwargs(creator, env_kwargs)
    env: gym.Env = creator(**env_kwargs)  # type: ignore[assignment]
    return make_meta_env(env, episodes_per_trial, episode_length, n_transitions, memory, split, task_index, trial_end)


def _check_window_settings(settings: dict[str, Any]) -> None:
    """
    The trial and window settings among ``settings`` (:func:`make_trial_env`'s, those given; an ``episode_length``
    of None is no limit); other keys are the env class's.

    :param settings: keyword arguments of :func:`make_trial_env`
    """
    for name in ("n_transitions", "episodes_per_trial"):
        if name in settings:
            check_positive_int(name, settings[name])
    if settings.get("episode_length") is not None:
        check_positive_int("episode_length", settings["episode_length"])
    for name, allowed in (("memory", MEMORY_MODES), ("split", SPLITS), ("trial_end", TRIAL_ENDS)):
        if name in settings:
            check_choice(name, settings[name], allowed)


def _check_env_kwargs(creator: Callable[..., Any], env_kwargs: dict[str, Any]) -> None:
    """A kwarg that neither the window nor the env class takes (a typo): name it and every allowed one."""
    try:
        parameters = inspect.signature(creator).parameters
    except (TypeError, ValueError):  # a builtin or C factory: let it speak for itself
        return
    if any(parameter.kind is inspect.Parameter.VAR_KEYWORD for parameter in parameters.values()):
        return
    unknown = sorted(set(env_kwargs) - set(parameters))
    if unknown:
        window = [name for name in inspect.signature(make_trial_env).parameters if name not in ("env_class", "env_kwargs")]
        name = getattr(creator, "__name__", repr(creator))
        raise TypeError(  # TypeError, as Python's own: SB3's make_vec_env retries without render_mode on it
            f"Unknown env kwarg(s) {unknown!r} for {name}; it takes {sorted(parameters)!r}, the window {window!r}"
        )


def effective_env_kwargs(env_id: str, env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """
    The :func:`make_trial_env` arguments that ``gym.make(env_id, **env_kwargs)`` amounts to: the id's registered
    kwargs and the function's defaults filled in, so that ``{}`` and ``{"n_transitions": 5}`` compare equal. The env
    class's own task arguments are compared as given (a default spelled out compares different).

    >>> import sb3_trmrl
    >>> effective_env_kwargs("TrMRL-PointGoal-v0", {"n_transitions": 5}) == effective_env_kwargs("TrMRL-PointGoal-v0", {})
    True

    :param env_id: a registered id whose entry point is :func:`make_trial_env`
    :param env_kwargs: the kwargs given to ``gym.make``
    :return: every argument of :func:`make_trial_env` (task kwargs of the env class only where given)
    """
    defaults = {
        name: parameter.default
        for name, parameter in inspect.signature(make_trial_env).parameters.items()
        if parameter.default is not inspect.Parameter.empty
    }
    return {**defaults, **gym.spec(env_id).kwargs, **env_kwargs}


def register_meta_task(
    env_id: str,
    env_class: str | Callable[..., gym.Env],
    episodes_per_trial: int = 2,
    episode_length: int | None = 200,
    **kwargs: Any,
) -> None:
    """
    Register a task family of your own as a gymnasium id whose episodes are trials with TrMRL's window
    observation, as the ``TrMRL-*`` ids are: ``gym.make(env_id)``, ``make_vec_env(env_id)``, ``PPO("TrMRLPolicy",
    ...)``, ``evaluate_meta(model, env_id)`` and the zoo then work on it (``docs/custom_tasks.md``).

    :param env_id: the new id
    :param env_class: a :class:`~sb3_trmrl.tasks.MetaTaskEnv` (``task_sampler`` + ``set_task``): its class or
        factory, or ``"module:Class"`` (the form ``SubprocVecEnv`` workers can import)
    :param episodes_per_trial: inner episodes per trial
    :param episode_length: inner episode length
    :param kwargs: more defaults of :func:`make_trial_env` (``n_transitions``, ``memory``) or of the env class
    """
    # the window's settings fail here, not at the first gym.make
    _check_window_settings({"episodes_per_trial": episodes_per_trial, "episode_length": episode_length, **kwargs})
    kwargs = {"env_class": env_class, "episodes_per_trial": episodes_per_trial, "episode_length": episode_length, **kwargs}
    gym.register(env_id, entry_point="sb3_trmrl.envs:make_trial_env", kwargs=kwargs)


def register_envs() -> None:
    """Register every id of :data:`ENV_IDS` with gymnasium (idempotent; runs at ``import sb3_trmrl``)."""
    for env_id, (env_class, kwargs) in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(env_id, entry_point="sb3_trmrl.envs:make_trial_env", kwargs={"env_class": env_class, **kwargs})
