"""Run folders: one type that owns a run's layout and state, claimed atomically by a lock that ``kill -9`` releases.

:class:`RunFolder` spells every file name of a run folder once (``config.yml``, ``model.zip``, ``vecnormalize.pkl``,
``meta_test.json``, ``checkpoints/``) and answers the questions the commands, the benchmark scripts and the ablation
grid ask of a run: is it finished, where does it resume, what did its meta-test give.

A process that trains in a run folder holds an ``fcntl.flock`` on its ``.lock`` file for as long as it trains. The
operating system drops the lock when the process ends, however it ends, so a folder is *live* exactly while its lock
is held: a second process never trains in it, and clean-up never touches it.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import time
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import yaml

if TYPE_CHECKING:
    from sb3_trmrl.checkpoints import Checkpoint
    from sb3_trmrl.evaluation import MetaEvalResult

__all__ = [
    "CHECKPOINTS_FOLDER",
    "CONFIG_FILE",
    "LOCK_FILE",
    "META_TEST_FILE",
    "MODEL_FILE",
    "NORMALIZATION_FILE",
    "RunFolder",
    "RunFolderLock",
    "claim_new_run_folder",
    "numbered_run_folders",
    "read_run_config",
    "saved_model_steps",
]

LOCK_FILE = ".lock"
#: a run's resolved settings: everything needed to resume, evaluate or compare it
CONFIG_FILE = "config.yml"
#: the final model, written once the run has trained to its budget
MODEL_FILE = "model.zip"
#: the final model's VecNormalize statistics (runs that normalise)
NORMALIZATION_FILE = "vecnormalize.pkl"
#: the final model's held-out meta-test under the paper's protocol (``sb3-trmrl evaluate``)
META_TEST_FILE = "meta_test.json"
#: the crash-safe checkpoints (:mod:`sb3_trmrl.checkpoints`)
CHECKPOINTS_FOLDER = "checkpoints"


def saved_model_steps(model_path: Path) -> int:
    """
    The env steps an SB3 model zip has trained: the ``num_timesteps`` of its ``data`` entry, read without loading
    the model.

    :param model_path: an SB3 model zip (a run's ``model.zip``, ``best/best_model.zip``, a checkpoint)
    """
    with zipfile.ZipFile(model_path) as archive:
        return int(json.loads(archive.read("data"))["num_timesteps"])


class RunFolderLock:
    """
    The exclusive claim on a run folder (its ``.lock`` file, with the holder's host, PID and start time in it).

    :param folder: the run folder (created if missing)
    :raises BlockingIOError: from :meth:`acquire` when another live process holds the folder
    """

    def __init__(self, folder: str | os.PathLike) -> None:
        self.folder = Path(folder)
        self._file: IO[str] | None = None

    @property
    def held(self) -> bool:
        """Whether this object holds the lock."""
        return self._file is not None

    def try_acquire(self) -> bool:
        """
        Take the lock if no live process holds it.

        :return: whether it was taken
        :raises OSError: when the holder's record cannot be written (the lock is given back first)
        """
        if self._file is not None:
            return True
        self.folder.mkdir(parents=True, exist_ok=True)
        file = open(self.folder / LOCK_FILE, "a+")
        try:
            fcntl.flock(file.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            file.close()
            return False
        try:
            file.seek(0)
            file.truncate()
            json.dump({"host": socket.gethostname(), "pid": os.getpid(), "since": time.time()}, file)
            file.flush()
        except OSError:  # a full disk, say: give the lock back, or this process would hold it with no way to let go
            file.close()
            raise
        self._file = file
        return True

    def acquire(self) -> RunFolderLock:
        """
        Take the lock or fail.

        :raises BlockingIOError: naming the folder and its holder when a live process holds it
        """
        if not self.try_acquire():
            raise BlockingIOError(f"The run folder {self.folder} is in use by a live process ({self.holder()})")
        return self

    def holder(self) -> str:
        """Who holds (or last held) the lock, as its ``.lock`` file says."""
        try:
            info = json.loads((self.folder / LOCK_FILE).read_text() or "{}")
        except (OSError, ValueError):
            return "holder unknown"
        return f"host {info.get('host')!r}, pid {info.get('pid')!r}"

    def release(self) -> None:
        """Give the folder up (the file stays; an unheld lock file means nothing)."""
        if self._file is not None:
            fcntl.flock(self._file.fileno(), fcntl.LOCK_UN)
            self._file.close()
            self._file = None

    def __enter__(self) -> RunFolderLock:
        return self.acquire()

    def __exit__(self, *exc_info: object) -> None:
        self.release()


def read_run_config(folder: str | os.PathLike) -> dict[str, Any]:
    """
    A run folder's saved settings (its ``config.yml``), ``{}`` when it has none or an empty one.

    :param folder: a run folder
    :raises ValueError: when the file holds something other than a mapping
    """
    path = Path(folder) / CONFIG_FILE
    if not path.exists():
        return {}
    with open(path) as file:
        saved = yaml.safe_load(file)
    if saved is None:
        return {}
    if not isinstance(saved, dict):
        raise ValueError(f"{path} holds a {type(saved).__name__}, not the mapping of a run's settings")
    return saved


def numbered_run_folders(base: str | os.PathLike) -> list[Path]:
    """
    ``base`` and its numbered siblings ``base_2``, ``base_3``, ... that exist, oldest first.

    :param base: the first run folder of a (method, env, seed)
    """
    base = Path(base)
    found = [base] if base.exists() else []
    numbered = [p for p in base.parent.glob(f"{base.name}_*") if p.name[len(base.name) + 1 :].isdigit()]
    return found + sorted(numbered, key=lambda p: int(p.name[len(base.name) + 1 :]))


def claim_new_run_folder(base: str | os.PathLike, holds_results: Callable[[Path], bool]) -> RunFolderLock:
    """
    Claim the first of ``base``, ``base_2``, ``base_3``, ... that no live process holds and that holds no results
    (``holds_results``): nothing trained is overwritten, and two processes started together get two folders.

    :param base: the first run folder
    :param holds_results: whether a folder holds a trained model (then it is never reused)
    :return: the held lock of the claimed folder
    """
    base = Path(base)
    k = 1
    while True:
        folder = base if k == 1 else base.with_name(f"{base.name}_{k}")
        lock = RunFolderLock(folder)
        if lock.try_acquire():
            if not holds_results(folder):
                return lock
            lock.release()
        k += 1


class RunFolder:
    """
    A run folder's layout and state: what ``sb3-trmrl train`` writes there, and what it means.

    >>> import tempfile
    >>> run = RunFolder(tempfile.mkdtemp())
    >>> run.is_finished(), run.model_path.name, run.latest_checkpoint(normalizes=False)
    (False, 'model.zip', None)

    :param path: the folder
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)

    def __repr__(self) -> str:
        return f"RunFolder({str(self.path)!r})"

    def __fspath__(self) -> str:
        return str(self.path)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, RunFolder) and other.path.absolute() == self.path.absolute()

    def __hash__(self) -> int:
        return hash(self.path.absolute())

    @property
    def config_path(self) -> Path:
        return self.path / CONFIG_FILE

    @property
    def model_path(self) -> Path:
        return self.path / MODEL_FILE

    @property
    def normalization_path(self) -> Path:
        return self.path / NORMALIZATION_FILE

    @property
    def meta_test_path(self) -> Path:
        return self.path / META_TEST_FILE

    @property
    def checkpoints_path(self) -> Path:
        return self.path / CHECKPOINTS_FOLDER

    def config(self) -> dict[str, Any]:
        """The run's saved settings (:func:`read_run_config`), ``{}`` before the run has started."""
        return read_run_config(self.path)

    def lock(self) -> RunFolderLock:
        """The folder's lock (not taken)."""
        return RunFolderLock(self.path)

    def checkpoints(self) -> list[Checkpoint]:
        """The run's checkpoints, newest first, whether they load or not."""
        from sb3_trmrl.checkpoints import find_checkpoints

        return find_checkpoints(self.checkpoints_path)

    def latest_checkpoint(self, normalizes: bool) -> Checkpoint | None:
        """The newest checkpoint that loads (:func:`~sb3_trmrl.checkpoints.latest_loadable_checkpoint`), or None."""
        from sb3_trmrl.checkpoints import latest_loadable_checkpoint

        return latest_loadable_checkpoint(self.checkpoints_path, normalizes)

    def holds_results(self) -> bool:
        """Whether the folder holds a trained model, final or checkpoint: a new run never reuses it."""
        return self.model_path.exists() or bool(self.checkpoints())

    def model_steps(self) -> int | None:
        """The env steps the final model has trained (its own count, from the zip), None before it exists."""
        return saved_model_steps(self.model_path) if self.model_path.exists() else None

    def is_finished(self, budget: int | None = None) -> bool:
        """
        Whether the run has trained to its budget: its final model exists (a run stopped by a time limit or a kill
        has none) and, with ``budget``, the run was started for that budget and the model holds at least that many
        steps.

        :param budget: the env steps the run must have been trained for (None: its own budget)
        """
        if not self.model_path.exists():
            return False
        if budget is None:
            return True
        trained_for = self.config().get("n_timesteps")
        steps = self.model_steps()
        return trained_for is not None and int(trained_for) == budget and steps is not None and steps >= budget

    def meta_test(self) -> MetaEvalResult | None:
        """The final model's meta-test (``meta_test.json``), None when the run has none."""
        from sb3_trmrl.evaluation import MetaEvalResult

        if not self.meta_test_path.exists():
            return None
        return MetaEvalResult.from_dict(json.loads(self.meta_test_path.read_text()))

    @classmethod
    def latest(cls, base: str | os.PathLike) -> RunFolder:
        """
        The run that ``--resume`` without a folder continues: the newest of ``base``, ``base_2``, ... that has
        started (its ``config.yml`` exists), else ``base``.

        :param base: the first run folder of a (method, env, seed)
        """
        started = [folder for folder in numbered_run_folders(base) if (folder / CONFIG_FILE).exists()]
        return cls(started[-1] if started else base)
