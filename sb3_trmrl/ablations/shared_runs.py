"""Runs shared between studies: a point that trains what another study's finished point trained copies that run."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import yaml

from sb3_trmrl.ablations.grid import AblationStudy
from sb3_trmrl.run_folders import CONFIG_FILE, read_run_config

__all__ = ["copy_finished_run", "remove_unfinished_copy", "same_finished_run"]


def _settings(config: dict[str, Any]) -> dict[str, Any]:
    """What a run trains, from its ``config.yml`` content: defaults, presets and registered env kwargs filled in."""
    from sb3_trmrl.envs import effective_env_kwargs
    from sb3_trmrl.policies import effective_policy_kwargs
    from sb3_trmrl.training import evaluate_string

    hyperparams = dict(config["hyperparams"])
    hyperparams["policy_kwargs"] = effective_policy_kwargs(evaluate_string(hyperparams.get("policy_kwargs")) or {})
    hyperparams["env_kwargs"] = effective_env_kwargs(config["env_id"], hyperparams.get("env_kwargs") or {})
    settings = {key: config[key] for key in ("env_id", "method", "algo", "seed", "n_timesteps")}
    return json.loads(json.dumps({**settings, "hyperparams": hyperparams}, default=str))  # tuples as lists


def same_finished_run(grid: AblationStudy, folder: Path, config: dict[str, Any]) -> Path | None:
    """
    A finished point of any study in ``grid.log_folder`` that trains what ``config`` trains (the base architecture is
    a variant of several studies: 8 heads, N = 5 and T-Fixup are the same run), or None. Copies, unfinished runs and
    folders that cannot be read are no sources.

    :param grid: the ablation grid of the point
    :param folder: the point's run folder (never its own source)
    :param config: what the point would write to its ``config.yml``
    """
    from sb3_trmrl.evaluation import MetaEvalResult

    wanted = _settings(config)
    pattern = f"*_{grid.env_id}/*/trmrl/{folder.name}"
    for candidate in sorted(grid.log_folder.glob(pattern)):
        if candidate == folder or not all((candidate / name).exists() for name in ("model.zip", "meta_test.json")):
            continue
        try:
            saved = read_run_config(candidate)
            same = not saved.get("same_run_as") and _settings(saved) == wanted
            if same:
                MetaEvalResult.from_dict(json.loads((candidate / "meta_test.json").read_text()))
        except Exception as error:  # a foreign or damaged folder is no source, and stops no point
            print(f"ablate: {candidate} is not a run to copy ({type(error).__name__}: {error}); skipped", flush=True)
            continue
        if same:
            return candidate
    return None


def copy_finished_run(source: Path, folder: Path, record: dict[str, Any], log_folder: Path) -> None:
    """
    Copy a finished run into ``folder`` (held by the caller's lock) without its checkpoints, with the files' times:
    its model last and its meta-test after it, each written atomically, so a kill mid-copy leaves a point that is
    copied again or re-tested. ``config.yml`` records the source as ``same_run_as``, relative to ``log_folder``.

    :param source: a finished run folder (:func:`same_finished_run`)
    :param folder: the point's run folder
    :param record: entries for the copy's ``config.yml`` (the point's ablation study and variant)
    :param log_folder: the grid's root folder
    """
    from sb3_trmrl.checkpoints import write_atomically

    def copy(path: Path) -> None:
        target = folder / path.relative_to(source)
        with open(path, "rb") as original:
            write_atomically(target, lambda file: shutil.copyfileobj(original, file))
        shutil.copystat(path, target)  # the progress segments' times order them (plots.read_progress)

    last = ("model.zip", "meta_test.json")
    for path in sorted(source.rglob("*")):
        parts = path.relative_to(source).parts
        if path.is_file() and parts[0] not in ("checkpoints", ".lock", *last) and not path.name.startswith("."):
            copy(path)
    config = read_run_config(source)
    config.update(record, same_run_as=source.relative_to(log_folder).as_posix())
    write_atomically(folder / CONFIG_FILE, lambda file: file.write(yaml.safe_dump(config).encode()))
    for name in last:
        copy(source / name)


def remove_unfinished_copy(folder: Path) -> None:
    """
    Empty ``folder`` (but its lock) when it holds a copy cut before its model: what it holds belongs to no run.

    :param folder: a point's run folder, held by the caller's lock
    """
    if (folder / "model.zip").exists() or not read_run_config(folder).get("same_run_as"):
        return
    for path in folder.iterdir():
        if path.name != ".lock":
            shutil.rmtree(path) if path.is_dir() else path.unlink()
