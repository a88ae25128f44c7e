"""A video of one meta-test trial: a trained model adapting to one held-out task over its sequential episodes."""

from __future__ import annotations

import importlib.util
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from sb3_trmrl.evaluation import envs_for_model, task_rollout, tasks_vec_env
from sb3_trmrl.meta_tests import MetaTestProtocol, MetaTestSpec
from sb3_trmrl.utils import check_positive_int

__all__ = ["VIDEO_PROTOCOL", "record_trial"]

#: what :func:`record_trial` replays on an env id: the paper's 20 tasks, 2 episodes (a short video that still shows
#: the second episode)
VIDEO_PROTOCOL = MetaTestProtocol(n_tasks=20, n_episodes=2, deterministic=True, description="a video's: 20 tasks x 2 episodes")

VIDEO_SUFFIXES = (".mp4", ".gif")
#: the shortest frame delay GIF viewers honour (browsers show shorter ones at 100 ms)
GIF_MIN_DELAY_S = 0.02


def record_trial(
    model: BaseAlgorithm,
    env_id: str | MetaTestSpec,
    output: str | os.PathLike,
    task: int = 0,
    n_tasks: int | None = None,
    n_episodes: int | None = None,
    split: str | None = None,
    deterministic: bool | None = None,
    seed: int | None = None,
    env_kwargs: dict[str, Any] | None = None,
    normalization: VecNormalize | str | None = None,
    wrapper_class: Callable[[gym.Env], gym.Env] | None = None,
    fps: int | None = None,
    caption: Callable[[gym.Env, int], str] | None = None,
    scale: float = 1.0,
) -> dict[str, Any]:
    """
    Render the trial that :func:`sb3_trmrl.evaluate_meta` plays as its ``task``-th of ``n_tasks`` tasks to a video:
    the meta-test itself runs (all ``n_tasks`` envs side by side, the same seeds, the same action draws), and the
    ``task``-th env is filmed, so the returns are that task's in ``evaluate_meta(model, spec)``, stochastic actions
    included. (A trial played alone would differ on chaotic dynamics: the policy's outputs for a batch of one and a
    batch of 20 differ by float rounding, ~4e-7 on the HalfCheetahVel agent, which MuJoCo amplifies over a trial.)
    The meta-test settings work as in :func:`~sb3_trmrl.evaluation.evaluate_meta`: a spec, or an id under
    :data:`VIDEO_PROTOCOL`, changed by the keywords given.

    MuJoCo and MetaWorld envs render through MuJoCo's OpenGL: set ``MUJOCO_GL`` (``egl`` on a GPU machine,
    ``osmesa`` for software rendering) on a headless machine.

    :param model: a trained model (as for :func:`sb3_trmrl.evaluate_meta`)
    :param env_id: a ``TrMRL-*`` id, or the meta-test's spec
    :param output: ``.mp4`` or ``.gif`` (both need the ``video`` extra, part of ``mujoco`` and ``metaworld``)
    :param task: which of the evaluation's tasks, in ``[0, n_tasks)``
    :param n_tasks: the number of tasks of the evaluation it replays (they are spread over the split's list; 20)
    :param n_episodes: episodes in the trial (2)
    :param split: ``"test"`` (held-out tasks, the default) or ``"train"``
    :param deterministic: use the mean action (True)
    :param seed: the evaluation's seed (0)
    :param env_kwargs: extra env kwargs (e.g. ``{"velocity_range": (3, 4)}``)
    :param normalization: the training ``VecNormalize`` (or the path of its stats), if the model used one
    :param wrapper_class: the observation wrapper the model was trained with (baselines), or None
    :param fps: frames per second (default: the env's ``render_fps``; a GIF keeps every k-th frame when its
        delay would be under 20 ms)
    :param caption: ``caption(env, step)`` -> a text written on the frame of the trial's step ``step`` (e.g. the
        target and the achieved velocity, from ``env.unwrapped``; ``env`` is the filmed task's env as the meta-test
        builds it, ``wrapper_class`` included), or None
    :param scale: the frames' size, a fraction of the rendered size (a GIF for a web page: 0.5)
    :return: ``{"output", "task", "episode_returns", "episode_successes", "frames"}`` (frames written)
    """
    try:
        import imageio.v2 as imageio
    except ImportError as error:
        raise ImportError("Videos need imageio: pip install 'sb3_trmrl[video]'") from error

    spec = MetaTestSpec.of(
        env_id,
        default_protocol=VIDEO_PROTOCOL,
        n_tasks=n_tasks,
        n_episodes=n_episodes,
        deterministic=deterministic,
        split=split,
        seed=seed,
        env_kwargs=env_kwargs,
        normalization=normalization,
        wrapper_class=wrapper_class,
    )
    if "render_mode" in spec.env_kwargs:
        raise ValueError(
            f"record_trial sets 'render_mode' itself; got env_kwargs['render_mode']={spec.env_kwargs['render_mode']!r}"
        )
    if not isinstance(task, int | np.integer) or not 0 <= task < spec.n_tasks:
        raise ValueError(f"task must be an int in [0, {spec.n_tasks}) (n_tasks={spec.n_tasks}), got {task!r}")
    if fps is not None:
        check_positive_int("fps", fps)
    if not 0 < scale <= 1:
        raise ValueError(f"scale must be in (0, 1], got {scale!r}")
    path = Path(output)
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"Video output must end in one of {VIDEO_SUFFIXES}, got {str(path)!r}")
    if path.suffix.lower() == ".mp4" and importlib.util.find_spec("imageio_ffmpeg") is None:
        raise ImportError(f"An .mp4 needs imageio-ffmpeg: pip install 'sb3_trmrl[video]', or write a .gif; got {str(path)!r}")
    tasks_env = tasks_vec_env(spec.replace(env_kwargs={**spec.env_kwargs, "render_mode": "rgb_array"}))
    env: gym.Env = tasks_env.envs[task]
    vec_env: VecEnv = tasks_env
    try:
        vec_env = envs_for_model(model, tasks_env, spec.normalization, spec.described(), "Record")
        rate = fps or int(env.metadata.get("render_fps") or 30)
        stride = math.ceil(GIF_MIN_DELAY_S * rate) if path.suffix.lower() == ".gif" else 1
        path.parent.mkdir(parents=True, exist_ok=True)
        timing = {"fps": rate} if path.suffix.lower() == ".mp4" else {"duration": 1000 * stride / rate, "loop": 0}
        devices = [model.device.index or 0] if model.device.type == "cuda" else []
        with imageio.get_writer(path, **timing) as writer, th.random.fork_rng(devices=devices):  # type: ignore[arg-type]
            th.manual_seed(spec.seed)
            summary = _play(model, vec_env, env, task, writer, stride, spec, caption, scale)
    finally:
        vec_env.close()
    return {"output": str(path), **summary}


def _play(
    model: BaseAlgorithm,
    vec_env: VecEnv,
    env: gym.Env,
    task: int,
    writer: Any,
    stride: int,
    spec: MetaTestSpec,
    caption: Callable[[gym.Env, int], str] | None = None,
    scale: float = 1.0,
) -> dict[str, Any]:
    """
    Play the meta-test's trials with its own rollout (:func:`~sb3_trmrl.evaluation.task_rollout`), appending every
    ``stride``-th rendered frame of the ``task``-th env until its trial ends; the trial's last frame is lost to the
    reset.
    """
    written, filming = [0], [True]

    def render(step: int) -> None:
        if filming[0] and step % stride == 0:
            writer.append_data(_captioned(_frame(env), caption(env, step) if caption else None, scale))
            written[0] += 1

    info: dict[str, Any] = {}
    for _, _, dones, infos, active in task_rollout(model, vec_env, spec.seed, spec.deterministic, before_step=render):
        if active[task] and dones[task]:
            info, filming[0] = infos[task], False
    return {
        "task": info.get("task"),  # the trial's last step's info: its task (the VecEnv resets after it)
        "episode_returns": info.get("episode_returns"),
        "episode_successes": info.get("episode_successes"),
        "frames": written[0],
    }


def _captioned(frame: np.ndarray, text: str | None, scale: float) -> np.ndarray:
    """``frame`` resized by ``scale``, with ``text`` in its top-left corner on a dark band (Pillow, part of matplotlib)."""
    if text is None and scale == 1:
        return frame
    from PIL import Image, ImageDraw

    image = Image.fromarray(frame)
    if scale != 1:
        image = image.resize(
            (max(1, round(image.width * scale)), max(1, round(image.height * scale))), Image.Resampling.BILINEAR
        )
    if text:
        draw = ImageDraw.Draw(image)
        _, _, right, bottom = draw.multiline_textbbox((4, 4), text)
        draw.rectangle((0, 0, right + 4, bottom + 4), fill=(0, 0, 0))
        draw.multiline_text((4, 4), text, fill=(255, 255, 255))
    return np.asarray(image)


def _frame(env: gym.Env) -> np.ndarray:
    try:
        frame = env.render()
    except Exception as error:  # MuJoCo's OpenGL context: the usual failure on a headless machine
        gl = os.environ.get("MUJOCO_GL")
        raise RuntimeError(
            f"Rendering {env.spec.id if env.spec else env!r} failed with MUJOCO_GL={gl!r}: {error}. On a headless "
            "machine set MUJOCO_GL=egl (GPU) or MUJOCO_GL=osmesa (software, needs the OSMesa library)."
        ) from error
    if not isinstance(frame, np.ndarray):
        raise RuntimeError(f"{env.spec.id if env.spec else env!r} rendered {type(frame).__name__}, not an RGB array")
    return frame
