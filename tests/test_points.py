"""Points: run folders named by their effective settings, and the one way to train them."""

from __future__ import annotations

import threading
import time

import pytest

from sb3_trmrl import points
from sb3_trmrl.points import Point, effective_settings, train_point
from sb3_trmrl.run_folders import RunFolder
from sb3_trmrl.training import train

ENV_ID = "TrMRL-PointGoal-v0"
#: two updates of two envs: a point that trains in a second or two
TINY = {"n_envs": 2, "n_steps": 40, "batch_size": 40, "n_epochs": 1}


def test_a_points_folder_is_named_by_its_effective_settings(tmp_path):
    base = Point(ENV_ID, budget=160, params=TINY)
    assert base.folder(tmp_path).path.parent == tmp_path / "trmrl"
    assert base.folder(tmp_path).path.name == f"{ENV_ID}_0_{base.digest()}"
    # the base's own head count and window, given explicitly, are the base: one run, one folder
    n_heads = base.settings()["hyperparams"]["policy_kwargs"]["n_heads"]
    window = base.settings()["hyperparams"]["env_kwargs"]["n_transitions"]
    same = [
        Point(ENV_ID, budget=160, params=TINY, policy_kwargs={"n_heads": n_heads}),
        Point(ENV_ID, budget=160, params=TINY, env_kwargs={"n_transitions": window}),
    ]
    assert {point.digest() for point in same} == {base.digest()}
    others = [
        Point(ENV_ID, budget=320, params=TINY),
        Point(ENV_ID, seed=1, budget=160, params=TINY),
        Point(ENV_ID, budget=160, params={**TINY, "gamma": 0.5}),
        Point(ENV_ID, budget=160, params=TINY, policy_kwargs={"n_heads": 1}),
        Point(ENV_ID, "mlp", budget=160, params=TINY),
    ]
    assert len({point.digest() for point in [base, *others]}) == 6


def test_train_point_trains_once_and_its_run_holds_its_digest(tmp_path, capsys):
    point = Point(ENV_ID, budget=160, params=TINY)
    folder = train_point(point, tmp_path, verbose=0, progress_bar=False)
    assert folder.is_finished(160) and folder.config()["point"] == point.digest()
    assert points._digest(effective_settings(folder.config())) == point.digest(), "config.yml says what the digest names"
    before = folder.model_path.stat().st_mtime_ns
    assert train_point(point, tmp_path, verbose=0, progress_bar=False) == folder
    assert folder.model_path.stat().st_mtime_ns == before, "a finished point is not trained again"


def test_a_folder_of_the_former_layout_is_used_where_it_is(tmp_path):
    train(ENV_ID, seed=0, n_timesteps=160, log_folder=tmp_path, overrides=TINY, verbose=0, progress_bar=False)
    former = tmp_path / "trmrl" / f"{ENV_ID}_0"
    assert Point(ENV_ID, budget=160, params=TINY).folder(tmp_path) == RunFolder(former)
    other = Point(ENV_ID, budget=160, params={**TINY, "gamma": 0.5}).folder(tmp_path)
    assert other.path.name.startswith(f"{ENV_ID}_0_"), "other settings: a folder of their own"
    assert former.exists(), "nothing is moved"


def test_train_point_waits_while_a_live_process_holds_the_folder(tmp_path, monkeypatch):
    monkeypatch.setattr(points, "LOCK_POLL_SECONDS", 0.05)
    point = Point(ENV_ID, budget=160, params=TINY)
    lock = point.folder(tmp_path).lock()
    assert lock.try_acquire()
    said: list[str] = []
    threading.Timer(0.5, lock.release).start()
    started = time.monotonic()
    folder = train_point(point, tmp_path, say=said.append, verbose=0, progress_bar=False)
    assert folder.is_finished(160) and time.monotonic() - started >= 0.5
    assert len(said) == 1 and "is in use by a live process" in said[0] and "waiting for it" in said[0]


def test_a_run_folder_knows_its_state(tmp_path):
    run = RunFolder(tmp_path / "run")
    assert not run.is_finished() and run.meta_test() is None and run.checkpoints() == [] and run.config() == {}
    assert run.model_steps() is None and not run.holds_results()
    assert RunFolder.latest(tmp_path / "run") == run
    with pytest.raises(ValueError):
        (tmp_path / "run").mkdir()
        run.config_path.write_text("[1, 2]")
        run.config()
