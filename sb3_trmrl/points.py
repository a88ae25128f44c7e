"""Points: one training run named by what it trains, and the one way every orchestrator trains it.

A :class:`Point` is a (method, env, seed, budget) with its config entry and the changes made to it. Its run folder is
``<root>/<method>/<env_id>_<seed>_<digest>``, where the digest is that of its *effective* settings (defaults, presets,
the fitted learning-rate decay and the registered env kwargs filled in): two studies that train the same settings
(T-Fixup, 8 heads and N = 5 are one run of three studies) share one folder, and a retried trial finds the folder,
and its checkpoints, of the run it retries. :func:`train_point` trains a point there, or resumes it from its newest
checkpoint, or does nothing when it is finished; the ablation grid and ``benchmarks/learning.py`` both train through it.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sb3_trmrl.run_folders import RunFolder, RunFolderLock

__all__ = ["Point", "effective_settings", "meta_test_point", "train_point"]

#: seconds between two looks at a run folder that another live process holds
LOCK_POLL_SECONDS = 5.0


def effective_settings(config: Mapping[str, Any]) -> dict[str, Any]:
    """
    What a run trains, from the content of its ``config.yml`` (or a point's would-be one): ``env_id``, ``method``,
    ``algo``, ``seed``, ``n_timesteps`` and the entry, with the policy's defaults and presets and the id's registered
    env kwargs filled in, as JSON values.

    :param config: a mapping with those five keys and ``hyperparams``
    """
    from sb3_trmrl.envs import effective_env_kwargs
    from sb3_trmrl.policies import effective_policy_kwargs
    from sb3_trmrl.training import evaluate_string

    hyperparams = dict(config["hyperparams"])
    hyperparams["policy_kwargs"] = effective_policy_kwargs(evaluate_string(hyperparams.get("policy_kwargs")) or {})
    hyperparams["env_kwargs"] = effective_env_kwargs(config["env_id"], hyperparams.get("env_kwargs") or {})
    settings = {key: config[key] for key in ("env_id", "method", "algo", "seed", "n_timesteps")}
    settings["n_timesteps"] = int(settings["n_timesteps"])
    return json.loads(json.dumps({**settings, "hyperparams": hyperparams}, sort_keys=True, default=str))


def _digest(settings: Mapping[str, Any]) -> str:
    return hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:12]


@dataclass(frozen=True, eq=False)
class Point:
    """
    One training run, named by what it trains.

    :param env_id: the env id
    :param method: a key of :data:`sb3_trmrl.training.METHODS`
    :param seed: the seed
    :param budget: env steps
    :param conf_file: the RL-Zoo yaml of the entry (default: the method's packaged one)
    :param params: entries that replace the entry's (``--params``)
    :param policy_kwargs: entries merged into the entry's ``policy_kwargs``
    :param env_kwargs: entries merged into the entry's ``env_kwargs``
    """

    env_id: str
    method: str = "trmrl"
    seed: int = 0
    budget: int = 1_000_000
    conf_file: str | None = None
    params: Mapping[str, Any] = field(default_factory=dict)
    policy_kwargs: Mapping[str, Any] = field(default_factory=dict)
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)

    @functools.cached_property
    def _entry(self) -> dict[str, Any]:
        """The config entry the point changes, read once."""
        from sb3_trmrl.training import CONFIG_DIR, METHODS, load_hyperparams

        return load_hyperparams(self.conf_file or CONFIG_DIR / METHODS[self.method][1], self.env_id)

    def overrides(self) -> dict[str, Any]:
        """What ``train`` replaces in the entry: ``params``, then the merged ``policy_kwargs`` and ``env_kwargs``."""
        from sb3_trmrl.training import evaluate_string

        entry = {**self._entry, **self.params}
        overrides = dict(self.params)
        if self.policy_kwargs:
            overrides["policy_kwargs"] = {**(evaluate_string(entry.get("policy_kwargs")) or {}), **self.policy_kwargs}
        if self.env_kwargs:
            overrides["env_kwargs"] = {**(entry.get("env_kwargs") or {}), **self.env_kwargs}
        return overrides

    def settings(self) -> dict[str, Any]:
        """The point's effective settings (:func:`effective_settings`), as its run's ``config.yml`` will hold them."""
        from sb3_trmrl.training import METHODS, _fit_decay

        entry = {**self._entry, **self.overrides()}
        config = {"env_id": self.env_id, "method": self.method, "algo": METHODS[self.method][0], "seed": self.seed}
        return effective_settings({**config, "n_timesteps": self.budget, "hyperparams": _fit_decay(entry, self.budget)})

    @functools.cached_property
    def _digest(self) -> str:
        return _digest(self.settings())

    def digest(self) -> str:
        """The first 12 hex digits of the SHA-256 of :meth:`settings`."""
        return self._digest

    def folder(self, root: str | os.PathLike) -> RunFolder:
        """
        The point's run folder under ``root``: ``<method>/<env_id>_<seed>_<digest>``, or a folder of the former layout,
        ``<env_id>_<seed>`` without the digest, that trains these settings (it is used where it is).

        :param root: the root of the run folders
        """
        digest = self.digest()
        base = Path(root) / self.method / f"{self.env_id}_{self.seed}"
        folder = base.with_name(f"{base.name}_{digest}")
        if not folder.exists() and base.is_dir() and _digest_of(RunFolder(base)) == digest:
            return RunFolder(base)
        return RunFolder(folder)


def _digest_of(folder: RunFolder) -> str | None:
    """The digest of a run folder's saved settings, None when it has none that can be read."""
    try:
        config = folder.config()
        return _digest(effective_settings(config)) if config else None
    except Exception:  # a damaged or foreign folder is no run of any point
        return None


def _wait_until_free(folder: RunFolder, say: Callable[[str], None]) -> RunFolderLock:
    """The folder's lock, taken: wait while another live process holds it (a point's first trial, say)."""
    lock = folder.lock()
    told = False
    while not lock.try_acquire():
        if not told:
            say(f"{folder.path} is in use by a live process ({lock.holder()}): waiting for it")
            told = True
        time.sleep(LOCK_POLL_SECONDS)
    return lock


def train_point(
    point: Point,
    root: str | os.PathLike,
    say: Callable[[str], None] = print,
    **train_kwargs: Any,
) -> RunFolder:
    """
    Train a point in its run folder: nothing when it is finished, from its newest checkpoint when it has one, else
    from step 0. A folder that another live process holds is waited for first (also when another process takes it
    between that wait and the claim), so that a point is never trained twice on one file system.

    :param point: the point
    :param root: the root of the run folders
    :param say: where progress messages go
    :param train_kwargs: more arguments of :func:`sb3_trmrl.training.train` (``device``, ``save_freq``,
        ``callback``, ``max_time_s``, ``meta_eval_freq``, ...)
    :return: the run folder (finished, unless ``max_time_s`` stopped it)
    """
    from sb3_trmrl.training import train

    folder = point.folder(root)
    extra_config = {"point": point.digest(), **train_kwargs.pop("extra_config", {})}
    while True:
        _wait_until_free(folder, say).release()
        if folder.is_finished(point.budget):
            return folder
        resume = bool(folder.checkpoints())
        try:
            train(
                point.env_id,
                method=point.method,
                conf_file=point.conf_file,
                seed=point.seed,
                n_timesteps=point.budget,
                resume=resume,
                run_folder=folder.path,
                overrides=None if resume else point.overrides(),
                extra_config=extra_config,
                **train_kwargs,
            )
        except BlockingIOError:  # another process took the folder between the wait and the claim: wait for it
            continue
        return folder


def meta_test_point(folder: RunFolder, device: str = "auto") -> float:
    """
    The held-out meta-test of a finished run under the paper's protocol, written to ``meta_test.json`` once (under
    the folder's lock); its score.

    :param folder: a finished run folder
    :param device: torch device
    """
    from sb3_trmrl.evaluation import evaluate_meta
    from sb3_trmrl.training import Run

    result = folder.meta_test()
    if result is None:
        lock = _wait_until_free(folder, print)
        try:
            result = folder.meta_test()
            if result is None:
                run = Run.from_folder(folder.path)
                model = run.load_model(device=device)
                result = evaluate_meta(model, run.meta_test_spec(protocol="paper"))
                result.save(folder.meta_test_path)
        finally:
            lock.release()
    return result.score()
