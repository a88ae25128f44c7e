"""A video of one meta-test trial: a trained model adapting to one held-out task over its sequential episodes."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecNormalize

from sb3_trmrl.envs.tasks import check_positive_int
from sb3_trmrl.evaluation import _frozen_normalization, check_env_id

__all__ = ["record_trial"]

VIDEO_SUFFIXES = (".mp4", ".gif")


def record_trial(
    model: BaseAlgorithm,
    env_id: str,
    output: str | os.PathLike,
    task_index: int = 0,
    n_episodes: int = 2,
    split: str = "test",
    deterministic: bool = True,
    seed: int = 0,
    env_kwargs: dict[str, Any] | None = None,
    normalization: VecNormalize | str | None = None,
    wrapper_class: Callable[[gym.Env], gym.Env] | None = None,
    fps: int | None = None,
) -> dict[str, Any]:
    """
    Render one trial (``n_episodes`` sequential episodes of the ``task_index``-th task of ``split``) to a video,
    with the meta-test's settings (frozen parameters, frozen normalisation, memory reset only where the env resets it).

    MuJoCo and MetaWorld envs render through MuJoCo's OpenGL: set ``MUJOCO_GL`` (``egl`` on a GPU machine,
    ``osmesa`` for software rendering) on a headless machine.

    :param model: a trained model (as for :func:`sb3_trmrl.evaluate_meta`)
    :param env_id: a ``TrMRL-*`` id
    :param output: ``.mp4`` (needs ``imageio-ffmpeg``, installed with the ``zoo`` extra) or ``.gif``
    :param task_index: which task of the split
    :param n_episodes: episodes in the trial
    :param split: ``"test"`` (held-out tasks) or ``"train"``
    :param deterministic: use the mean action
    :param seed: env seed
    :param env_kwargs: extra env kwargs (e.g. ``{"velocity_range": (3, 4)}``)
    :param normalization: the training ``VecNormalize`` (or the path of its stats), if the model used one
    :param wrapper_class: the observation wrapper the model was trained with (baselines), or None
    :param fps: frames per second (default: the env's ``render_fps``)
    :return: ``{"output", "task", "episode_returns", "episode_successes", "frames"}``
    """
    import imageio.v2 as imageio

    check_env_id(env_id)
    check_positive_int("n_episodes", n_episodes)
    path = Path(output)
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"Video output must end in one of {VIDEO_SUFFIXES}, got {str(path)!r}")
    kwargs = {**(env_kwargs or {}), "split": split, "task_index": task_index, "episodes_per_trial": n_episodes}
    env: gym.Env = gym.make(env_id, render_mode="rgb_array", **kwargs)
    if wrapper_class is not None:
        env = wrapper_class(env)
    vec_env: VecEnv = DummyVecEnv([lambda: env])
    if normalization is not None:
        vec_env = _frozen_normalization(normalization, vec_env)
    if vec_env.observation_space != model.observation_space:
        vec_env.close()
        raise ValueError(
            f"The model's observation space {model.observation_space!r} does not match {env_id!r}: "
            f"{vec_env.observation_space!r}. Record with the env (and kwargs) it was trained on."
        )
    vec_env.seed(seed)
    obs = vec_env.reset()
    task = vec_env.reset_infos[0].get("task")
    frames = [_frame(env)]
    state, episode_start, done = None, np.ones(1, dtype=bool), False
    info: dict[str, Any] = {}
    while not done:
        action, state = model.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)  # type: ignore[arg-type]
        obs, _, dones, infos = vec_env.step(action)
        done, info, episode_start = bool(dones[0]), infos[0], dones
        if not done:  # at the trial's end the VecEnv has already reset the env
            frames.append(_frame(env))
    vec_env.close()
    path.parent.mkdir(parents=True, exist_ok=True)
    rate = fps or int(env.metadata.get("render_fps") or 30)
    timing = {"fps": rate} if path.suffix.lower() == ".mp4" else {"duration": 1000 / rate, "loop": 0}
    try:
        imageio.mimsave(path, frames, **timing)  # type: ignore[arg-type]
    except (ImportError, ValueError) as error:
        raise RuntimeError(f"Could not write {str(path)!r} ({error}); .mp4 needs imageio-ffmpeg, .gif does not") from error
    return {
        "output": str(path),
        "task": task,
        "episode_returns": info.get("episode_returns"),
        "episode_successes": info.get("episode_successes"),
        "frames": len(frames),
    }


def _frame(env: gym.Env) -> np.ndarray:
    frame = env.render()
    if not isinstance(frame, np.ndarray):
        raise RuntimeError(f"{env.spec.id if env.spec else env!r} rendered {type(frame).__name__}, not an RGB array")
    return frame
