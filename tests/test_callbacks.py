"""The training callbacks: the meta-evaluation during training (log, best model, resume, ties), the progress lines."""

from __future__ import annotations

import json

import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import VecNormalize

from sb3_trmrl.callbacks import CheckpointAfterUpdateCallback, MetaEvalCallback, ProgressLineCallback
from sb3_trmrl.evaluation import MetaEvalResult, meta_eval_rank

ENV_ID = "TrMRL-PointGoal-v0"


def test_callback_logs_and_keeps_best(tmp_path, small_policy):
    venv = VecNormalize(make_vec_env(ENV_ID, n_envs=2, seed=0), norm_obs_keys=["transitions"], norm_reward=False)
    model = PPO("TrMRLPolicy", venv, n_steps=40, batch_size=40, n_epochs=1, seed=0, policy_kwargs=small_policy)
    callback = MetaEvalCallback(
        ENV_ID, eval_freq=40, n_tasks=2, n_episodes=2, best_model_save_path=str(tmp_path), log_path=str(tmp_path / "log.jsonl")
    )
    model.set_logger(configure(str(tmp_path / "logs"), ["csv"]))
    model.learn(160, callback=callback)
    records = [json.loads(line) for line in open(tmp_path / "log.jsonl")]
    assert [r["timesteps"] for r in records] == [80, 160]
    assert (tmp_path / "best_model.zip").exists() and (tmp_path / "best_model_vecnormalize.pkl").exists()
    header = open(tmp_path / "logs" / "progress.csv").readline().strip().split(",")
    assert {"meta_test/return_ep1", "meta_test/return_ep2"} <= set(header)
    resumed = MetaEvalCallback(ENV_ID, log_path=str(tmp_path / "log.jsonl"))
    assert resumed.best_score == max(r["score"] for r in records)
    assert resumed.best_rank == max(meta_eval_rank(r) for r in records)


def test_callback_keeps_its_schedule_across_a_resume(tmp_path, small_policy):
    model = PPO(
        "TrMRLPolicy",
        make_vec_env(ENV_ID, n_envs=2, seed=0),
        n_steps=40,
        batch_size=40,
        n_epochs=1,
        policy_kwargs=small_policy,
    )
    log = str(tmp_path / "log.jsonl")
    model.learn(160, callback=MetaEvalCallback(ENV_ID, eval_freq=60, n_tasks=1, n_episodes=1, log_path=log))
    # a second learn call goes on from step 160, as a resumed run does: evaluations stay at multiples of 120 steps
    resumed = MetaEvalCallback(ENV_ID, eval_freq=60, n_tasks=1, n_episodes=1, log_path=log)
    model.learn(160, callback=resumed, reset_num_timesteps=False)
    assert [json.loads(line)["timesteps"] for line in open(log)] == [120, 240]


def test_callback_breaks_success_ties_by_return(small_model, tmp_path, monkeypatch):
    model = small_model
    """Equal success (MetaWorld saturates): the higher mean return is kept; an equal rank keeps the first."""
    import sb3_trmrl.callbacks as callbacks_module

    outcomes = iter([(0.5, 10.0), (0.5, 20.0), (0.5, 15.0), (0.5, 20.0), (0.25, 99.0)])  # (success, return)

    def evaluate_meta(*args, **kwargs):
        success, value = next(outcomes)
        return MetaEvalResult(ENV_ID, "train", 1, 2, [value] * 2, [0.0] * 2, [success] * 2, [0.0] * 2, [], [])

    saved: list[int] = []
    monkeypatch.setattr(callbacks_module, "evaluate_meta", evaluate_meta)
    monkeypatch.setattr(model, "save", lambda path: saved.append(model.num_timesteps))
    monkeypatch.setattr(model, "num_timesteps", 0)  # restored after the test (the model is shared)
    monkeypatch.setattr(model, "_logger", configure(str(tmp_path / "logs"), ["csv"]), raising=False)
    callback = MetaEvalCallback(ENV_ID, best_model_save_path=str(tmp_path), log_path=str(tmp_path / "log.jsonl"))
    callback.init_callback(model)
    for step in range(5):
        model.num_timesteps = step
        callback.evaluate()
    assert saved == [0, 1] and callback.best_rank == (0.5, 20.0) and callback.best_score == 0.5
    assert MetaEvalCallback(ENV_ID, log_path=str(tmp_path / "log.jsonl")).best_rank == (0.5, 20.0)


def test_progress_lines_follow_the_updates_and_keep_their_schedule_across_a_resume(capsys, small_policy):
    venv = make_vec_env(ENV_ID, n_envs=2, seed=0)
    model = PPO("TrMRLPolicy", venv, n_steps=40, batch_size=40, n_epochs=1, policy_kwargs=small_policy)
    model.learn(320, callback=ProgressLineCallback(every=100, total=800, prefix="run: "))
    lines = capsys.readouterr().out.splitlines()
    # an update every 80 steps: the first at or past each multiple of 100, and the end of training
    assert [line.split(" of ")[0] for line in lines] == ["run: 160", "run: 240", "run: 320"]
    assert lines[-1].startswith("run: 320 of 800 env steps (40 %), ") and " steps/s, " in lines[-1]
    mean_return = np.mean([info["r"] for info in model.ep_info_buffer])  # PointGoal's trials end within 160 steps
    assert all("rollout/ep_rew_mean" in line for line in lines) and lines[-1].endswith(f"ep_rew_mean {mean_return:.1f}")
    # a second learn call goes on from step 320, as a resumed run does: the multiples of 100 from step 0 (400, 500,
    # 600), not from the call's start (420, 520, 620, which would print 480 instead of 400)
    model.learn(320, callback=ProgressLineCallback(every=100, total=800), reset_num_timesteps=False)
    assert [line.split(" of ")[0] for line in capsys.readouterr().out.splitlines()] == ["400", "560", "640"]


def test_a_progress_line_counts_only_the_steps_updated_on_when_a_time_limit_stops(tmp_path, capsys, small_policy):
    venv = make_vec_env(ENV_ID, n_envs=2, seed=0)
    model = PPO("TrMRLPolicy", venv, n_steps=40, batch_size=40, n_epochs=1, policy_kwargs=small_policy)
    checkpoints = CheckpointAfterUpdateCallback(40, tmp_path, max_time_s=0)  # stops after the first update
    model.learn(800, callback=[checkpoints, ProgressLineCallback(every=1000, total=800)])
    assert checkpoints.stopped_at == 80 and model.num_timesteps == 82  # the cut rollout's first step is counted
    assert [line.split(" of ")[0] for line in capsys.readouterr().out.splitlines()] == ["80"]


def test_meta_eval_callback_refuses_a_bad_seed_or_env_kwargs_when_built():
    with pytest.raises(ValueError, match="seed must be an int >= 0 \\(and < 2\\*\\*32\\), got -1"):
        MetaEvalCallback(ENV_ID, seed=-1)
    with pytest.raises(TypeError, match=r"env_kwargs must be a dict, got \[1, 2\]"):
        MetaEvalCallback(ENV_ID, env_kwargs=[1, 2])  # type: ignore[arg-type]


def test_progress_lines_refuse_a_bad_interval():
    with pytest.raises(ValueError, match="every must be"):
        ProgressLineCallback(every=0, total=10)
