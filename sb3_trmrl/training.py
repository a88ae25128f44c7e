"""Training runs from RL-Zoo yaml configs: build the model, train with checkpoints and meta-evaluation, resume.

A run folder ``<log_folder>/<method>/<env_id>_<seed>/`` holds ``config.yml`` (the resolved settings),
``checkpoints/`` (model + VecNormalize stats every ``save_freq`` steps), ``model.zip`` and
``vecnormalize.pkl`` (final), ``best/`` (the best model of the meta-evaluations during training, on held-out
tasks or, with ``meta_eval_split="train"``, on training-distribution tasks), ``meta_eval.jsonl``, ``progress*.csv`` and
TensorBoard event files.
"""

from __future__ import annotations

import importlib
import inspect
import os
import re
import shutil
import sys
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch as th
import yaml
from sb3_contrib import RecurrentPPO
from stable_baselines3 import PPO
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.utils import ConstantSchedule, LinearSchedule
from stable_baselines3.common.vec_env import VecEnv, VecNormalize
from torch import nn

from sb3_trmrl.callbacks import CheckpointAfterUpdateCallback, MetaEvalCallback, check_max_time
from sb3_trmrl.checkpoints import (
    Checkpoint,
    save_model_atomically,
    save_normalization_atomically,
    write_atomically,
)
from sb3_trmrl.evaluation import META_EVAL_LOG
from sb3_trmrl.meta_tests import EVALUATION_OWNED_KEYS, MetaTestSpec, check_env_id
from sb3_trmrl.run_folders import (
    CONFIG_FILE,
    MODEL_FILE,
    NORMALIZATION_FILE,
    RunFolder,
    RunFolderLock,
    claim_new_run_folder,
    read_run_config,
)
from sb3_trmrl.schedules import GeometricDecaySchedule
from sb3_trmrl.utils import check_choice, check_device, check_env_steps, check_positive_int, check_seed

__all__ = [
    "ALGOS",
    "CONFIG_DIR",
    "METHODS",
    "CheckpointAfterUpdateCallback",
    "Run",
    "evaluate_string",
    "load_hyperparams",
    "train",
]


def _config_dir() -> Path:
    """``zoo_configs/``: inside the installed package (a wheel), else at the top of the source tree (a checkout)."""
    installed = Path(__file__).resolve().parent / "zoo_configs"
    return installed if (installed / "ppo.yml").exists() else Path(__file__).resolve().parent.parent / "zoo_configs"


#: the zoo configs: ``sb3_trmrl/zoo_configs`` in an installed wheel, ``zoo_configs/`` in a checkout
CONFIG_DIR = _config_dir()
ALGOS: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "ppo_lstm": RecurrentPPO}
#: method -> (zoo algo key, config file in CONFIG_DIR)
METHODS: dict[str, tuple[str, str]] = {
    "trmrl": ("ppo", "ppo.yml"),
    "trmrl_paper": ("ppo", "ppo_paper.yml"),
    "mlp": ("ppo", "ppo_mlp.yml"),  # memoryless: current state only
    "oracle": ("ppo", "ppo_oracle.yml"),  # state + task parameters: the reference upper bound
    "rl2": ("ppo_lstm", "ppo_lstm.yml"),  # RL²: RecurrentPPO over the same tokens, memory across the trial
}
_UNSUPPORTED_KEYS = ("frame_stack", "vec_env_wrapper", "callback")
#: the entry keys that the zoo (and :meth:`Run.make_env`) read, not the algorithm
_ZOO_KEYS = ("n_envs", "n_timesteps", "normalize", "env_kwargs", "env_wrapper", "monitor_kwargs")


def load_hyperparams(conf_file: str | os.PathLike, env_id: str) -> dict[str, Any]:
    """
    The entry of ``env_id`` (else, for a ``module:id``, the entry of the bare ``id``, the key the RL Zoo reads with
    ``--gym-packages module``; else ``default``) in an RL-Zoo yaml file.

    :param conf_file: path of the yaml file
    :param env_id: env id
    :return: a copy of the entry
    """
    with open(conf_file) as file:
        configs = yaml.safe_load(file)
    for key in (env_id, env_id.rpartition(":")[2]):
        if key in configs:
            return dict(configs[key])
    if "default" in configs:
        return dict(configs["default"])
    raise ValueError(f"{env_id!r} has no entry (and there is no 'default') in {conf_file}; entries: {sorted(configs)!r}")


def evaluate_string(value: Any) -> Any:
    """
    A string-valued ``policy_kwargs`` / ``normalize`` / ``monitor_kwargs`` entry, evaluated as the RL Zoo does, with
    few names (``dict``, ``nn``, ``th``, ``tuple``, ``list``); other values are returned as they are.

    >>> evaluate_string("dict(preset='cpu', init_std=0.5)")
    {'preset': 'cpu', 'init_std': 0.5}

    :param value: the entry's value
    :raises ValueError: naming the entry's text when it does not evaluate
    """
    if isinstance(value, str):
        try:
            return eval(value, {"__builtins__": {}}, {"dict": dict, "nn": nn, "th": th, "tuple": tuple, "list": list})
        except Exception as error:  # a user's text: any failure is a config mistake
            raise ValueError(f"Cannot evaluate the config value {value!r}: {type(error).__name__}: {error}") from None
    return value


def _import_class(path: str) -> Any:
    """``"package.module.Class"`` -> the class (the zoo's dotted ``policy`` syntax)."""
    module_name, _, name = path.rpartition(".")
    try:
        return getattr(importlib.import_module(module_name), name)
    except (ImportError, AttributeError) as error:
        raise ValueError(f"Cannot import the policy class {path!r}: {error}") from error


def _schedule(value: Any) -> Any:
    """
    RL-Zoo schedule syntax: ``lin_3e-4`` is a linear decay to 0, a number is a constant, a callable is kept; and the
    paper's geometric decay, ``decay_<lr>_<factor>_<start>_<end>_<iterations>``
    (:class:`~sb3_trmrl.schedules.GeometricDecaySchedule`).
    """
    if callable(value):
        return value
    if isinstance(value, str) and value.startswith("decay_"):
        return GeometricDecaySchedule.from_string(value)
    if isinstance(value, str):
        kind, _, initial = value.partition("_")
        try:
            start = float(initial)
        except ValueError:
            start = None
        if kind != "lin" or start is None:
            raise ValueError(
                f"Unknown schedule {value!r}; use 'lin_<float>' (e.g. 'lin_3e-4'), a number or"
                " 'decay_<lr>_<factor>_<start>_<end>_<iterations>'"
            )
        return LinearSchedule(start, 0.0, 1.0)
    try:
        return ConstantSchedule(float(value))
    except (TypeError, ValueError) as error:
        raise ValueError(f"Unknown schedule {value!r}; use 'lin_<float>' (e.g. 'lin_3e-4') or a number") from error


@dataclass
class Run:
    """
    A training run's settings, resolved from a zoo config entry.

    :param env_id: env id
    :param method: method name (a key of :data:`METHODS`, or ``"custom"``)
    :param algo: zoo algo key (``"ppo"`` or ``"ppo_lstm"``)
    :param hyperparams: the raw config entry (saved to ``config.yml``)
    :param seed: seed
    :param folder: the run folder
    """

    env_id: str
    method: str
    algo: str
    hyperparams: dict[str, Any]
    seed: int
    folder: Path

    @classmethod
    def from_folder(cls, folder: str | os.PathLike) -> Run:
        """
        The run saved in ``folder`` (its ``config.yml``).

        :param folder: a run folder
        :raises ValueError: when ``folder`` has no ``config.yml``, or an empty one
        """
        folder = Path(folder)
        saved = read_run_config(folder)
        if not saved:
            raise ValueError(f"No run in {folder}: its {CONFIG_FILE} is missing or empty")
        missing = [key for key in ("env_id", "method", "algo", "hyperparams", "seed") if key not in saved]
        if missing:
            raise ValueError(f"{folder / CONFIG_FILE} lacks {missing!r}: it is not a config.yml that sb3-trmrl train wrote")
        check_choice(f"algo in {folder / CONFIG_FILE}:", saved["algo"], tuple(ALGOS))
        return cls(saved["env_id"], saved["method"], saved["algo"], saved["hyperparams"], saved["seed"], folder)

    def load_model(self, path: str | os.PathLike | None = None, device: str = "auto") -> BaseAlgorithm:
        """
        Load the run's model (default: the final ``model.zip``) with its algorithm class.

        :param path: a model zip of this run (a checkpoint, ``best/best_model.zip``)
        :param device: torch device
        """
        return ALGOS[self.algo].load(Path(path) if path is not None else self.folder / MODEL_FILE, device=device)

    def eval_env_kwargs(self) -> dict[str, Any]:
        """The run's env kwargs without the trial settings that the meta-evaluation sets itself."""
        env_kwargs = self.hyperparams.get("env_kwargs") or {}
        return {key: value for key, value in env_kwargs.items() if key not in EVALUATION_OWNED_KEYS}

    def env_kwargs_in_effect(self) -> dict[str, Any]:
        """:meth:`eval_env_kwargs` over the id's registered kwargs: what its evaluation envs are built with."""
        return {**gym.spec(self.env_id).kwargs, **self.eval_env_kwargs()}

    @classmethod
    def of_model(cls, model_path: str | os.PathLike) -> Run | None:
        """
        The run a model file belongs to (``model.zip``, ``best/best_model.zip``, ``checkpoints/rl_model_N_steps.zip``).

        :param model_path: the model file
        :return: the run, or None for a model saved outside a run folder
        """
        for folder in Path(model_path).resolve().parents[:2]:
            if (folder / CONFIG_FILE).exists():
                return cls.from_folder(folder)
        return None

    def normalization(self, model_path: str | os.PathLike | None = None) -> str | None:
        """
        Path of the VecNormalize stats saved with a model of this run (default: the final model).

        :param model_path: ``model.zip``, ``best/best_model.zip``, a checkpoint of this run, or ``<env_id>.zip`` of an
            agent folder
        :raises ValueError: when the run normalises observations but the stats are missing
        """
        path = Path(model_path) if model_path is not None else self.folder / MODEL_FILE
        match = re.fullmatch(r"rl_model_(\d+)_steps\.zip", path.name)
        if match:
            stats = path.with_name(f"rl_model_vecnormalize_{match.group(1)}_steps.pkl")
        elif path.name == "best_model.zip":
            stats = path.with_name("best_model_vecnormalize.pkl")
        elif path.name == f"{self.env_id}.zip":  # an agent in the RL Zoo's layout (sb3_trmrl.agents)
            stats = path.parent / self.env_id / NORMALIZATION_FILE
        else:
            stats = path.with_name(NORMALIZATION_FILE)
        if stats.exists():
            return str(stats)
        if evaluate_string(self.hyperparams.get("normalize", False)):
            raise ValueError(f"The run normalises observations but {stats} is missing")
        return None

    def meta_test_spec(
        self,
        model_path: str | os.PathLike | None = None,
        normalization: str | None = None,
        env_id: str | None = None,
        **settings: Any,
    ) -> MetaTestSpec:
        """
        The meta-test of a model of this run as it was trained: the run's env kwargs (:meth:`eval_env_kwargs`), the
        VecNormalize stats saved with that model (:meth:`normalization`) and the entry's ``env_wrapper``
        (:meth:`wrapper_class`), under the paper's protocol, with ``settings`` changed
        (:meth:`~sb3_trmrl.meta_tests.MetaTestSpec.replace`).

        :param model_path: ``model.zip`` (the default), ``best/best_model.zip`` or a checkpoint of this run
        :param normalization: VecNormalize stats to use instead of the model's own (then those need not exist)
        :param env_id: the env to meta-test on (default: the run's)
        :param settings: meta-test settings that differ (``protocol``, ``n_tasks``, ``seed``, ``env_kwargs``, ...)
        :return: the spec
        """
        spec = MetaTestSpec(
            env_id or self.env_id,
            env_kwargs=self.eval_env_kwargs(),
            normalization=normalization or self.normalization(model_path),
            wrapper_class=self.wrapper_class(),
        )
        return spec.replace(**settings)

    def wrapper_class(self) -> Callable[[gym.Env], gym.Env] | None:
        """The entry's ``env_wrapper``, parsed by the zoo's own ``get_wrapper_class``."""
        if not self.hyperparams.get("env_wrapper"):
            return None
        try:
            from rl_zoo3.utils import get_wrapper_class
        except ImportError as error:
            raise ImportError(
                f"The config of {self.env_id!r} has an env_wrapper, which needs the RL Zoo: pip install 'sb3_trmrl[zoo]'"
            ) from error
        try:
            return get_wrapper_class(self.hyperparams)
        except (AttributeError, ImportError) as error:
            raise ValueError(f"env_wrapper {self.hyperparams['env_wrapper']!r} cannot be imported: {error}") from None

    def make_env(self, seed: int, append_monitors: bool = False, n_envs: int | None = None, monitor: bool = True) -> VecEnv:
        """
        The training VecEnv (Monitor, optional env_wrapper and VecNormalize) as the zoo would build it.

        :param seed: the envs' seed
        :param append_monitors: append to the ``monitor/*.csv`` files instead of rewriting them (a resume)
        :param n_envs: this many envs instead of the entry's ``n_envs``
        :param monitor: write ``monitor/*.csv`` (False: Monitor wrappers without files, as for a check of the config)
        """
        params = self.hyperparams
        monitor_kwargs = {**evaluate_string(params.get("monitor_kwargs", {})), "override_existing": not append_monitors}
        vec_env = make_vec_env(
            self.env_id,
            n_envs=int(params.get("n_envs", 1)) if n_envs is None else n_envs,
            seed=seed,
            env_kwargs=params.get("env_kwargs"),
            wrapper_class=self.wrapper_class(),
            monitor_dir=str(self.folder / "monitor") if monitor else None,
            monitor_kwargs=monitor_kwargs,
        )
        normalize = evaluate_string(params.get("normalize", False))
        if normalize:
            kwargs = normalize if isinstance(normalize, dict) else {}
            vec_env = VecNormalize(vec_env, gamma=float(params.get("gamma", 0.99)), **kwargs)
        return vec_env

    def algo_kwargs(self) -> dict[str, Any]:
        """Constructor kwargs of the algorithm (what remains of the entry after the zoo's own keys)."""
        kwargs = dict(self.hyperparams)
        for key in _ZOO_KEYS:
            kwargs.pop(key, None)
        for key in _UNSUPPORTED_KEYS:
            if key in kwargs:
                raise ValueError(f"Config key {key!r} is not supported by `sb3_trmrl train`; use rl_zoo3.train for it")
        if "policy_kwargs" in kwargs:
            kwargs["policy_kwargs"] = evaluate_string(kwargs["policy_kwargs"])
        if isinstance(kwargs.get("policy"), str) and "." in kwargs["policy"]:  # a dotted class path, as the zoo allows
            kwargs["policy"] = _import_class(kwargs["policy"])
        for key in ("learning_rate", "clip_range"):
            if key in kwargs:
                kwargs[key] = _schedule(kwargs[key])
        _check_algo_kwargs(ALGOS[self.algo], kwargs)
        return kwargs


def _check_algo_kwargs(algo_class: type[BaseAlgorithm], kwargs: dict[str, Any]) -> None:
    """A config key that is neither the zoo's nor an argument of the algorithm: name it and the allowed ones."""
    for key, option in (("seed", "--seed"), ("device", "--device"), ("verbose", "--verbose")):
        if key in kwargs:
            raise ValueError(f"Config key {key!r} is set by sb3-trmrl train itself ({option}): remove it from the entry")
    allowed = set(inspect.signature(algo_class.__init__).parameters) - {"self", "env", "kwargs", "seed", "device", "verbose"}
    unknown = sorted(set(kwargs) - allowed)
    if unknown:
        raise ValueError(
            f"Unknown config key(s) {unknown!r} for {algo_class.__name__}; allowed: {sorted(allowed | set(_ZOO_KEYS))!r}"
        )


def _free_segment_path(folder: Path, done_steps: int) -> Path:
    """
    Where a resume from the ``done_steps`` checkpoint moves the current ``progress.csv``:
    ``progress_before_{done_steps}.csv``, or ``progress_before_{done_steps}_{k}.csv`` (k = 2, 3, ...) when an
    earlier resume from the same checkpoint (a run cut before its next checkpoint) already left that file.

    :param folder: the run's folder
    :param done_steps: the env steps of the checkpoint the run resumes from
    :return: a path that no segment holds yet
    """
    path, k = folder / f"progress_before_{done_steps}.csv", 2
    while path.exists():
        path, k = folder / f"progress_before_{done_steps}_{k}.csv", k + 1
    return path


def _extra_callbacks(callback: BaseCallback | list[BaseCallback] | None) -> list[BaseCallback]:
    """``train``'s ``callback`` as a list, checked: ``learn`` would fail on another object only once it has started."""
    callbacks = callback if isinstance(callback, list) else [] if callback is None else [callback]
    for item in callbacks:
        if not isinstance(item, BaseCallback):
            raise TypeError(f"callback must be a BaseCallback or a list of them, got {item!r}")
    return callbacks


@dataclass
class _Start:
    """
    Where a run starts: its folder (claimed), its settings, its budget, the checkpoint it resumes from and, for a
    resumed run, its ``config.yml`` as saved.
    """

    run: Run
    lock: RunFolderLock
    total: int
    checkpoint: Checkpoint | None
    saved_config: dict[str, Any] | None = None


def _resumed_run(
    base: Path,
    env_id: str,
    method: str,
    seed: int,
    overrides: dict[str, Any],
    n_timesteps: int | None,
    folder: Path | None = None,
) -> _Start:
    """
    ``folder`` (default: the latest run folder of ``base``), claimed, with its saved settings and budget and its newest
    loadable checkpoint.
    """
    folder = folder if folder is not None else RunFolder.latest(base).path
    if not (folder / CONFIG_FILE).exists():
        raise ValueError(f"--resume: no run to resume in {folder} (no {CONFIG_FILE})")
    lock = RunFolderLock(folder).acquire()
    try:
        config = read_run_config(folder)
        hyperparams = {**config["hyperparams"], **overrides}  # the saved settings, not this call's config file
        normalizes = bool(evaluate_string(hyperparams.get("normalize", False)))
        checkpoint = RunFolder(folder).latest_checkpoint(normalizes)
        if checkpoint is None:
            raise ValueError(f"--resume: no checkpoint that loads in {folder / 'checkpoints'}")
        if checkpoint.stats_path is not None and not normalizes:
            raise ValueError(f"{checkpoint.stats_path} holds VecNormalize stats but the run's config has no 'normalize'")
        if config.get("env_id") not in (None, env_id):
            raise ValueError(f"--resume {folder}: the run there trains {config['env_id']!r}, not {env_id!r}")
        saved_total = config.get("n_timesteps")
        total = n_timesteps if n_timesteps is not None else int(saved_total or float(hyperparams.get("n_timesteps", 1e6)))
        if total < checkpoint.steps:  # nothing would train, and config.yml would claim a budget the model exceeds
            raise ValueError(
                f"--resume --timesteps {total}: the run in {folder} has trained {checkpoint.steps} env steps already"
                f" ({checkpoint.model_path.name}); give a budget of at least {checkpoint.steps}"
            )
        _check_sizes(hyperparams)  # overrides of the resume included
        check_env_steps("n_timesteps", total)
        hyperparams = _fit_decay(hyperparams, total)  # a resume to another budget: the decay counts the new updates
        return _Start(Run(env_id, method, config["algo"], hyperparams, seed, folder), lock, total, checkpoint, config)
    except BaseException:
        lock.release()
        raise


def _new_run(
    base: Path,
    env_id: str,
    method: str,
    algo: str,
    seed: int,
    hyperparams: dict[str, Any],
    n_timesteps: int | None,
    exact: bool = False,
) -> _Start:
    """
    A new run folder (``base`` or the next free ``base_<k>``; with ``exact``, ``base`` itself), claimed, with its
    stale logs removed.
    """
    if exact:
        lock = RunFolderLock(base).acquire()
        if RunFolder(base).holds_results():
            lock.release()
            raise ValueError(f"run_folder {base} holds a trained run: resume it (resume=True) or give another folder")
    else:
        lock = claim_new_run_folder(base, lambda folder: RunFolder(folder).holds_results())
    folder = lock.folder
    # an earlier attempt here saved no model: its logs (and best/ model) are stale; the lock says nobody uses them
    for stale in [folder / META_EVAL_LOG, *folder.glob("progress*.csv"), *folder.glob("events.out.tfevents.*")]:
        stale.unlink(missing_ok=True)
    shutil.rmtree(folder / "best", ignore_errors=True)
    shutil.rmtree(folder / "monitor", ignore_errors=True)
    total = n_timesteps if n_timesteps is not None else int(float(hyperparams.get("n_timesteps", 1e6)))
    return _Start(Run(env_id, method, algo, _fit_decay(hyperparams, total), seed, folder), lock, total, None)


def _fit_decay(hyperparams: dict[str, Any], total: int) -> dict[str, Any]:
    """
    The entry with the paper's decay (``learning_rate: decay_<lr>_<factor>_<start>_<end>_<iterations>``) fitted to
    the run: its E₀ and E₁ count PPO updates, and its last field, which turns SB3's remaining progress into updates,
    becomes the run's own number of updates (``total / (n_steps × n_envs)``, rounded up). A run shorter or longer
    than the yaml's budget then follows the paper's schedule as far as it goes, instead of a squeezed or stretched
    one; its ``config.yml`` records the fitted form.

    >>> _fit_decay({"learning_rate": "decay_3e-5_0.1_100_750_2500", "n_steps": 400, "n_envs": 20}, 1_000_000)
    {'learning_rate': 'decay_3e-5_0.1_100_750_125', 'n_steps': 400, 'n_envs': 20}

    :param hyperparams: the run's entry
    :param total: the run's budget in env steps
    """
    value = hyperparams.get("learning_rate")
    if not (isinstance(value, str) and value.startswith("decay_")):
        return hyperparams
    schedule = GeometricDecaySchedule.from_string(value)  # a malformed form is named here
    updates = -(-total // (int(hyperparams.get("n_steps", 2048)) * int(hyperparams.get("n_envs", 1))))  # PPO's n_steps
    if updates == schedule.iterations:
        return hyperparams
    return {**hyperparams, "learning_rate": f"{value.rsplit('_', 1)[0]}_{updates}"}


def _start_run(
    env_id: str,
    method: str,
    conf_file: str | os.PathLike | None,
    seed: int,
    n_timesteps: int | None,
    log_folder: str | os.PathLike,
    resume: bool | str | os.PathLike,
    overrides: dict[str, Any],
    run_folder: str | os.PathLike | None = None,
) -> _Start:
    """Step 1 of :func:`train`: the run folder (new or resumed, claimed atomically), its settings and its budget."""
    algo, default_conf = METHODS[method]
    base = Path(run_folder) if run_folder is not None else Path(log_folder) / method / f"{env_id.split(':')[-1]}_{seed}"
    if resume:
        folder = Path(resume) if resume is not True else base if run_folder is not None else None
        return _resumed_run(base, env_id, method, seed, overrides, n_timesteps, folder)
    hyperparams = {**load_hyperparams(conf_file or CONFIG_DIR / default_conf, env_id), **overrides}
    _check_config(Run(env_id, method, algo, hyperparams, seed, base))  # before the folder is claimed
    return _new_run(base, env_id, method, algo, seed, hyperparams, n_timesteps, exact=run_folder is not None)


def _check_sizes(hyperparams: dict[str, Any]) -> None:
    """
    The entry's sizes and shapes that SB3 or the zoo would only trip over (an IndexError, an assert).

    :param hyperparams: the run's entry (overrides included)
    """
    if not isinstance(hyperparams.get("env_kwargs") or {}, dict):
        raise ValueError(
            f"env_kwargs must be a dict, got {hyperparams['env_kwargs']!r}; on the command line write a dict"
            " literal, e.g. --params \"env_kwargs:{'train_goals': 'fresh'}\""
        )
    for key in ("n_envs", "n_steps", "batch_size", "n_epochs"):
        if key in hyperparams:
            check_positive_int(key, hyperparams[key])
    if "n_timesteps" in hyperparams:
        check_env_steps("n_timesteps", int(float(hyperparams["n_timesteps"])))


def _check_config(run: Run) -> None:
    """
    A new run's config mistakes, before anything is written: its entry parsed and its sizes checked, then its
    algorithm built once on envs without monitor files (at most 2 of them, so that SB3's own check of
    ``n_steps * n_envs`` answers as for the run) and thrown away.

    :param run: the run to start (its folder is not touched)
    :raises ValueError: naming the mistake (an env kwarg gymnasium does not know raises its ``TypeError``)
    """
    _check_sizes(run.hyperparams)
    kwargs = run.algo_kwargs()
    vec_env = run.make_env(run.seed, n_envs=min(int(run.hyperparams.get("n_envs", 1)), 2), monitor=False)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the run's own construction warns (a mini-batch size, say) once
            ALGOS[run.algo](env=vec_env, device="cpu", verbose=0, **kwargs)
    except AssertionError as error:
        raise ValueError(f"{ALGOS[run.algo].__name__} refuses the config of {run.env_id!r}: {error}") from None
    finally:
        vec_env.close()


def _build_model(start: _Start, device: str, verbose: int) -> BaseAlgorithm:
    """Step 2 of :func:`train`: the envs and the model, fresh or loaded from the checkpoint."""
    run, checkpoint = start.run, start.checkpoint
    done_steps = 0 if checkpoint is None else checkpoint.steps
    # fresh env seeds after a resume, not a replay of the first tasks; monitor files are appended to
    vec_env = run.make_env(run.seed + done_steps, append_monitors=checkpoint is not None)
    if checkpoint is None:
        return ALGOS[run.algo](env=vec_env, seed=run.seed, device=device, verbose=verbose, **run.algo_kwargs())
    if checkpoint.stats_path is not None and isinstance(vec_env, VecNormalize):
        vec_env = VecNormalize.load(str(checkpoint.stats_path), vec_env.venv)
    # the paper's decay as fitted to this call's budget (_fit_decay), not the one pickled with the checkpoint
    decay = run.hyperparams.get("learning_rate")
    custom = {"learning_rate": _schedule(decay)} if isinstance(decay, str) and decay.startswith("decay_") else None
    return ALGOS[run.algo].load(checkpoint.model_path, env=vec_env, device=device, verbose=verbose, custom_objects=custom)


def _write_config_and_logger(model: BaseAlgorithm, start: _Start, verbose: int, extra: dict[str, Any] | None) -> None:
    """Step 3 of :func:`train`: ``config.yml`` (everything needed to resume or evaluate) and the CSV/TensorBoard logger."""
    run = start.run
    if start.checkpoint is not None and (run.folder / "progress.csv").exists():  # SB3's CSV writer truncates
        os.replace(run.folder / "progress.csv", _free_segment_path(run.folder, start.checkpoint.steps))
    saved = {
        "env_id": run.env_id,
        "method": run.method,
        "algo": run.algo,
        "seed": run.seed,
        "n_timesteps": start.total,
        "hyperparams": run.hyperparams,
        **(extra or {}),
    }
    if start.saved_config is not None:  # what the run was started with (a study trial, say) stays on record
        saved = {**start.saved_config, **saved}
    write_atomically(run.folder / CONFIG_FILE, lambda file: file.write(yaml.safe_dump(saved).encode()))
    model.set_logger(configure(str(run.folder), ["stdout", "csv", "tensorboard"] if verbose else ["csv", "tensorboard"]))


def _make_callbacks(
    start: _Start,
    n_envs: int,
    save_freq: int,
    max_time_s: float | None,
    meta_eval: dict[str, Any],
    verbose: int,
) -> tuple[CheckpointAfterUpdateCallback, list[BaseCallback]]:
    """Step 4 of :func:`train`: the checkpoints (and time limit) and the optional meta-evaluation."""
    run = start.run
    checkpoints = CheckpointAfterUpdateCallback(
        max(save_freq // n_envs, 1), RunFolder(run.folder).checkpoints_path, max_time_s=max_time_s
    )
    callbacks: list[BaseCallback] = [checkpoints]
    if meta_eval["freq"] > 0:
        callbacks.append(
            MetaEvalCallback(
                run.env_id,
                eval_freq=max(meta_eval["freq"] // n_envs, 1),
                n_tasks=meta_eval["tasks"],
                n_episodes=meta_eval["episodes"],
                split=meta_eval["split"],
                env_kwargs=run.hyperparams.get("env_kwargs"),
                wrapper_class=run.wrapper_class(),
                best_model_save_path=str(run.folder / "best"),
                log_path=str(run.folder / META_EVAL_LOG),
                verbose=verbose,
            )
        )
    return checkpoints, callbacks


def train(
    env_id: str,
    method: str = "trmrl",
    conf_file: str | os.PathLike | None = None,
    seed: int = 0,
    n_timesteps: int | None = None,
    log_folder: str | os.PathLike = "logs",
    save_freq: int = 50_000,
    resume: bool | str | os.PathLike = False,
    progress_bar: bool = True,
    device: str = "auto",
    verbose: int = 1,
    overrides: dict[str, Any] | None = None,
    meta_eval_freq: int = 0,
    meta_eval_tasks: int = 5,
    meta_eval_episodes: int = 2,
    meta_eval_split: str = "test",
    max_time_s: float | None = None,
    extra_config: dict[str, Any] | None = None,
    callback: BaseCallback | list[BaseCallback] | None = None,
    run_folder: str | os.PathLike | None = None,
) -> tuple[BaseAlgorithm, Run]:
    """
    Train ``method`` on ``env_id`` from a zoo config, with crash-safe checkpoints (model + VecNormalize),
    TensorBoard/CSV logs, optional meta-evaluation (:class:`MetaEvalCallback`, on held-out or training-distribution
    tasks) and resume. It runs in four steps, as the RL Zoo's ``ExperimentManager``: the run folder (claimed
    atomically, new or resumed), the model, ``config.yml`` and the logger, the callbacks.

    :param env_id: a registered env id
    :param method: a key of :data:`METHODS` (picks the algo and config file)
    :param conf_file: a zoo yaml file instead of the method's
    :param seed: seed
    :param n_timesteps: total env steps (default: the config's ``n_timesteps``; on resume, the run's own budget)
    :param log_folder: root folder of runs
    :param save_freq: checkpoint every ``save_freq`` env steps, after the policy update at or past each multiple
        (:class:`CheckpointAfterUpdateCallback`: a resume loses no collected steps)
    :param resume: continue the latest run of ``(method, env_id, seed)`` from its newest checkpoint that loads (model,
        optimizer, VecNormalize stats, step count; the run's saved config and budget, plus ``overrides``), or the run
        folder given (a path: ``<env_id>_<seed>`` while a later ``_<k>`` exists, say); a budget below the steps
        the checkpoint holds is refused; without it
        a new run goes to ``<env_id>_<seed>``, or the next ``<env_id>_<seed>_<k>`` that holds no model and that no live
        process uses (:func:`sb3_trmrl.run_folders.claim_new_run_folder`)
    :param progress_bar: show SB3's progress bar
    :param device: torch device
    :param verbose: SB3 verbosity
    :param overrides: entries that replace the config's (like the zoo's ``-params``)
    :param meta_eval_freq: meta-evaluate every ``meta_eval_freq`` env steps (0: never)
    :param meta_eval_tasks: tasks per meta-evaluation (of ``meta_eval_split``)
    :param meta_eval_episodes: episodes per task in a meta-evaluation
    :param meta_eval_split: the meta-evaluation's tasks: ``"test"`` (held-out) or ``"train"`` (training-distribution
        tasks, for selecting ``best/`` without looking at the held-out tasks)
    :param max_time_s: stop after this many seconds of training (a batch job's time limit), at the next update,
        with a checkpoint there (:class:`CheckpointAfterUpdateCallback`) and without the final ``model.zip``:
        ``resume=True`` goes on from that checkpoint (None: no limit)
    :param extra_config: more entries for ``config.yml`` (e.g. the study trial the hyper-parameters come from)
    :param callback: more callbacks for ``learn`` (a ``BaseCallback`` or a list of them; SB3's plain functions are
        refused); they run after the run's own (checkpoints, meta-evaluation)
    :param run_folder: the run folder itself instead of ``<log_folder>/<method>/<env_id>_<seed>`` (a point of an
        ablation grid, :mod:`sb3_trmrl.points`); a new run there is refused when it holds a trained run
    :return: the trained model and its run (the model as stopped, if ``max_time_s`` stopped it)
    :raises ValueError: on a bad argument or config, before anything is written
    :raises TypeError: on a ``callback`` that is not a ``BaseCallback`` (or a list of them), before anything is written
    :raises BlockingIOError: when ``resume`` finds the run folder in use by a live process
    """
    check_env_id(env_id)
    check_choice("method", method, tuple(METHODS))
    check_choice("meta_eval_split", meta_eval_split, ("train", "test"))
    check_seed("seed", seed)
    check_device(device)
    if isinstance(meta_eval_freq, bool) or not isinstance(meta_eval_freq, int) or meta_eval_freq < 0:
        raise ValueError(f"meta_eval_freq must be an int >= 0 (0: never), got {meta_eval_freq!r}")
    if meta_eval_freq:
        check_positive_int("meta_eval_tasks", meta_eval_tasks)
        check_positive_int("meta_eval_episodes", meta_eval_episodes)
    for name, steps in (("n_timesteps", n_timesteps), ("save_freq", save_freq)):
        if steps is not None:  # n_timesteps None: the config's budget, checked with the config
            check_env_steps(name, steps)
    extra_callbacks = _extra_callbacks(callback)
    if max_time_s is not None:  # before anything is built or written: a bad limit must not cost a run folder
        check_max_time(max_time_s)
    overrides = dict(overrides or {})
    if isinstance(overrides.get("env_kwargs"), str) and overrides["env_kwargs"].startswith("dict("):
        overrides["env_kwargs"] = evaluate_string(overrides["env_kwargs"])  # as policy_kwargs: dict(...) is taken
    start = _start_run(env_id, method, conf_file, seed, n_timesteps, log_folder, resume, overrides, run_folder)
    try:
        start.run.algo_kwargs()  # a resume's overrides, before the envs are built (a new run's were checked whole)
        model = _build_model(start, device, verbose)
        _write_config_and_logger(model, start, verbose, extra_config)
        meta_eval = {
            "freq": meta_eval_freq,
            "tasks": meta_eval_tasks,
            "episodes": meta_eval_episodes,
            "split": meta_eval_split,
        }
        checkpoints, callbacks = _make_callbacks(start, model.n_envs, save_freq, max_time_s, meta_eval, verbose)
        callbacks += extra_callbacks
        try:
            model.learn(
                _steps_to_learn(model, start.total),
                callback=CallbackList(callbacks),
                reset_num_timesteps=start.checkpoint is None,
                progress_bar=progress_bar,
            )
        except KeyboardInterrupt:  # Ctrl-C, or SIGTERM under sb3-trmrl train: say how to go on
            print(
                f"\nInterrupted after {model.num_timesteps} env steps; the last checkpoint is in"
                f" {RunFolder(start.run.folder).checkpoints_path}. Resume with:"
                f" sb3-trmrl train {env_id} --resume {start.run.folder}",
                file=sys.stderr,
            )
            raise
        _finish(model, start.run, start.total, checkpoints, verbose)
    finally:
        start.lock.release()
    return model, start.run


def _steps_to_learn(model: BaseAlgorithm, total: int) -> int:
    """
    The steps left to ``total``, rounded up to whole rollouts for an on-policy algorithm: it trains that many anyway
    (a rollout is never cut), and the progress bar then ends at its total.
    """
    remaining = max(total - model.num_timesteps, 0)
    if not isinstance(model, OnPolicyAlgorithm):
        return remaining
    per_update = model.n_steps * model.n_envs
    return -(-remaining // per_update) * per_update


def _finish(model: BaseAlgorithm, run: Run, total: int, checkpoints: CheckpointAfterUpdateCallback, verbose: int) -> None:
    """
    Save the final ``model.zip`` (and ``vecnormalize.pkl``) of a run that trained to its budget, each visible only
    once complete (stats first); for one that the time limit stopped, say where it stopped instead (its checkpoint
    is saved).
    """
    if checkpoints.stopped_at is not None:
        if verbose:
            print(
                f"max_time_s={checkpoints.max_time_s:g} reached: stopped at a checkpoint after "
                f"{checkpoints.stopped_at} of {total} steps; resume (sb3-trmrl train --resume) goes on from it"
            )
        return
    normalization = model.get_vec_normalize_env()
    if normalization is not None:
        save_normalization_atomically(normalization, RunFolder(run.folder).normalization_path)
    save_model_atomically(model, RunFolder(run.folder).model_path)
