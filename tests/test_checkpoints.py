"""Crash-safe checkpoints: files appear only when complete, resume takes the newest checkpoint that loads."""

from __future__ import annotations

import pickle

import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

from sb3_trmrl.checkpoints import (
    checkpoint_problem,
    find_checkpoints,
    latest_loadable_checkpoint,
    save_model_atomically,
    save_normalization_atomically,
    write_atomically,
)

ENV_ID = "TrMRL-PointGoal-v0"
TINY = {"preset": "cpu", "n_layers": 1, "d_model": 16, "n_heads": 2}


@pytest.fixture(scope="module")
def model() -> PPO:
    return PPO("TrMRLPolicy", make_vec_env(ENV_ID, n_envs=1), n_steps=40, batch_size=40, n_epochs=1, policy_kwargs=TINY)


def test_a_failed_write_leaves_nothing_visible(tmp_path):
    def crash(file):
        file.write(b"half")
        raise KeyboardInterrupt  # a kill in the middle of the write

    with pytest.raises(KeyboardInterrupt):
        write_atomically(tmp_path / "model.zip", crash)
    assert list(tmp_path.iterdir()) == []  # neither the file nor its temporary
    write_atomically(tmp_path / "model.zip", lambda file: file.write(b"whole"))
    assert (tmp_path / "model.zip").read_bytes() == b"whole"


def _checkpoint(model: PPO, folder, steps: int, stats: VecNormalize | None = None) -> None:
    if stats is not None:
        save_normalization_atomically(stats, folder / f"rl_model_vecnormalize_{steps}_steps.pkl")
    save_model_atomically(model, folder / f"rl_model_{steps}_steps.zip")


def test_newest_checkpoint_that_loads(tmp_path, model):
    for steps in (40, 80):
        _checkpoint(model, tmp_path, steps)
    whole = (tmp_path / "rl_model_80_steps.zip").read_bytes()
    (tmp_path / "rl_model_120_steps.zip").write_bytes(whole[: len(whole) // 2])  # half-written, as by an in-place save
    (tmp_path / "rl_model_160_steps.zip").write_bytes(b"")  # empty
    assert [c.steps for c in find_checkpoints(tmp_path)] == [160, 120, 80, 40]
    with pytest.warns(UserWarning) as warnings:
        found = latest_loadable_checkpoint(tmp_path, normalizes=False)
    assert found is not None and found.steps == 80
    messages = [str(w.message) for w in warnings]
    assert any("rl_model_160_steps.zip" in m and "not a complete zip" in m for m in messages)
    assert any("rl_model_120_steps.zip" in m for m in messages)
    PPO.load(found.model_path)  # what it returns loads


def test_normalising_run_without_stats_is_refused(tmp_path, model):
    stats = VecNormalize(make_vec_env(ENV_ID, n_envs=1), norm_obs_keys=["transitions"])
    _checkpoint(model, tmp_path, 40, stats)
    _checkpoint(model, tmp_path, 80)  # its stats are missing
    with pytest.raises(ValueError, match=r"rl_model_vecnormalize_80_steps\.pkl is missing.*Delete rl_model_80_steps\.zip"):
        latest_loadable_checkpoint(tmp_path, normalizes=True)
    (tmp_path / "rl_model_80_steps.zip").unlink()
    found = latest_loadable_checkpoint(tmp_path, normalizes=True)
    assert found is not None and found.steps == 40 and found.stats_path is not None


def test_broken_stats_are_a_problem(tmp_path, model):
    _checkpoint(model, tmp_path, 40)
    (tmp_path / "rl_model_vecnormalize_40_steps.pkl").write_bytes(pickle.dumps({"not": "stats"})[:5])
    (checkpoint,) = find_checkpoints(tmp_path)
    assert "do not load" in checkpoint_problem(checkpoint)
    (tmp_path / "rl_model_vecnormalize_40_steps.pkl").write_bytes(pickle.dumps({"not": "stats"}))
    assert "not VecNormalize" in checkpoint_problem(checkpoint)
