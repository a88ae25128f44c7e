"""Run folders claimed atomically: an exclusive lock that no two processes hold, released even by ``kill -9``.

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
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import yaml

__all__ = ["CONFIG_FILE", "LOCK_FILE", "RunFolderLock", "claim_new_run_folder", "numbered_run_folders", "read_run_config"]

LOCK_FILE = ".lock"
#: a run's resolved settings: everything needed to resume, evaluate or compare it
CONFIG_FILE = "config.yml"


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
        file.seek(0)
        file.truncate()
        json.dump({"host": socket.gethostname(), "pid": os.getpid(), "since": time.time()}, file)
        file.flush()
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
