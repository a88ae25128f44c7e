"""Training runs from RL-Zoo yaml configs: build the model, train with checkpoints and meta-evaluation, resume.

A run folder ``<log_folder>/<method>/<env_id>_<seed>/`` holds ``config.yml`` (the resolved settings),
``checkpoints/`` (model + VecNormalize stats every ``save_freq`` steps), ``model.zip`` and
``vecnormalize.pkl`` (final), ``best/`` (the best model of the meta-evaluations during training, on held-out
tasks or, with ``meta_eval_split="train"``, on training-distribution tasks), ``meta_eval.jsonl``, ``progress*.csv`` and
TensorBoard event files.
"""

from __future__ import annotations

import glob
import importlib
import os
import re
import shutil
import time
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
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure
from stable_baselines3.common.utils import ConstantSchedule, LinearSchedule
from stable_baselines3.common.vec_env import VecEnv, VecNormalize
from torch import nn

from sb3_trmrl.envs.tasks import check_choice
from sb3_trmrl.evaluation import META_EVAL_LOG, MetaEvalCallback, check_env_id

__all__ = ["ALGOS", "CONFIG_DIR", "METHODS", "CheckpointAfterUpdateCallback", "Run", "load_hyperparams", "train"]

#: the repository's zoo configs (``zoo_configs/``)
CONFIG_DIR = Path(__file__).resolve().parent.parent / "zoo_configs"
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


def load_hyperparams(conf_file: str | os.PathLike, env_id: str) -> dict[str, Any]:
    """
    The entry of ``env_id`` (else ``default``) in an RL-Zoo yaml file.

    :param conf_file: path of the yaml file
    :param env_id: env id
    :return: a copy of the entry
    """
    with open(conf_file) as file:
        configs = yaml.safe_load(file)
    if env_id in configs:
        return dict(configs[env_id])
    if "default" in configs:
        return dict(configs["default"])
    raise ValueError(f"{env_id!r} has no entry (and there is no 'default') in {conf_file}; entries: {sorted(configs)!r}")


def _evaluate_string(value: Any) -> Any:
    """RL-Zoo evaluates string-valued ``policy_kwargs`` / ``normalize`` / ``monitor_kwargs``; so do we, with few names."""
    if isinstance(value, str):
        return eval(value, {"__builtins__": {}}, {"dict": dict, "nn": nn, "th": th, "tuple": tuple, "list": list})
    return value


def _import_class(path: str) -> Any:
    """``"package.module.Class"`` -> the class (the zoo's dotted ``policy`` syntax)."""
    module_name, _, name = path.rpartition(".")
    try:
        return getattr(importlib.import_module(module_name), name)
    except (ImportError, AttributeError) as error:
        raise ValueError(f"Cannot import the policy class {path!r}: {error}") from error


def _schedule(value: Any) -> Any:
    """RL-Zoo schedule syntax: ``lin_3e-4`` is a linear decay to 0, a number is a constant."""
    if isinstance(value, str):
        kind, initial = value.split("_")
        if kind != "lin":
            raise ValueError(f"Unknown schedule {value!r}; use 'lin_<float>' or a number")
        return LinearSchedule(float(initial), 0.0, 1.0)
    return ConstantSchedule(float(value))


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
        """
        folder = Path(folder)
        with open(folder / "config.yml") as file:
            saved = yaml.safe_load(file)
        return cls(saved["env_id"], saved["method"], saved["algo"], saved["hyperparams"], saved["seed"], folder)

    def load_model(self, path: str | os.PathLike | None = None, device: str = "auto") -> BaseAlgorithm:
        """
        Load the run's model (default: the final ``model.zip``) with its algorithm class.

        :param path: a model zip of this run (a checkpoint, ``best/best_model.zip``)
        :param device: torch device
        """
        return ALGOS[self.algo].load(Path(path) if path is not None else self.folder / "model.zip", device=device)

    def eval_env_kwargs(self) -> dict[str, Any]:
        """The run's env kwargs without the trial settings that the meta-evaluation sets itself."""
        owned = ("split", "task_index", "episodes_per_trial")
        return {key: value for key, value in (self.hyperparams.get("env_kwargs") or {}).items() if key not in owned}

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
            if (folder / "config.yml").exists():
                return cls.from_folder(folder)
        return None

    def normalization(self, model_path: str | os.PathLike | None = None) -> str | None:
        """
        Path of the VecNormalize stats saved with a model of this run (default: the final model).

        :param model_path: ``model.zip``, ``best/best_model.zip`` or a checkpoint of this run
        :raises ValueError: when the run normalises observations but the stats are missing
        """
        path = Path(model_path) if model_path is not None else self.folder / "model.zip"
        match = re.fullmatch(r"rl_model_(\d+)_steps\.zip", path.name)
        if match:
            stats = path.with_name(f"rl_model_vecnormalize_{match.group(1)}_steps.pkl")
        elif path.name == "best_model.zip":
            stats = path.with_name("best_model_vecnormalize.pkl")
        else:
            stats = path.with_name("vecnormalize.pkl")
        if stats.exists():
            return str(stats)
        if _evaluate_string(self.hyperparams.get("normalize", False)):
            raise ValueError(f"The run normalises observations but {stats} is missing")
        return None

    def meta_test_kwargs(
        self, model_path: str | os.PathLike | None = None, normalization: str | None = None
    ) -> dict[str, Any]:
        """
        What :func:`~sb3_trmrl.evaluation.evaluate_meta` needs to meta-test a model of this run as it was trained:
        the run's env kwargs (:meth:`eval_env_kwargs`), the VecNormalize stats saved with that model
        (:meth:`normalization`) and the entry's ``env_wrapper`` (:meth:`wrapper_class`).

        :param model_path: ``model.zip`` (the default), ``best/best_model.zip`` or a checkpoint of this run
        :param normalization: VecNormalize stats to use instead of the model's own (then those need not exist)
        :return: ``env_kwargs``, ``normalization`` and ``wrapper_class`` keyword arguments
        """
        return {
            "env_kwargs": self.eval_env_kwargs(),
            "normalization": normalization or self.normalization(model_path),
            "wrapper_class": self.wrapper_class(),
        }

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
        return get_wrapper_class(self.hyperparams)

    def make_env(self, seed: int) -> VecEnv:
        """The training VecEnv (Monitor, optional env_wrapper and VecNormalize) as the zoo would build it."""
        params = self.hyperparams
        monitor_kwargs = _evaluate_string(params.get("monitor_kwargs", {}))
        vec_env = make_vec_env(
            self.env_id,
            n_envs=int(params.get("n_envs", 1)),
            seed=seed,
            env_kwargs=params.get("env_kwargs"),
            wrapper_class=self.wrapper_class(),
            monitor_dir=str(self.folder / "monitor"),
            monitor_kwargs=monitor_kwargs,
        )
        normalize = _evaluate_string(params.get("normalize", False))
        if normalize:
            kwargs = normalize if isinstance(normalize, dict) else {}
            vec_env = VecNormalize(vec_env, gamma=float(params.get("gamma", 0.99)), **kwargs)
        return vec_env

    def algo_kwargs(self) -> dict[str, Any]:
        """Constructor kwargs of the algorithm (what remains of the entry after the zoo's own keys)."""
        kwargs = dict(self.hyperparams)
        for key in ("n_envs", "n_timesteps", "normalize", "env_kwargs", "env_wrapper", "monitor_kwargs"):
            kwargs.pop(key, None)
        for key in _UNSUPPORTED_KEYS:
            if key in kwargs:
                raise ValueError(f"Config key {key!r} is not supported by `sb3_trmrl train`; use rl_zoo3.train for it")
        if "policy_kwargs" in kwargs:
            kwargs["policy_kwargs"] = _evaluate_string(kwargs["policy_kwargs"])
        if isinstance(kwargs.get("policy"), str) and "." in kwargs["policy"]:  # a dotted class path, as the zoo allows
            kwargs["policy"] = _import_class(kwargs["policy"])
        for key in ("learning_rate", "clip_range"):
            if key in kwargs:
                kwargs[key] = _schedule(kwargs[key])
        return kwargs


def _run_folders(base: Path) -> list[Path]:
    """``base`` and its numbered siblings ``base_2``, ``base_3``, ... that exist, oldest first."""
    found = [base] if base.exists() else []
    numbered = [p for p in base.parent.glob(f"{base.name}_*") if p.name[len(base.name) + 1 :].isdigit()]
    return found + sorted(numbered, key=lambda p: int(p.name[len(base.name) + 1 :]))


def _has_model(folder: Path) -> bool:
    return (folder / "model.zip").exists() or any((folder / "checkpoints").glob("*.zip"))


def _new_run_folder(base: Path) -> Path:
    """``base``, or the next free ``base_<k>`` when an earlier run there holds a model: nothing trained is overwritten."""
    if not _has_model(base):
        return base
    k = 2
    while _has_model(base.with_name(f"{base.name}_{k}")):
        k += 1
    return base.with_name(f"{base.name}_{k}")


def _latest_checkpoint(folder: Path) -> tuple[Path, Path | None, int] | None:
    found = []
    for path in glob.glob(str(folder / "checkpoints" / "rl_model_*_steps.zip")):
        match = re.search(r"rl_model_(\d+)_steps\.zip$", path)
        if match:
            found.append((int(match.group(1)), Path(path)))
    if not found:
        return None
    steps, model_path = max(found)
    stats = folder / "checkpoints" / f"rl_model_vecnormalize_{steps}_steps.pkl"
    return model_path, stats if stats.exists() else None, steps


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


def _check_max_time(max_time_s: float) -> float:
    if not max_time_s >= 0:  # also refuses NaN
        raise ValueError(f"max_time_s must be >= 0 seconds, got {max_time_s!r}")
    return float(max_time_s)


class CheckpointAfterUpdateCallback(CheckpointCallback):
    """
    SB3's ``CheckpointCallback`` (the same files and names: ``{name_prefix}_{steps}_steps.zip``,
    ``{name_prefix}_vecnormalize_{steps}_steps.pkl``), saving right after a policy update instead of within a
    rollout. An on-policy algorithm counts a rollout's steps in ``num_timesteps`` as it collects them and updates the
    policy on them at the rollout's end, so a checkpoint saved within a rollout (SB3's, even at its last step) holds
    steps the policy was never updated on, and a resume from it skips them: up to ``n_steps × n_envs``, one update
    per resume. This one saves at the first update at or past every ``save_freq`` calls (counted from the model's
    step 0, so a resumed run keeps its schedule) and at the end of training (if it trained since the last save).

    With ``max_time_s`` it also stops ``learn`` at the first update past that many seconds of training (a batch job's
    time limit), with a checkpoint there: a resume from it loses nothing but its envs' unfinished trials (a resume
    starts new ones). It can overrun the limit by one rollout and update (with any evaluation in them), and the time
    before ``learn`` starts (building the envs, loading a checkpoint) is not counted: leave a job a margin.

    :param save_freq: checkpoint every ``save_freq`` calls (each call is one step of every env)
    :param save_path: the checkpoint folder
    :param max_time_s: seconds of training after which to stop (0: after the first update; None: no limit)
    :param name_prefix: the checkpoint files' prefix
    :param save_vecnormalize: also save the VecNormalize stats, if the model's env has them
    :param verbose: 2 prints each checkpoint's path
    """

    def __init__(
        self,
        save_freq: int,
        save_path: str | os.PathLike,
        max_time_s: float | None = None,
        name_prefix: str = "rl_model",
        save_vecnormalize: bool = True,
        verbose: int = 0,
    ) -> None:
        if save_freq < 1:
            raise ValueError(f"save_freq must be >= 1 call, got {save_freq!r}")
        super().__init__(save_freq, str(save_path), name_prefix, save_vecnormalize=save_vecnormalize, verbose=verbose)
        self.max_time_s = None if max_time_s is None else _check_max_time(max_time_s)
        #: the step count of the checkpoint the time limit stopped training at (None: not stopped)
        self.stopped_at: int | None = None
        self._start, self._saved_steps, self._first_rollout = 0.0, 0, True

    def _period(self, steps: int) -> int:
        """How many ``save_freq`` periods of calls ``steps`` env steps complete."""
        return steps // self.training_env.num_envs // self.save_freq

    def _save(self) -> None:
        self.num_timesteps = self.model.num_timesteps  # the names' step count: the model's, now
        path = self._checkpoint_path(extension="zip")
        self.model.save(path)
        normalization = self.model.get_vec_normalize_env()
        if self.save_vecnormalize and normalization is not None:
            normalization.save(self._checkpoint_path("vecnormalize_", extension="pkl"))
        if self.verbose >= 2:
            print(f"Saving model checkpoint to {path}")
        self._saved_steps = self.num_timesteps

    def _on_training_start(self) -> None:
        self._start, self._saved_steps, self._first_rollout = time.monotonic(), self.model.num_timesteps, True
        self.stopped_at = None

    def _on_rollout_start(self) -> None:
        if self._first_rollout:  # before the first rollout of this learn call: no update yet
            self._first_rollout = False
            return
        time_up = self.max_time_s is not None and time.monotonic() - self._start >= self.max_time_s
        if time_up or self._period(self.model.num_timesteps) > self._period(self._saved_steps):
            self._save()
        if time_up:
            self.stopped_at = self.model.num_timesteps

    def _on_step(self) -> bool:
        return self.stopped_at is None

    def _on_training_end(self) -> None:
        # training ran to its budget: its last update has just been made (a stopped run saved its checkpoint); saved
        # off the schedule too, so that a resume to a larger budget goes on from here, not from the last multiple
        if self.stopped_at is None and self.model.num_timesteps > self._saved_steps:
            self._save()


def train(
    env_id: str,
    method: str = "trmrl",
    conf_file: str | os.PathLike | None = None,
    seed: int = 0,
    n_timesteps: int | None = None,
    log_folder: str | os.PathLike = "logs",
    save_freq: int = 50_000,
    resume: bool = False,
    progress_bar: bool = True,
    device: str = "auto",
    verbose: int = 1,
    overrides: dict[str, Any] | None = None,
    meta_eval_freq: int = 0,
    meta_eval_tasks: int = 5,
    meta_eval_episodes: int = 2,
    meta_eval_split: str = "test",
    max_time_s: float | None = None,
) -> tuple[BaseAlgorithm, Run]:
    """
    Train ``method`` on ``env_id`` from a zoo config, with checkpoints (model + VecNormalize), TensorBoard/CSV
    logs, optional meta-evaluation (:class:`MetaEvalCallback`, on held-out or training-distribution tasks) and resume.

    :param env_id: a registered env id
    :param method: a key of :data:`METHODS` (picks the algo and config file)
    :param conf_file: a zoo yaml file instead of the method's
    :param seed: seed
    :param n_timesteps: total env steps (default: the config's ``n_timesteps``)
    :param log_folder: root folder of runs
    :param save_freq: checkpoint every ``save_freq`` env steps, after the policy update at or past each multiple
        (:class:`CheckpointAfterUpdateCallback`: a resume loses no collected steps)
    :param resume: continue the latest run of ``(method, env_id, seed)`` from its latest checkpoint (model,
        optimizer, VecNormalize stats, step count; the run's saved config, plus ``overrides``); without it a
        new run goes to ``<env_id>_<seed>``, or ``<env_id>_<seed>_<k>`` when that already holds a model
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
    :return: the trained model and its run (the model as stopped, if ``max_time_s`` stopped it)
    """
    check_env_id(env_id)
    check_choice("method", method, tuple(METHODS))
    if max_time_s is not None:  # before anything is built or written: a bad limit must not cost a run folder
        _check_max_time(max_time_s)
    algo, default_conf = METHODS[method]
    base = Path(log_folder) / method / f"{env_id.split(':')[-1]}_{seed}"
    if resume:
        folder = (_run_folders(base) or [base])[-1]
        checkpoint = _latest_checkpoint(folder)
        if checkpoint is None:
            raise ValueError(f"--resume: no checkpoint in {folder / 'checkpoints'}")
        # The saved settings, not this call's config file: a resumed run builds the same env and model.
        hyperparams = {**Run.from_folder(folder).hyperparams, **(overrides or {})}
    else:
        folder, checkpoint = _new_run_folder(base), None
        hyperparams = {**load_hyperparams(conf_file or CONFIG_DIR / default_conf, env_id), **(overrides or {})}
    if not isinstance(hyperparams.get("env_kwargs") or {}, dict):
        raise ValueError(
            f"env_kwargs must be a dict, got {hyperparams['env_kwargs']!r}; on the command line write a dict literal,"
            " e.g. --params \"env_kwargs:{'train_goals': 'fresh'}\""
        )
    total = int(n_timesteps if n_timesteps is not None else float(hyperparams.get("n_timesteps", 1e6)))
    run = Run(env_id, method, algo, hyperparams, seed, folder)
    run.folder.mkdir(parents=True, exist_ok=True)
    if checkpoint is None:  # a fresh run: logs (and a best/ model) of an earlier attempt that saved no model are stale
        for stale in [run.folder / META_EVAL_LOG, *run.folder.glob("progress*.csv")]:
            stale.unlink(missing_ok=True)
        shutil.rmtree(run.folder / "best", ignore_errors=True)
    if checkpoint is not None and checkpoint[1] is not None and not hyperparams.get("normalize"):
        raise ValueError(f"{checkpoint[1]} holds VecNormalize stats but the run's config has no 'normalize'")

    done_steps = 0 if checkpoint is None else checkpoint[2]
    vec_env = run.make_env(seed + done_steps)  # fresh env seeds after a resume, not a replay of the first tasks
    if checkpoint is None:
        model = ALGOS[algo](env=vec_env, seed=seed, device=device, verbose=verbose, **run.algo_kwargs())
    else:
        model_path, stats_path, _ = checkpoint
        if stats_path is not None and isinstance(vec_env, VecNormalize):
            vec_env = VecNormalize.load(str(stats_path), vec_env.venv)
        model = ALGOS[algo].load(model_path, env=vec_env, device=device, verbose=verbose)
    if done_steps and (run.folder / "progress.csv").exists():  # SB3's CSV writer truncates: keep the earlier segment
        os.replace(run.folder / "progress.csv", _free_segment_path(run.folder, done_steps))
    with open(run.folder / "config.yml", "w") as file:  # written once the run is known to start
        saved = {
            "env_id": env_id,
            "method": method,
            "algo": algo,
            "seed": seed,
            "n_timesteps": total,
            "hyperparams": hyperparams,
        }
        yaml.safe_dump(saved, file)
    model.set_logger(configure(str(run.folder), ["stdout", "csv", "tensorboard"] if verbose else ["csv", "tensorboard"]))

    checkpoints = CheckpointAfterUpdateCallback(
        max(save_freq // vec_env.num_envs, 1), run.folder / "checkpoints", max_time_s=max_time_s
    )
    callbacks: list[BaseCallback] = [checkpoints]
    if meta_eval_freq > 0:
        callbacks.append(
            MetaEvalCallback(
                env_id,
                eval_freq=max(meta_eval_freq // vec_env.num_envs, 1),
                n_tasks=meta_eval_tasks,
                n_episodes=meta_eval_episodes,
                split=meta_eval_split,
                env_kwargs=hyperparams.get("env_kwargs"),
                wrapper_class=run.wrapper_class(),
                best_model_save_path=str(run.folder / "best"),
                log_path=str(run.folder / META_EVAL_LOG),
                verbose=verbose,
            )
        )
    model.learn(
        max(total - model.num_timesteps, 0),
        callback=CallbackList(callbacks),
        reset_num_timesteps=checkpoint is None,
        progress_bar=progress_bar,
    )
    _finish(model, run, total, checkpoints, verbose)
    return model, run


def _finish(model: BaseAlgorithm, run: Run, total: int, checkpoints: CheckpointAfterUpdateCallback, verbose: int) -> None:
    """
    Save the final ``model.zip`` (and ``vecnormalize.pkl``) of a run that trained to its budget; for one that the
    time limit stopped, say where it stopped instead (its checkpoint is saved).
    """
    if checkpoints.stopped_at is not None:
        if verbose:
            print(
                f"max_time_s={checkpoints.max_time_s:g} reached: stopped at a checkpoint after "
                f"{checkpoints.stopped_at} of {total} steps; resume (sb3-trmrl train --resume) goes on from it"
            )
        return
    model.save(run.folder / "model")
    normalization = model.get_vec_normalize_env()
    if normalization is not None:
        normalization.save(str(run.folder / "vecnormalize.pkl"))
