"""Fault-tolerant Optuna studies shared by many machines: storages, worker liveness, retried trials.

Every study of this project (``sb3-trmrl optimize``, ``sb3-trmrl ablate``) opens its storage with
:func:`make_storage` and tells dead workers from live ones in two ways (:func:`fail_dead_trials`):

- each worker holds a :class:`WorkerLock` while it runs trials, and records its path on each trial
  (:func:`record_worker`): a trial whose worker's lock is free belonged to a killed worker. A suspended worker keeps
  its lock, so it is never taken for dead. This needs only a file system shared by the workers (a journal file's);
- on an RDB storage, Optuna's heartbeats (every ``heartbeat_interval`` seconds; stale after twice that), for machines
  that share the database but no file system. A beat that the database misses is retried, not fatal.

A dead worker's trial becomes ``FAIL`` and :func:`retry_callback` queues it again with the same parameters and user
attributes, so a training trial finds its run folder and resumes from its last checkpoint. Only Optuna's public API
is used.
"""

from __future__ import annotations

import json
import os
import socket
import time
import warnings
from collections.abc import Callable, Generator
from pathlib import Path
from typing import Any

import optuna
from optuna.storages import BaseStorage, JournalStorage, RDBStorage
from optuna.storages.journal import JournalFileBackend, JournalFileSymlinkLock
from optuna.trial import FrozenTrial, TrialState

__all__ = [
    "DEFAULT_HEARTBEAT_INTERVAL",
    "MAX_RETRY",
    "RepairingJournalFileBackend",
    "ResilientRDBStorage",
    "WorkerLock",
    "fail_dead_trials",
    "load_trial",
    "make_storage",
    "rdb_url",
    "record_worker",
    "retry_callback",
    "storage_file_missing",
    "trial_summary",
    "worker_alive",
    "workers_folder",
]

#: seconds between a worker's heartbeats; a trial is stale after twice this
DEFAULT_HEARTBEAT_INTERVAL = 60
#: how often a killed worker's trial is re-run before it stays failed
MAX_RETRY = 3
#: the user attributes of a trial with the file name of its worker's :class:`WorkerLock`, and the trial it was recorded
#: for (a retry copies its predecessor's user attributes)
_WORKER_LOCK_ATTR = "worker_lock"
_WORKER_TRIAL_ATTR = "worker_trial"


#: the start of every line Optuna's journal writes (``json.dumps`` of a dict whose first key is ``op_code``)
_ENTRY_START = b'{"op_code"'


class RepairingJournalFileBackend(JournalFileBackend):
    """
    Optuna's journal file, robust to a writer killed in the middle of an append:

    - the cut-off line (no line end) is moved to ``<file>.damaged`` before the next append, with a warning naming the
      file and the line, so that the next entry does not join it (Optuna would append to it, and from then on every
      reader fails with a JSON error naming neither file nor line);
    - a line where that already happened (a cut-off entry, then a whole one) is read as its whole entry, with a
      warning;
    - any other damaged line is an error naming the file and the line.

    Nothing finished is lost: a cut-off entry was never read by any worker (Optuna reads whole lines only).

    :param path: the journal file
    """

    def __init__(self, path: str) -> None:
        self._path = Path(path)
        self._writers = JournalFileSymlinkLock(path)  # Optuna's default lock: the same file as other writers take
        super().__init__(path, lock_obj=self._writers)
        self._offsets: dict[int, int] = {0: 0}  # line number -> its byte offset, as Optuna's own reader keeps

    def read_logs(self, log_number_from: int) -> Generator[dict[str, Any], None, None]:
        with open(self._path, "rb") as file:
            remaining = os.stat(self._path).st_size  # lines appended while this reads are left for the next read
            start = 0
            if log_number_from in self._offsets:
                file.seek(self._offsets[log_number_from])
                start = log_number_from
                remaining -= self._offsets[log_number_from]
            for number, line in enumerate(file, start=start):
                remaining -= len(line)
                if remaining < 0 or not line.endswith(b"\n"):  # being written, or cut off (moved aside on append)
                    break
                self._offsets.setdefault(number + 1, self._offsets[number] + len(line))
                if number >= log_number_from:
                    yield self._entry(line, number + 1)

    def _entry(self, line: bytes, line_number: int) -> dict[str, Any]:
        try:
            return dict(json.loads(line))
        except json.JSONDecodeError as error:
            joined = line.rfind(_ENTRY_START)
            if joined > 0:
                try:
                    entry = dict(json.loads(line[joined:]))
                except json.JSONDecodeError:
                    pass
                else:
                    warnings.warn(
                        f"{self._path} line {line_number} starts with a cut-off entry (a writer killed in an append)"
                        " that the next one joined: the cut-off part is skipped",
                        stacklevel=2,
                    )
                    return entry
            raise ValueError(
                f"{self._path} line {line_number} is not a journal entry ({error}): the file is damaged beyond what"
                " a killed writer leaves; restore it from a copy, or move the line out"
            ) from None

    def append_logs(self, logs: list[dict[str, Any]]) -> None:
        text = "".join(json.dumps(log, separators=(",", ":")) + "\n" for log in logs)
        self._writers.acquire()
        try:
            self._move_cut_off_line()
            with open(self._path, "ab") as file:
                file.write(text.encode("utf-8"))
                file.flush()
                os.fsync(file.fileno())
        finally:
            self._writers.release()

    def _move_cut_off_line(self) -> None:
        """Under the writers' lock: a last line without its line end was cut off by a kill: set it aside."""
        path = self._path
        if not path.exists() or path.stat().st_size == 0:
            return
        with open(path, "r+b") as file:
            file.seek(-1, os.SEEK_END)
            if file.read(1) == b"\n":
                return
            data = path.read_bytes()
            cut = data.rfind(b"\n") + 1
            with open(f"{path}.damaged", "ab") as aside:
                aside.write(data[cut:] + b"\n")
            file.truncate(cut)
            file.flush()
            os.fsync(file.fileno())
        line_number = data[:cut].count(b"\n") + 1
        warnings.warn(
            f"{path} line {line_number} was cut off (a writer killed in an append): moved to "
            f"{path}.damaged; every line before it is kept",
            stacklevel=3,
        )


def _missed_beat(storage: BaseStorage, trial_id: int, error: Exception) -> None:
    """A heartbeat the storage did not take: warn, and let the next beat try again."""
    warnings.warn(
        f"heartbeat of trial {trial_id} not recorded ({type(error).__name__}: {error}); the next one retries",
        stacklevel=3,
    )


class ResilientRDBStorage(RDBStorage):
    """
    Optuna's ``RDBStorage`` whose heartbeats survive a database that is briefly away (a restart, a network cut): a
    beat that fails is a warning, and the next one tries again. Optuna's heartbeat thread has no ``except``: one
    failed beat ends it for good, the live trial turns stale, and another worker retrains it.
    """

    def record_heartbeat(self, trial_id: int) -> None:
        from sqlalchemy.exc import SQLAlchemyError

        try:
            super().record_heartbeat(trial_id)
        except SQLAlchemyError as error:
            _missed_beat(self, trial_id, error)


class WorkerLock:
    """
    A worker's liveness: an ``fcntl.flock`` on ``<folder>/<host>-<pid>-<random>.lock`` that the worker holds while it
    runs trials, and that the operating system drops when the process ends, however it ends. A suspended
    (``SIGSTOP``) worker, or one cut from its database for a while, still holds it: it is alive, and its trial is not
    taken from it. Every machine that shares ``folder`` (one machine, or a shared file system) can tell. The random
    part tells apart two workers with one host name and PID (containers).

    :param folder: the folder of the workers' locks (created if missing)
    """

    def __init__(self, folder: str | os.PathLike) -> None:
        import uuid

        self.path = Path(folder) / f"{socket.gethostname()}-{os.getpid()}-{uuid.uuid4().hex[:8]}.lock"
        self._file: Any = None

    def __enter__(self) -> WorkerLock:
        import fcntl

        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "a")
        fcntl.flock(self._file.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        return self

    def __exit__(self, *exc_info: object) -> None:
        self._file.close()  # drops the lock
        self.path.unlink(missing_ok=True)


def worker_alive(trial: FrozenTrial, folder: str | os.PathLike, journal: bool = False, grace: float = 60.0) -> bool | None:
    """
    Whether the worker of a running trial lives, as its :class:`WorkerLock` in ``folder`` says (the lock is only
    looked at, never created); None when this machine cannot tell.

    :param trial: a running trial
    :param folder: this machine's folder of the study's worker locks (:func:`workers_folder`)
    :param journal: whether the study is a journal file: every worker of it keeps its lock beside it, so a lock that
        is missing belongs to no live worker (a journal carried to another machine)
    :param grace: seconds after its start within which a trial may not have recorded its worker yet
    :return: True (alive), False (dead) or None (a worker on a machine that shares no file system with this one, or a
        trial too young to tell)
    """
    import fcntl

    attrs = trial.user_attrs
    if attrs.get(_WORKER_LOCK_ATTR) is None or attrs.get(_WORKER_TRIAL_ATTR) != trial.number:
        # no worker recorded yet, or only the dead predecessor's (a retry copies the user attributes)
        started = trial.datetime_start.timestamp() if trial.datetime_start is not None else time.time()
        return False if journal and time.time() - started > grace else None
    path = Path(folder) / Path(attrs[_WORKER_LOCK_ATTR]).name
    try:
        descriptor = os.open(path, os.O_RDONLY)
    except FileNotFoundError:  # gone with its worker, or on another machine's disk
        return False if journal or attrs.get("host") == socket.gethostname() else None
    except OSError:  # e.g. another user's lock file: this machine cannot tell
        return None
    try:
        fcntl.flock(descriptor, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(descriptor)  # drops the shared lock, if taken
    return False


def fail_dead_trials(study: optuna.Study, folder: str | os.PathLike, journal: bool = False, grace: float = 60.0) -> list[int]:
    """
    Fail the running trials of dead workers, and queue each again (:func:`retry_callback`, at most
    :data:`MAX_RETRY` times): on an RDB storage, Optuna's ``fail_stale_trials`` for the trials whose heartbeat is
    past the grace period; on any storage, the trials whose :class:`WorkerLock` is free (:func:`worker_alive`). A
    worker that two machines find dead at one moment is failed and queued once (the second ``tell`` is refused).

    :param study: the study
    :param folder: this machine's folder of the study's worker locks (:func:`workers_folder`)
    :param journal: whether the study is a journal file (:func:`worker_alive`)
    :param grace: seconds after its start within which a trial may not have recorded its worker yet
    :return: the numbers of the trials failed here by their worker lock
    """
    with warnings.catch_warnings():  # Optuna calls heartbeats experimental; this project relies on them
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        optuna.storages.fail_stale_trials(study)
    failed = []
    for trial in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        if worker_alive(trial, folder, journal, grace) is not False:
            continue
        try:
            study.tell(trial.number, state=TrialState.FAIL)
        except RuntimeError:
            pass  # a GridSampler whose grid is spent calls Study.stop after the state is set: outside optimize it raises
        except (ValueError, AssertionError, optuna.exceptions.UpdateFinishedTrialError):
            continue  # another worker failed it first
        ended = next(t for t in study.get_trials(deepcopy=True) if t.number == trial.number)
        retry_callback()(study, ended)
        failed.append(trial.number)
    return failed


def workers_folder(storage: str | os.PathLike, log_folder: str | os.PathLike) -> Path:
    """
    Where the workers of a study hold their :class:`WorkerLock`: beside a journal file (``<file>.workers``), which
    every worker of it shares; for a database, ``<log_folder>/.workers``.

    >>> str(workers_folder("logs/study.log", "logs")), str(workers_folder("postgresql://db/studies", "logs"))
    ('logs/study.log.workers', 'logs/.workers')

    :param storage: the study's storage
    :param log_folder: the worker's log folder
    """
    text = str(storage)
    return Path(f"{text}.workers") if text.endswith(".log") else Path(log_folder) / ".workers"


def retry_callback() -> Callable[[optuna.Study, FrozenTrial], None]:
    """
    Optuna's callback that queues a failed trial again (same params, user and system attributes) up to
    :data:`MAX_RETRY` times: ``RetryHeartbeatStaleTrialCallback`` (Optuna >= 4.9), else ``RetryFailedTrialCallback``.
    """
    callback_class = getattr(optuna.storages, "RetryHeartbeatStaleTrialCallback", None)
    if callback_class is None:
        callback_class = optuna.storages.RetryFailedTrialCallback
    with warnings.catch_warnings():  # Optuna marks heartbeats experimental; this project depends on them on purpose
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        return callback_class(max_retry=MAX_RETRY)


def rdb_url(url: str) -> str:
    """
    An RDB URL with an installed driver: ``postgresql://`` becomes ``postgresql+psycopg://`` (psycopg 3, the ``zoo``
    extra's driver and SQLAlchemy 2's default, so that the plain URL works in ``optuna.load_study`` and
    optuna-dashboard too) or, where only psycopg2 is installed, ``postgresql+psycopg2://``; other URLs are kept.

    >>> rdb_url("sqlite:///study.db")
    'sqlite:///study.db'

    :param url: a SQLAlchemy URL
    :raises ValueError: for a PostgreSQL URL when no driver is installed
    """
    if not url.startswith(("postgresql://", "postgres://")):
        return url
    rest = url.split("://", 1)[1]
    for module, dialect in (("psycopg", "psycopg"), ("psycopg2", "psycopg2")):
        try:
            __import__(module)
        except ImportError:
            continue
        return f"postgresql+{dialect}://{rest}"
    raise ValueError(f"{url!r} needs a PostgreSQL driver: pip install 'sb3_trmrl[zoo]' (psycopg 3)")


def storage_file_missing(storage: str | os.PathLike) -> bool:
    """
    Whether ``storage`` names a file that does not exist (a journal ``.log`` file, a ``sqlite:///`` database), which
    :func:`make_storage` would create: a reader that only looks at studies checks this first.

    >>> storage_file_missing("no/such/study.log"), storage_file_missing("postgresql://user@host/db")
    (True, False)

    :param storage: the path or URL
    """
    text = str(storage)
    if text.endswith(".log"):
        return not Path(text).exists()
    if text.startswith("sqlite:///"):
        return not Path(text[len("sqlite:///") :]).exists()
    return False


def make_storage(storage: str | os.PathLike, heartbeat_interval: int = DEFAULT_HEARTBEAT_INTERVAL) -> BaseStorage:
    """
    A study storage with heartbeats (grace period: twice the interval) and :data:`MAX_RETRY` retries of the trials
    of killed workers.

    - a path ending in ``.log``: a journal file (:class:`RepairingJournalFileBackend`; one machine or a shared file
      system, no server); its workers' liveness is their :class:`WorkerLock`, which needs no heartbeat;
    - ``postgresql://user:pass@host/db`` (shared by many machines), ``sqlite:///study.db`` or another SQLAlchemy
      URL: :class:`ResilientRDBStorage` (Optuna's ``RDBStorage``, heartbeats that survive a database briefly away).

    :param storage: the path or URL
    :param heartbeat_interval: seconds between heartbeats (> 0)
    :raises ValueError: for a storage that is neither, or a bad interval
    """
    if not (isinstance(heartbeat_interval, int) and heartbeat_interval > 0):
        raise ValueError(f"heartbeat_interval must be a positive number of seconds, got {heartbeat_interval!r}")
    text = str(storage)
    retry = retry_callback()
    if text.endswith(".log"):
        Path(text).parent.mkdir(parents=True, exist_ok=True)
        return JournalStorage(RepairingJournalFileBackend(text))
    if "://" in text:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            return ResilientRDBStorage(
                rdb_url(text),
                heartbeat_interval=heartbeat_interval,
                grace_period=2 * heartbeat_interval,
                heartbeat_stale_trial_callback=retry,
            )
    raise ValueError(
        f"Unknown storage {text!r}: use a journal file path ending in '.log', 'postgresql://user:pass@host/db'"
        " or 'sqlite:///study.db'"
    )


def record_worker(trial: optuna.Trial, run_folder: str | os.PathLike | None = None, worker: WorkerLock | None = None) -> None:
    """
    Record on a trial who runs it: ``host``, ``pid``, the worker's :class:`WorkerLock` and, for a training trial,
    its ``run_folder``.

    :param trial: the running trial
    :param run_folder: the trial's run folder
    :param worker: the lock this worker holds
    """
    trial.set_user_attr("host", socket.gethostname())
    trial.set_user_attr("pid", os.getpid())
    if worker is not None:
        trial.set_user_attr(_WORKER_LOCK_ATTR, worker.path.name)
        trial.set_user_attr(_WORKER_TRIAL_ATTR, trial.number)
    if run_folder is not None:
        trial.set_user_attr("run_folder", str(run_folder))


def load_trial(storage: str | os.PathLike, study_name: str, trial_number: int | None = None) -> FrozenTrial:
    """
    A trial of a stored study: the one numbered ``trial_number``, or the best one.

    :param storage: the study's storage (as :func:`make_storage` takes it)
    :param study_name: the study's name
    :param trial_number: the trial's number (as Optuna and ``sb3-trmrl optimize`` print it), None for the best
    :raises ValueError: naming the study's studies or trials when there is no such study or trial
    :raises FileNotFoundError: for a journal file or SQLite database that does not exist (nothing is created)
    """
    if storage_file_missing(storage):
        raise FileNotFoundError(f"No study storage at {str(storage)!r}")
    opened = make_storage(storage)
    names = [summary.study_name for summary in optuna.get_all_study_summaries(opened)]
    if study_name not in names:
        raise ValueError(f"No study {study_name!r} in {str(storage)!r}; its studies: {names!r}")
    study = optuna.load_study(study_name=study_name, storage=opened)
    if trial_number is None:
        try:
            return study.best_trial
        except ValueError as error:
            raise ValueError(f"The study {study_name!r} has no finished trial yet") from error
    trials = {trial.number: trial for trial in study.get_trials(deepcopy=False)}
    if trial_number not in trials:
        raise ValueError(f"The study {study_name!r} has no trial {trial_number!r}; its trials: 0..{len(trials) - 1}")
    return trials[trial_number]


def trial_summary(trial: FrozenTrial) -> dict[str, Any]:
    """What a run's ``config.yml`` records of the trial its hyper-parameters came from."""
    return {"number": trial.number, "state": trial.state.name, "value": trial.value, "params": dict(trial.params)}
