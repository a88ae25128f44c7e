"""What the RL Zoo lacks for sb3_trmrl: launchers for its scripts, and a hyper-parameter sampler for TrMRLPolicy."""

from __future__ import annotations

import importlib
import runpy
import sys
from typing import TYPE_CHECKING, Any

from sb3_trmrl.policies import VALUE_FUNCTIONS

if TYPE_CHECKING:
    import optuna

__all__ = [
    "TRMRL_SEARCH_SPACE",
    "convert_trmrl_params",
    "install_decay_schedules",
    "install_trmrl_converter",
    "is_trmrl_policy",
    "optimize",
    "record_video",
    "sample_trmrl_params",
]

#: The choices :func:`sample_trmrl_params` draws from (plus log-uniform learning rate and entropy coefficient).
TRMRL_SEARCH_SPACE: dict[str, list[Any]] = {
    "n_epochs": [5, 10, 20],
    "minibatches": [1, 2, 4, 8, 16],  # per epoch: the param batch_size takes the values n_steps * n_envs // minibatches
    "clip_range": [0.1, 0.2, 0.3],
    "gamma": [0.9, 0.95, 0.99],
    "gae_lambda": [0.8, 0.9, 0.95, 0.99],
    "max_grad_norm": [0.5, 1.0, 5.0],
    "d_model": [32, 64, 128],  # n_heads = d_model // 8 (the paper's head size)
    "n_layers": [1, 2, 4],
    "ffn_multiplier": [2, 4],
    "init_std": [0.2, 0.5, 1.0],
    "value_function": list(VALUE_FUNCTIONS),
    "output_weights_scale": [0.01, 1.0],
}


def sample_trmrl_params(trial: optuna.Trial, base: dict[str, Any], n_envs: int) -> dict[str, Any]:
    """
    Sample PPO + TrMRLPolicy hyper-parameters for one optuna trial.

    Unlike the zoo's PPO sampler, it keeps the entry's ``n_steps`` (one trial per env per rollout) and its
    other ``policy_kwargs`` (e.g. ``tfixup``, ``layer_norm``), and samples the transformer itself.

    :param trial: the optuna trial
    :param base: the zoo entry's hyper-parameters (``policy_kwargs`` already evaluated to a dict)
    :param n_envs: number of training envs
    :return: hyper-parameters that replace the entry's
    """
    space = TRMRL_SEARCH_SPACE
    rollout = int(base.get("n_steps", 2048)) * n_envs
    d_model = trial.suggest_categorical("d_model", space["d_model"])
    policy_kwargs = {
        **(base.get("policy_kwargs") or {}),
        "d_model": d_model,
        "n_heads": max(d_model // 8, 1),
        "n_layers": trial.suggest_categorical("n_layers", space["n_layers"]),
        "dim_feedforward": d_model * trial.suggest_categorical("ffn_multiplier", space["ffn_multiplier"]),
        "init_std": trial.suggest_categorical("init_std", space["init_std"]),
        "value_function": trial.suggest_categorical("value_function", space["value_function"]),
        "output_weights_scale": trial.suggest_categorical("output_weights_scale", space["output_weights_scale"]),
    }
    batch_sizes = sorted({max(rollout // minibatches, 1) for minibatches in space["minibatches"]}, reverse=True)
    batch_size = trial.suggest_categorical("batch_size", batch_sizes)
    return {
        "learning_rate": trial.suggest_float("learning_rate", 1e-5, 1e-3, log=True),
        "ent_coef": trial.suggest_float("ent_coef", 1e-8, 1e-2, log=True),
        "n_epochs": trial.suggest_categorical("n_epochs", space["n_epochs"]),
        "batch_size": batch_size,
        "clip_range": trial.suggest_categorical("clip_range", space["clip_range"]),
        "gamma": trial.suggest_categorical("gamma", space["gamma"]),
        "gae_lambda": trial.suggest_categorical("gae_lambda", space["gae_lambda"]),
        "max_grad_norm": trial.suggest_categorical("max_grad_norm", space["max_grad_norm"]),
        "policy_kwargs": policy_kwargs,
    }


def convert_trmrl_params(params: dict[str, Any]) -> dict[str, Any]:
    """
    The hyper-parameters of a trial of :func:`sample_trmrl_params` from its Optuna params (the zoo's
    ``HYPERPARAMS_CONVERTER`` role, for ``--trial-id``). The returned ``policy_kwargs`` hold the sampled transformer
    and heads only: the entry's other ``policy_kwargs`` (``tfixup``, ``layer_norm``) are for the caller to merge.

    >>> convert_trmrl_params({"d_model": 32, "n_layers": 1, "ffn_multiplier": 2})["policy_kwargs"]
    {'d_model': 32, 'n_heads': 4, 'n_layers': 1, 'dim_feedforward': 64}

    :param params: the trial's params
    :return: entries that replace the config's
    """
    hyperparams = dict(params)
    d_model = hyperparams.pop("d_model")
    policy_kwargs = {
        "d_model": d_model,
        "n_heads": max(d_model // 8, 1),
        "n_layers": hyperparams.pop("n_layers"),
        "dim_feedforward": d_model * hyperparams.pop("ffn_multiplier"),
    }
    for name in ("init_std", "value_function", "output_weights_scale"):
        if name in hyperparams:
            policy_kwargs[name] = hyperparams.pop(name)
    return {**hyperparams, "policy_kwargs": policy_kwargs}


def install_trmrl_converter() -> None:
    """
    Let the zoo's own ``--trial-id`` read studies of :func:`sample_trmrl_params`: the zoo's PPO converter is wrapped so
    that params with ``d_model`` (ours) go to :func:`convert_trmrl_params` and all others to the zoo's. Idempotent;
    ``import sb3_trmrl`` calls it when the zoo is already imported (``rl_zoo3.train --gym-packages sb3_trmrl``).
    """
    from rl_zoo3.hyperparams_opt import HYPERPARAMS_CONVERTER

    zoo_converter = HYPERPARAMS_CONVERTER["ppo"]
    if getattr(zoo_converter, "_sb3_trmrl", False):
        return

    def converter(params: dict[str, Any]) -> dict[str, Any]:
        return convert_trmrl_params(params) if "d_model" in params else zoo_converter(params)

    converter._sb3_trmrl = True  # type: ignore[attr-defined]
    HYPERPARAMS_CONVERTER["ppo"] = converter  # type: ignore[assignment]


def install_decay_schedules() -> None:
    """
    Let the zoo read the paper's learning-rate decay, ``decay_<lr>_<factor>_<start>_<end>_<iterations>``
    (:class:`~sb3_trmrl.schedules.GeometricDecaySchedule`, the form ``zoo_configs/ppo_paper.yml`` uses): the zoo's
    schedule pre-processing, which reads only ``lin_<value>`` and numbers, is wrapped to turn those strings into the
    schedule first. Idempotent; ``import sb3_trmrl`` calls it when the zoo is already imported.
    """
    from rl_zoo3.exp_manager import ExperimentManager

    from sb3_trmrl.schedules import GeometricDecaySchedule

    zoo_preprocess = ExperimentManager._preprocess_schedules
    if getattr(zoo_preprocess, "_sb3_trmrl", False):
        return

    def preprocess(hyperparams: dict[str, Any]) -> dict[str, Any]:
        decays = {
            key: GeometricDecaySchedule.from_string(value)
            for key, value in hyperparams.items()
            if isinstance(value, str) and value.startswith("decay_")
        }
        others = zoo_preprocess({key: value for key, value in hyperparams.items() if key not in decays})
        return {**others, **decays}

    preprocess._sb3_trmrl = True  # type: ignore[attr-defined]
    ExperimentManager._preprocess_schedules = staticmethod(preprocess)  # type: ignore[method-assign,assignment]


def is_trmrl_policy(policy: Any) -> bool:
    """
    Whether a zoo entry's ``policy`` is TrMRLPolicy: the alias ``"TrMRLPolicy"``, a dotted path to it or to a
    subclass (``"sb3_trmrl.TrMRLPolicy"``, the form ``rl_zoo3`` and ``sb3-trmrl train`` also accept), or the class.

    :param policy: the entry's ``policy`` value
    """
    from sb3_trmrl.policies import TrMRLPolicy

    if isinstance(policy, str):
        if policy == "TrMRLPolicy":
            return True
        module_name, _, name = policy.rpartition(".")
        if not module_name:
            return False
        try:
            policy = getattr(importlib.import_module(module_name), name)
        except (ImportError, AttributeError):
            return False  # not ours to judge: the zoo reports a bad policy path itself
    return isinstance(policy, type) and issubclass(policy, TrMRLPolicy)


def _run_zoo_module(module: str, argv: list[str]) -> None:
    install_trmrl_converter()
    install_decay_schedules()
    saved = sys.argv
    sys.argv = [module, *argv]
    try:
        runpy.run_module(module, run_name="__main__")
    finally:
        sys.argv = saved


def _pop_option(argv: list[str], name: str) -> str | None:
    """Remove ``name VALUE`` (or ``name=VALUE``) from ``argv`` and return VALUE (None when absent)."""
    for index, item in enumerate(argv):
        if item == name:
            if index + 1 >= len(argv):
                raise ValueError(f"{name} needs a value")
            value = argv[index + 1]
            del argv[index : index + 2]
            return value
        if item.startswith(name + "="):
            del argv[index]
            return item.split("=", 1)[1]
    return None


def _option(argv: list[str], name: str) -> str | None:
    """The value of ``name VALUE`` in ``argv``, left in place."""
    copy = list(argv)
    return _pop_option(copy, name)


def optimize(argv: list[str]) -> None:
    """
    ``rl_zoo3.train -optimize`` with :func:`sample_trmrl_params` for every ``policy: TrMRLPolicy`` entry, on a
    fault-tolerant study (:func:`sb3_trmrl.studies.make_storage`).

    ``sb3-trmrl optimize --algo ppo --env TrMRL-PointGoal-v0 --conf-file zoo_configs/ppo.yml --n-trials 20
    --storage logs/study.log --study-name trmrl`` takes the zoo's own arguments (``-optimize`` and
    ``--gym-packages sb3_trmrl`` are added when missing) plus ``--heartbeat-interval SECONDS`` (default 60). With
    ``--storage`` (a ``.log`` journal file, ``postgresql://…`` or ``sqlite:///…``) the workers beat every interval;
    a killed worker's trial becomes ``FAIL`` (its :class:`~sb3_trmrl.studies.WorkerLock` is free, or on a database
    its heartbeat is older than twice the interval) and is re-run by the next worker, and
    ``--max-total-trials`` counts only finished and live trials. Each trial records its worker's ``host`` and ``pid``.
    TrMRLPolicy entries are those :func:`is_trmrl_policy` accepts (the alias or a dotted path). Entries with another
    policy (the baselines) keep the zoo's own sampler. The zoo's ``-optimize`` without this launcher samples
    ``net_arch`` and ``activation_fn`` only, replacing the entry's ``policy_kwargs`` (so the default transformer).

    :param argv: the arguments of ``rl_zoo3.train``, plus ``--heartbeat-interval``
    """
    import optuna
    from rl_zoo3.exp_manager import ExperimentManager
    from rl_zoo3.hyperparams_opt import HYPERPARAMS_SAMPLER

    import sb3_trmrl  # noqa: F401  (registers the env ids and the policy alias)
    from sb3_trmrl.studies import (
        DEFAULT_HEARTBEAT_INTERVAL,
        WorkerLock,
        fail_dead_trials,
        make_storage,
        record_worker,
        workers_folder,
    )

    argv = list(argv)
    interval_text = _pop_option(argv, "--heartbeat-interval")
    try:
        interval = DEFAULT_HEARTBEAT_INTERVAL if interval_text is None else int(interval_text)
    except ValueError:
        raise ValueError(f"--heartbeat-interval: not a whole number of seconds: {interval_text!r}") from None
    storage_text = _option(argv, "--storage")
    storage = None if storage_text is None else make_storage(storage_text, interval)
    log_folder = _option(argv, "-f") or _option(argv, "--log-folder") or "logs"
    locks = workers_folder(storage_text or "", log_folder)
    worker = WorkerLock(locks)
    journal = str(storage_text).endswith(".log")
    zoo_sampler = HYPERPARAMS_SAMPLER["ppo"]
    zoo_objective = ExperimentManager.objective
    zoo_create_study = optuna.create_study
    current: dict[str, Any] = {}

    def objective(self: ExperimentManager, trial: optuna.Trial) -> float:
        current["hyperparams"] = self._hyperparams  # the entry the sampler is called for
        record_worker(trial, getattr(self, "optimization_log_path", None), worker)
        return zoo_objective(self, trial)

    def sampler(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict[str, Any]) -> dict[str, Any]:
        base = current.get("hyperparams") or {}
        if not is_trmrl_policy(base.get("policy")):
            return zoo_sampler(trial, n_actions, n_envs, additional_args)
        return sample_trmrl_params(trial, base, n_envs)

    def create_study(*args: Any, **kwargs: Any) -> optuna.Study:
        if storage is not None:
            kwargs["storage"] = storage
        study = zoo_create_study(*args, **kwargs)
        fail_dead_trials(
            study, locks, journal, 2 * interval
        )  # before the zoo counts trials: a dead worker's trial is not live
        return study

    if "-optimize" not in argv and "--optimize-hyperparameters" not in argv:
        argv.append("-optimize")
    if "--gym-packages" not in argv:
        argv += ["--gym-packages", "sb3_trmrl"]
    HYPERPARAMS_SAMPLER["ppo"] = sampler
    ExperimentManager.objective = objective  # type: ignore[method-assign]
    optuna.create_study = create_study
    try:
        with worker:
            _run_zoo_module("rl_zoo3.train", argv)
    finally:
        HYPERPARAMS_SAMPLER["ppo"] = zoo_sampler
        ExperimentManager.objective = zoo_objective  # type: ignore[method-assign]
        optuna.create_study = zoo_create_study


def record_video(argv: list[str]) -> None:
    """
    Run ``rl_zoo3.record_video`` with the ``TrMRL-*`` ids registered (it has no ``--gym-packages`` flag).

    ``sb3-trmrl record-video --algo ppo --env TrMRL-PointGoal-v0 -f logs -n 200`` takes the zoo's own
    arguments. MuJoCo rendering needs a working ``MUJOCO_GL`` backend (e.g. ``egl``).

    :param argv: the arguments of ``rl_zoo3.record_video``
    """
    import sb3_trmrl  # noqa: F401  (registers the env ids before the zoo looks them up)

    _run_zoo_module("rl_zoo3.record_video", argv)
