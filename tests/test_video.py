"""record_trial: a video of one meta-test trial that plays exactly what evaluate_meta scores."""

from __future__ import annotations

import imageio.v2 as imageio
import numpy as np
import pytest
from stable_baselines3 import PPO

from sb3_trmrl.evaluation import evaluate_meta
from sb3_trmrl.video import record_trial

ENV_ID = "TrMRL-PointGoal-v0"
SMALL = {"preset": "cpu", "d_model": 16, "n_heads": 2, "n_layers": 1, "dim_feedforward": 32}


@pytest.fixture(scope="module")
def model() -> PPO:
    return PPO("TrMRLPolicy", ENV_ID, n_steps=40, batch_size=40, n_epochs=1, seed=0, policy_kwargs=SMALL)


@pytest.mark.parametrize(("suffix", "task"), [(".gif", 0), (".mp4", 3)])
def test_video_plays_the_evaluated_trial(model, tmp_path, suffix, task):
    # The task-th of evaluate_meta's 4 tasks (test indices 2, 7, 12, 17), with its env seed (seed + task).
    scored = evaluate_meta(model, ENV_ID, n_tasks=4, n_episodes=2, seed=5).per_task[task]
    summary = record_trial(model, ENV_ID, tmp_path / f"trial{suffix}", task=task, n_tasks=4, n_episodes=2, seed=5)
    assert summary["task"] == scored["task"]
    np.testing.assert_allclose(summary["episode_returns"], scored["returns"])
    assert summary["frames"] == 2 * 20  # the reset frame + every step but the trial's last
    frames = imageio.mimread(tmp_path / f"trial{suffix}")
    # A GIF merges identical consecutive frames (summing their durations); an MP4 keeps every one.
    assert len(frames) == summary["frames"] if suffix == ".mp4" else 1 < len(frames) <= summary["frames"]
    assert frames[0].shape[:2] == (96, 96)


def test_video_plays_the_evaluated_trial_with_its_sampled_actions(model, tmp_path):
    # The meta-test itself runs (all its tasks in one batch), so sampled actions are its draws too.
    scored = evaluate_meta(model, ENV_ID, n_tasks=4, n_episodes=2, deterministic=False, seed=5).per_task[2]
    summary = record_trial(model, ENV_ID, tmp_path / "trial.gif", task=2, n_tasks=4, deterministic=False, seed=5)
    np.testing.assert_allclose(summary["episode_returns"], scored["returns"])


def test_gif_frame_delay_is_one_viewers_honour(model, tmp_path):
    # At 100 fps a GIF keeps every 2nd frame, each shown 20 ms: the video's speed stays right.
    summary = record_trial(model, ENV_ID, tmp_path / "fast.gif", n_episodes=1, fps=100)
    assert summary["frames"] == 10
    assert imageio.get_reader(tmp_path / "fast.gif").get_meta_data()["duration"] == 20


def test_video_bad_input(model, tmp_path):
    with pytest.raises(ValueError, match=r"\.avi"):
        record_trial(model, ENV_ID, tmp_path / "trial.avi")
    with pytest.raises(ValueError, match="n_episodes"):
        record_trial(model, ENV_ID, tmp_path / "trial.gif", n_episodes=0)
    with pytest.raises(ValueError, match="does not match"):
        record_trial(model, ENV_ID, tmp_path / "trial.gif", env_kwargs={"n_transitions": 3})
    with pytest.raises(ValueError, match="got 4"):
        record_trial(model, ENV_ID, tmp_path / "trial.gif", task=4, n_tasks=4)
    with pytest.raises(ValueError, match="fps"):
        record_trial(model, ENV_ID, tmp_path / "trial.gif", fps=0)
    with pytest.raises(ValueError, match="seed must be an int >= 0 \\(and < 2\\*\\*32\\), got -1"):
        record_trial(model, ENV_ID, tmp_path / "trial.gif", seed=-1)


def test_an_mp4_without_ffmpeg_names_the_extra(model, tmp_path, monkeypatch):
    import importlib.util

    find_spec = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, package=None: None if name == "imageio_ffmpeg" else find_spec(name, package)
    )
    with pytest.raises(ImportError, match=r"An \.mp4 needs imageio-ffmpeg: pip install 'sb3_trmrl\[video\]'"):
        record_trial(model, ENV_ID, tmp_path / "trial.mp4")
    assert not any(tmp_path.iterdir())
    assert record_trial(model, ENV_ID, tmp_path / "trial.gif", n_episodes=1)["frames"] > 0  # a GIF needs no ffmpeg
    with pytest.raises(ValueError, match="task_index"):
        record_trial(model, ENV_ID, tmp_path / "trial.gif", env_kwargs={"task_index": 1})


def test_render_failure_names_mujoco_gl(model, tmp_path, monkeypatch):
    from sb3_trmrl.envs.toy import PointGoalEnv

    def no_context(self):
        raise RuntimeError("an OpenGL platform library has not been loaded")

    monkeypatch.setattr(PointGoalEnv, "render", no_context)
    with pytest.raises(RuntimeError, match="MUJOCO_GL"):
        record_trial(model, ENV_ID, tmp_path / "trial.gif")
    assert not (tmp_path / "trial.gif").exists()
