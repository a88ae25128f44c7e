"""
README's animation: the shipped HalfCheetahVel agent on one held-out velocity, one trial of two episodes in
sequence, the target and the achieved velocity written on every frame (``record_trial(caption=...)``).

MuJoCo renders through OpenGL: on a headless machine without a GPU, ``MUJOCO_GL=osmesa`` (Debian: libosmesa6).

Usage:
  MUJOCO_GL=osmesa python benchmarks/agent_gif.py --task 10 --output benchmarks/results/halfcheetahvel/agent.gif
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np

from sb3_trmrl.agents import AGENTS_FOLDER, agent_folder
from sb3_trmrl.training import Run
from sb3_trmrl.video import record_trial

ENV_ID = "TrMRL-HalfCheetahVel-v0"
#: steps of one HalfCheetahVel episode
EPISODE_STEPS = 200


#: (trial step, forward velocity) of every filmed frame, for the summary the script prints
VELOCITIES: list[tuple[int, float]] = []


def velocity_caption(env: gym.Env, step: int) -> str:
    """The target velocity, the cheetah's forward velocity now, and where in the trial the frame is."""
    cheetah = env.unwrapped
    target, velocity = cheetah._goal_velocity, float(cheetah.data.qvel[0])  # type: ignore[attr-defined]
    VELOCITIES.append((step, velocity))
    episode, t = divmod(step, EPISODE_STEPS)
    return f"target {target:.2f} m/s   velocity {velocity:+.2f} m/s\nepisode {episode + 1} of 2, step {t + 1}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", type=int, default=10, help="which of the 20 held-out tasks (default 10: v* = 1.575)")
    parser.add_argument("--output", type=Path, required=True, help="a .gif")
    parser.add_argument("--scale", type=float, default=0.45, help="frame size, a fraction of MuJoCo's 480 x 480")
    parser.add_argument(
        "--fps", type=int, default=60, help="frames per second: above 50 a GIF keeps every other step (60: 3x real time)"
    )
    args = parser.parse_args()
    path = agent_folder(ENV_ID, AGENTS_FOLDER) / f"{ENV_ID}.zip"
    run = Run.of_model(path)
    assert run is not None, f"{path} is not a shipped agent"
    spec = run.meta_test_spec(path, n_episodes=2)
    spec = spec.replace(env_kwargs={**spec.env_kwargs, "camera_name": "track"})  # the model's camera that follows the torso
    summary = record_trial(
        run.load_model(path, "cpu"),
        spec,
        args.output,
        task=args.task,
        caption=velocity_caption,
        scale=args.scale,
        fps=args.fps,
    )
    print(summary, f"{args.output.stat().st_size / 1e6:.2f} MB")
    for episode in range(2):
        filmed = [(step % EPISODE_STEPS, v) for step, v in VELOCITIES if step // EPISODE_STEPS == episode]
        first = next((t + 1 for t, v in filmed if v >= 1.0), None)
        settled = [v for t, v in filmed if t >= 20]
        print(
            f"episode {episode + 1}: first filmed step at >= 1.0 m/s: {first}; velocity over steps 21-200: "
            f"{min(settled):.2f} to {max(settled):.2f} m/s (5th-95th percentile "
            f"{np.percentile(settled, 5):.2f} to {np.percentile(settled, 95):.2f}), mean {np.mean(settled):.2f}"
        )


if __name__ == "__main__":
    main()
