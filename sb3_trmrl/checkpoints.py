"""Crash-safe checkpoints: files that appear only when complete, and the newest checkpoint that loads.

A checkpoint is SB3's pair ``rl_model_<N>_steps.zip`` + ``rl_model_vecnormalize_<N>_steps.pkl`` (the names of SB3's
``CheckpointCallback``). Each file is written under a hidden temporary name, flushed to disk and renamed, and the
stats are written before the zip: the zip's appearance commits the checkpoint, so a kill at any moment leaves either
the previous checkpoints only or a complete new one (plus, at worst, a stats file without its zip, which is ignored).
"""

from __future__ import annotations

import os
import pickle
import re
import warnings
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecNormalize

__all__ = [
    "CHECKPOINT_PATTERN",
    "Checkpoint",
    "checkpoint_problem",
    "find_checkpoints",
    "latest_loadable_checkpoint",
    "save_model_atomically",
    "save_normalization_atomically",
    "write_atomically",
]

#: the model file of a checkpoint; its stats are ``rl_model_vecnormalize_<N>_steps.pkl``
CHECKPOINT_PATTERN = re.compile(r"rl_model_(\d+)_steps\.zip")


def write_atomically(path: str | os.PathLike, write: Callable[[BinaryIO], object]) -> Path:
    """
    Write a file so that it is visible only once complete: ``write`` fills a hidden temporary file beside ``path``,
    which is flushed to disk and renamed to ``path`` (a rename is atomic on POSIX file systems).

    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> write_atomically(folder / "a.bin", lambda file: file.write(b"data")).read_bytes()
    b'data'

    :param path: the final path
    :param write: writes the content into the open binary file it is given
    :return: the final path
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(temporary, "wb") as file:
            write(file)
            file.flush()
            os.fsync(file.fileno())
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)
    return path


def save_model_atomically(model: BaseAlgorithm, path: str | os.PathLike) -> Path:
    """
    ``model.save(path)``, visible only once complete (:func:`write_atomically`).

    :param model: the model
    :param path: the ``.zip`` path
    :return: the path
    """
    return write_atomically(path, lambda file: model.save(file))  # type: ignore[arg-type]


def save_normalization_atomically(normalization: VecNormalize, path: str | os.PathLike) -> Path:
    """
    ``VecNormalize.save(path)`` (a pickle of the wrapper, as SB3 writes it), visible only once complete.

    :param normalization: the VecNormalize wrapper
    :param path: the ``.pkl`` path
    :return: the path
    """
    return write_atomically(path, lambda file: pickle.dump(normalization, file))


@dataclass(frozen=True)
class Checkpoint:
    """
    One checkpoint of a run.

    :param steps: its env step count
    :param model_path: the model zip
    :param stats_path: its VecNormalize stats (None when the file does not exist)
    """

    steps: int
    model_path: Path
    stats_path: Path | None


def find_checkpoints(folder: str | os.PathLike) -> list[Checkpoint]:
    """
    The checkpoints in a checkpoint folder, newest first (whether they load or not).

    :param folder: a run's ``checkpoints/`` folder
    """
    found = []
    for path in Path(folder).glob("rl_model_*_steps.zip"):
        match = CHECKPOINT_PATTERN.fullmatch(path.name)
        if match:
            steps = int(match.group(1))
            stats = path.with_name(f"rl_model_vecnormalize_{steps}_steps.pkl")
            found.append(Checkpoint(steps, path, stats if stats.exists() else None))
    return sorted(found, key=lambda checkpoint: checkpoint.steps, reverse=True)


def checkpoint_problem(checkpoint: Checkpoint) -> str | None:
    """
    Why a checkpoint would not load, or None: the zip must be a complete SB3 save (its ``data`` and
    ``policy.pth`` entries, every CRC right) and its stats, if any, a readable VecNormalize pickle.

    :param checkpoint: the checkpoint
    :return: the reason, or None when it loads
    """
    try:
        with zipfile.ZipFile(checkpoint.model_path) as archive:
            names = set(archive.namelist())
            missing = {"data", "policy.pth"} - names
            if missing:
                return f"it lacks {sorted(missing)!r}"
            broken = archive.testzip()
            if broken is not None:
                return f"its entry {broken!r} is corrupt"
    except (zipfile.BadZipFile, OSError) as error:
        return f"it is not a complete zip file ({error})"
    if checkpoint.stats_path is not None:
        try:
            with open(checkpoint.stats_path, "rb") as file:
                stats: Any = pickle.load(file)
        except Exception as error:  # any unpickling failure means the file is unusable
            return f"its stats {checkpoint.stats_path.name} do not load ({type(error).__name__}: {error})"
        if not isinstance(stats, VecNormalize):
            return f"its stats {checkpoint.stats_path.name} hold a {type(stats).__name__}, not VecNormalize"
    return None


def latest_loadable_checkpoint(folder: str | os.PathLike, normalizes: bool) -> Checkpoint | None:
    """
    The newest checkpoint of ``folder`` that loads; each newer one that does not is skipped with a warning that
    names the file and the reason.

    :param folder: a run's ``checkpoints/`` folder
    :param normalizes: whether the run normalises (then the checkpoint must have its VecNormalize stats)
    :return: the checkpoint, or None when there is none that loads
    :raises ValueError: when the newest loadable model of a normalising run has no stats file (resuming would
        restart the statistics under a model trained on normalised inputs)
    """
    for checkpoint in find_checkpoints(folder):
        problem = checkpoint_problem(checkpoint)
        if problem is not None:
            warnings.warn(f"Skipping checkpoint {checkpoint.model_path}: {problem}", stacklevel=2)
            continue
        if normalizes and checkpoint.stats_path is None:
            missing = checkpoint.model_path.with_name(f"rl_model_vecnormalize_{checkpoint.steps}_steps.pkl")
            raise ValueError(
                f"The run normalises observations but {missing} is missing: resuming would restart the statistics."
                f" Delete {checkpoint.model_path.name} to resume from the checkpoint before it"
            )
        return checkpoint
    return None
