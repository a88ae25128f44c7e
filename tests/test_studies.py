"""Fault-tolerant studies: storages, worker liveness, a killed worker's trial re-run, trials turned into runs."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

optuna = pytest.importorskip("optuna")

from optuna.storages import JournalStorage, RDBStorage  # noqa: E402
from optuna.trial import TrialState  # noqa: E402

from sb3_trmrl.cli import main  # noqa: E402
from sb3_trmrl.studies import load_trial, make_storage, rdb_url, worker_alive  # noqa: E402

ENV_ID = "TrMRL-PointGoal-v0"
WORKER = """
import sys, time, optuna
from sb3_trmrl.studies import WorkerLock, fail_dead_trials, make_storage, record_worker
study = optuna.create_study(study_name="s", storage=make_storage(sys.argv[1], heartbeat_interval=1), load_if_exists=True)
with WorkerLock(sys.argv[3]) as worker:
    def objective(trial):
        x = trial.suggest_float("x", 0, 1)
        record_worker(trial, None, worker)
        print("running", flush=True)
        time.sleep(float(sys.argv[2]))
        return x
    fail_dead_trials(study, sys.argv[3])
    study.optimize(objective, n_trials=1)
"""


def test_storage_kinds(tmp_path):
    assert isinstance(make_storage(tmp_path / "a" / "study.log"), JournalStorage)
    assert isinstance(make_storage(f"sqlite:///{tmp_path / 'study.db'}"), RDBStorage)
    assert isinstance(make_storage(tmp_path / "study.log"), JournalStorage)
    with pytest.raises(ValueError, match=r"Unknown storage 'study\.db': use a journal file path ending in '\.log'"):
        make_storage("study.db")
    with pytest.raises(ValueError, match="heartbeat_interval must be a positive number of seconds, got 0"):
        make_storage(tmp_path / "study.log", heartbeat_interval=0)
    pytest.importorskip("psycopg")
    assert rdb_url("postgresql://user:pass@host/db") == "postgresql+psycopg://user:pass@host/db"


def _start_worker(storage: str, workers: Path, seconds: float) -> subprocess.Popen[str]:
    worker = subprocess.Popen(
        [sys.executable, "-c", WORKER, storage, str(seconds), str(workers)], stdout=subprocess.PIPE, text=True
    )
    assert worker.stdout is not None and worker.stdout.readline().strip() == "running"
    return worker


def _check_retry(storage: str, workers: Path) -> None:
    worker = _start_worker(storage, workers, 600)
    os.kill(worker.pid, signal.SIGKILL)
    worker.wait()
    (trial,) = optuna.load_study(study_name="s", storage=make_storage(storage)).trials
    assert trial.state == TrialState.RUNNING and trial.user_attrs["pid"] == worker.pid
    assert trial.user_attrs["host"] == socket.gethostname() and worker_alive(trial, workers) is False
    subprocess.run([sys.executable, "-c", WORKER, storage, "0", str(workers)], check=True, capture_output=True)
    trials = optuna.load_study(study_name="s", storage=make_storage(storage)).trials
    assert [t.state for t in trials] == [TrialState.FAIL, TrialState.COMPLETE]
    assert trials[1].params == trials[0].params  # the killed trial, re-run
    assert trials[1].system_attrs["failed_trial"] == 0


def test_a_killed_workers_trial_is_rerun_journal(tmp_path):
    _check_retry(str(tmp_path / "study.log"), tmp_path / "workers")


def test_a_killed_workers_trial_is_rerun_sqlite(tmp_path):
    _check_retry(f"sqlite:///{tmp_path / 'study.db'}", tmp_path / "workers")


def test_a_killed_workers_trial_is_rerun_postgresql(postgres, tmp_path):
    _check_retry(postgres, tmp_path / "workers")  # the README's plain postgresql:// URL, with the zoo extra's driver
    # the same plain URL in Optuna's own API (and so optuna-dashboard): SQLAlchemy's default driver is psycopg 3
    summaries = optuna.get_all_study_summaries(storage=postgres)
    assert summaries and optuna.load_study(study_name=summaries[0].study_name, storage=postgres).trials


def _study_with_a_trmrl_trial(storage: str) -> None:
    study = optuna.create_study(study_name="trmrl", storage=make_storage(storage), direction="maximize")
    params = {"d_model": 16, "n_layers": 1, "ffn_multiplier": 2, "init_std": 0.2, "value_function": "shared",
              "output_weights_scale": 0.01, "batch_size": 40, "learning_rate": 1e-3, "ent_coef": 1e-8, "n_epochs": 2,
              "clip_range": 0.2, "gamma": 0.9, "gae_lambda": 0.9, "max_grad_norm": 0.5}  # fmt: skip
    distributions = {
        name: optuna.distributions.CategoricalDistribution([value])
        for name, value in params.items()
        if name != "learning_rate"
    }
    distributions["learning_rate"] = optuna.distributions.FloatDistribution(1e-5, 1e-2, log=True)
    study.add_trial(optuna.trial.create_trial(params=params, distributions=distributions, value=-1.0))
    study.add_trial(optuna.trial.create_trial(params=params, distributions=distributions, value=-2.0))  # the zoo skips id 0


def test_train_from_a_trial(tmp_path):
    storage = str(tmp_path / "study.log")
    _study_with_a_trmrl_trial(storage)
    assert load_trial(storage, "trmrl", None).number == 0
    with pytest.raises(FileNotFoundError, match=r"No study storage at '.*missing\.log'"):
        load_trial(str(tmp_path / "missing.log"), "trmrl", 0)
    assert not (tmp_path / "missing.log").exists()
    for flag in (["--trial-id", "0"], ["--best"]):
        main(["train", ENV_ID, "--timesteps", "80", "--log-folder", str(tmp_path), "--no-progress", "--verbose", "0",
              "--storage", storage, "--study-name", "trmrl", *flag, "--params", "n_envs:2", "n_steps:40"])  # fmt: skip
    folder = tmp_path / "trmrl" / f"{ENV_ID}_0"
    config = yaml.safe_load((folder / "config.yml").read_text())
    assert config["trial"]["number"] == 0 and config["trial"]["study_name"] == "trmrl"
    assert config["hyperparams"]["batch_size"] == 40 and config["hyperparams"]["n_epochs"] == 2
    kwargs = config["hyperparams"]["policy_kwargs"]
    assert kwargs["d_model"] == 16 and kwargs["n_heads"] == 2 and kwargs["dim_feedforward"] == 32
    assert kwargs["preset"] == "cpu" and kwargs["value_function"] == "shared"  # merged into the entry's
    with pytest.raises(SystemExit, match=r"no trial 7; its trials: 0\.\.1"):
        main(["train", ENV_ID, "--storage", storage, "--study-name", "trmrl", "--trial-id", "7"])
    with pytest.raises(SystemExit, match="No study 'other'"):
        main(["train", ENV_ID, "--storage", storage, "--study-name", "other", "--best"])


def test_zoo_trial_id_reads_a_trmrl_study(tmp_path):
    pytest.importorskip("rl_zoo3")
    storage = str(tmp_path / "study.log")
    _study_with_a_trmrl_trial(storage)
    conf = str(Path(__file__).resolve().parent.parent / "zoo_configs" / "ppo.yml")
    subprocess.run(
        [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", ENV_ID, "--gym-packages", "sb3_trmrl",
         "--conf-file", conf, "-n", "80", "--storage", storage, "--study-name", "trmrl", "--trial-id", "1",
         "-f", str(tmp_path / "logs"), "-params", "n_envs:2", "n_steps:40"],
        check=True, capture_output=True, cwd=tmp_path,
    )  # fmt: skip
    saved = yaml.load(next((tmp_path / "logs").rglob("config.yml")).read_text(), Loader=yaml.UnsafeLoader)
    entries = dict(saved)
    assert entries["batch_size"] == 40 and "d_model" in str(entries["policy_kwargs"])


def test_a_suspended_worker_is_alive_and_a_killed_one_dead(tmp_path):
    """SIGSTOP keeps the worker's lock: no other worker takes its trial, however long it is away."""
    storage = str(tmp_path / "study.log")
    worker = _start_worker(storage, tmp_path / "workers", 600)
    os.kill(worker.pid, signal.SIGSTOP)
    time.sleep(1.0)
    (trial,) = optuna.load_study(study_name="s", storage=make_storage(storage)).trials
    assert worker_alive(trial, tmp_path / "workers") is True
    os.kill(worker.pid, signal.SIGKILL)
    worker.wait()
    assert worker_alive(trial, tmp_path / "workers") is False


def test_a_trial_without_its_own_worker_record_is_judged_by_its_age(tmp_path):
    """A retry copies its dead predecessor's user attributes: its lock says nothing until the trial records its own."""
    study = optuna.create_study(storage=make_storage(tmp_path / "s.log"))
    copied = {"worker_lock": "vm-1-deadbeef.lock", "worker_trial": 7, "host": socket.gethostname()}
    study.add_trial(optuna.trial.create_trial(state=TrialState.RUNNING, user_attrs=copied))
    (trial,) = study.trials
    assert worker_alive(trial, tmp_path, journal=True) is None, "young: its worker may not have recorded itself yet"
    assert worker_alive(trial, tmp_path, journal=True, grace=-1.0) is False, "old, on a journal: nobody runs it"
    assert worker_alive(trial, tmp_path, journal=False, grace=-1.0) is None, "on a database: the heartbeat decides"


def _journal_with_trials(path: Path, n_trials: int) -> None:
    study = optuna.create_study(study_name="s", storage=make_storage(path))
    study.optimize(lambda trial: trial.suggest_float("x", 0, 1), n_trials=n_trials)


def test_a_journal_line_cut_by_a_kill_is_moved_aside_and_nothing_finished_is_lost(tmp_path):
    """``truncate -s -7`` of the journal (a writer killed in an append), then workers go on."""
    path = tmp_path / "s.log"
    _journal_with_trials(path, 3)
    lines = path.read_bytes().count(b"\n")
    os.truncate(path, path.stat().st_size - 7)  # the last entry (trial 2's end) loses its last 7 bytes
    study = optuna.load_study(study_name="s", storage=make_storage(path))  # readers skip the cut-off line
    assert [t.state for t in study.trials] == [TrialState.COMPLETE] * 2 + [TrialState.RUNNING]
    with pytest.warns(UserWarning, match=rf"s\.log line {lines} was cut off .*: moved to .*s\.log\.damaged"):
        study.optimize(lambda trial: trial.suggest_float("x", 0, 1), n_trials=1)  # the next append
    assert (tmp_path / "s.log.damaged").read_bytes().count(b"\n") == 1
    reread = optuna.load_study(study_name="s", storage=make_storage(path))
    assert [t.state for t in reread.trials].count(TrialState.COMPLETE) == 3, "the two finished before, and the new one"
    # a fresh process reads it: no JSON error
    script = "import optuna, sys; from sb3_trmrl.studies import make_storage; "
    script += "print(len(optuna.load_study(study_name='s', storage=make_storage(sys.argv[1])).trials))"
    result = subprocess.run([sys.executable, "-c", script, str(path)], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "4"


def test_a_line_that_a_writer_joined_to_a_cut_off_one_is_read_and_a_damaged_one_is_named(tmp_path):
    """A journal whose cut-off line a writer joined (Optuna's own appends do): read, with a warning."""
    from optuna.storages.journal import JournalFileBackend

    path = tmp_path / "s.log"
    _journal_with_trials(path, 2)
    *before, last, _ = path.read_bytes().split(b"\n")
    path.write_bytes(b"\n".join([*before, last[:-7] + last, b""]))  # the cut-off entry, then the same entry whole
    plain = optuna.load_study(study_name="s", storage=JournalStorage(JournalFileBackend(str(path))))
    assert plain.trials[1].state == TrialState.RUNNING  # Optuna's own reader drops the line: trial 1 never ends
    with pytest.warns(UserWarning, match=r"s\.log line \d+ starts with a cut-off entry .*: the cut-off part is skipped"):
        study = optuna.load_study(study_name="s", storage=make_storage(path))
    assert [t.state for t in study.trials] == [TrialState.COMPLETE] * 2
    data = path.read_bytes().split(b"\n")
    path.write_bytes(b"\n".join([data[0], b"not json", *data[1:]]))
    with pytest.raises(ValueError, match=r"s\.log line 2 is not a journal entry .*: the file is damaged beyond"):
        optuna.load_study(study_name="s", storage=make_storage(path))


def test_a_heartbeat_the_database_misses_is_retried_not_fatal(tmp_path, monkeypatch):
    """Optuna's heartbeat thread ends at its first exception: a database restart must cost one beat, not the trial."""
    from sqlalchemy.exc import OperationalError

    storage = make_storage(f"sqlite:///{tmp_path / 'study.db'}", heartbeat_interval=1)
    study = optuna.create_study(study_name="s", storage=storage)
    trial = study.ask()

    def server_away(self, trial_id):
        raise OperationalError("UPDATE", {}, Exception("server closed the connection unexpectedly"))

    monkeypatch.setattr(RDBStorage, "record_heartbeat", server_away)
    with pytest.warns(UserWarning, match=r"heartbeat of trial \d+ not recorded \(OperationalError: .*server closed"):
        storage.record_heartbeat(trial._trial_id)
    monkeypatch.undo()
    storage.record_heartbeat(trial._trial_id)  # back: it beats again
    assert study.trials[0].state == TrialState.RUNNING
