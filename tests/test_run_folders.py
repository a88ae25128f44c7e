"""Run folders: claimed atomically, by one live process at a time, released however the process ends."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest

from sb3_trmrl.run_folders import LOCK_FILE, RunFolderLock, claim_new_run_folder, numbered_run_folders, read_run_config

HOLD = """
import sys, time
from sb3_trmrl.run_folders import RunFolderLock
lock = RunFolderLock(sys.argv[1]).acquire()  # kept: a collected lock is released
print("held", flush=True)
time.sleep(60)
"""


def _holder(folder) -> subprocess.Popen:
    process = subprocess.Popen([sys.executable, "-c", HOLD, str(folder)], stdout=subprocess.PIPE, text=True)
    assert process.stdout is not None and process.stdout.readline().strip() == "held"
    return process


def test_a_live_holder_excludes_others_and_a_kill_releases(tmp_path):
    folder = tmp_path / "run"
    process = _holder(folder)
    try:
        lock = RunFolderLock(folder)
        assert not lock.try_acquire()
        with pytest.raises(BlockingIOError, match=rf"in use by a live process \(host .*, pid {process.pid}\)"):
            lock.acquire()
        # a second claim goes to the next folder
        claimed = claim_new_run_folder(folder, holds_results=lambda f: False)
        assert claimed.folder.name == "run_2"
        claimed.release()
    finally:
        os.kill(process.pid, signal.SIGKILL)
        process.wait()
    with RunFolderLock(folder) as lock:  # kill -9 released it
        assert lock.held and (folder / LOCK_FILE).exists()


def test_claim_skips_folders_with_results(tmp_path):
    base = tmp_path / "run"
    (tmp_path / "run").mkdir()
    (tmp_path / "run_2").mkdir()
    lock = claim_new_run_folder(base, holds_results=lambda f: f.name == "run")
    assert lock.folder.name == "run_2"
    other = claim_new_run_folder(base, holds_results=lambda f: f.name == "run")
    assert other.folder.name == "run_3"  # run_2 is held by this process's first claim
    lock.release()
    other.release()
    assert [f.name for f in numbered_run_folders(base)] == ["run", "run_2", "run_3"]


def test_two_processes_started_together_get_two_folders(tmp_path):
    script = (
        "import sys, time\nfrom sb3_trmrl.run_folders import claim_new_run_folder\n"
        "lock = claim_new_run_folder(sys.argv[1], holds_results=lambda f: False)\n"
        "print(lock.folder.name, flush=True)\ntime.sleep(3)\n"
    )
    processes = [subprocess.Popen([sys.executable, "-c", script, str(tmp_path / "run")], stdout=subprocess.PIPE, text=True)]
    processes.append(
        subprocess.Popen([sys.executable, "-c", script, str(tmp_path / "run")], stdout=subprocess.PIPE, text=True)
    )
    names = sorted(p.communicate(timeout=60)[0].strip() for p in processes)
    assert names == ["run", "run_2"]


def test_read_run_config(tmp_path):
    assert read_run_config(tmp_path) == {}  # no config.yml: no run
    (tmp_path / "config.yml").write_text("")
    assert read_run_config(tmp_path) == {}
    (tmp_path / "config.yml").write_text("env_id: TrMRL-PointGoal-v0\nseed: 3\n")
    assert read_run_config(tmp_path) == {"env_id": "TrMRL-PointGoal-v0", "seed": 3}
    (tmp_path / "config.yml").write_text("- a list\n")
    with pytest.raises(ValueError, match=r"config.yml holds a list, not the mapping of a run's settings"):
        read_run_config(tmp_path)


def test_a_lock_whose_holder_record_cannot_be_written_is_given_back(tmp_path, monkeypatch):
    """A full disk: taking the lock fails with the disk's error, and leaves no lock behind that nobody can release."""
    import sb3_trmrl.run_folders as run_folders

    def disk_full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(run_folders.json, "dump", disk_full)
    with pytest.raises(OSError, match="No space left"):
        RunFolderLock(tmp_path / "run").try_acquire()
    monkeypatch.undo()
    assert RunFolderLock(tmp_path / "run").try_acquire()


def test_saved_model_steps_reads_what_sb3_saved(tmp_path):
    from stable_baselines3 import PPO

    from sb3_trmrl.run_folders import RunFolder, saved_model_steps

    model = PPO("MlpPolicy", "CartPole-v1", n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(128)
    model.save(tmp_path / "model.zip")
    assert saved_model_steps(tmp_path / "model.zip") == model.num_timesteps == 128
    assert RunFolder(tmp_path).model_steps() == 128
    assert RunFolder(tmp_path / "empty").model_steps() is None
