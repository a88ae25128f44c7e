"""A task family of your own, meta-learned by TrMRL: find a hidden target on a line.

A point starts at 0 and moves by at most 0.2 per step; the target t ~ U[-1, 1] is hidden, the reward is -|x - t|.
A memoryless policy cannot know where to go: the best it can do is stay at 0, E|t| = 0.5 per step, -5.0 per episode.
TrMRL reads the rewards in its window and homes in: -2.53 to -2.16 per episode on the 10 held-out targets (seed 0,
two 2-core machines: float rounding differs across CPUs).

    python examples/hidden_target.py           # 100k steps, 164 s on a 2-core CPU
"""

from __future__ import annotations

import sys
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env

import sb3_trmrl


class HiddenTargetEnv(gym.Env):
    """The meta-task env: a ``task_sampler`` (train tasks drawn, 10 held-out test tasks) and ``set_task``."""

    def __init__(self) -> None:
        self.task_sampler = sb3_trmrl.ContinuousTaskSampler("target", -1.0, 1.0, n_test_tasks=10)
        self.observation_space = spaces.Box(-2.0, 2.0, shape=(1,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.target, self.x = 0.0, 0.0

    def set_task(self, task: float) -> None:
        self.target = float(task)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.x = 0.0
        return np.array([self.x], dtype=np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        self.x = float(np.clip(self.x + 0.2 * np.clip(action[0], -1, 1), -2, 2))
        return np.array([self.x], dtype=np.float32), -abs(self.x - self.target), False, False, {}


# trials of 2 episodes x 10 steps, a window of the last 10 transitions
sb3_trmrl.register_meta_task("HiddenTarget-v0", HiddenTargetEnv, episodes_per_trial=2, episode_length=10, n_transitions=10)


def main(timesteps: int = 100_000) -> sb3_trmrl.MetaEvalResult:
    """Train TrMRL on the family and meta-test it on its held-out targets."""
    model = PPO(
        "TrMRLPolicy",
        make_vec_env("HiddenTarget-v0", n_envs=8, seed=0),
        n_steps=40,
        batch_size=160,
        learning_rate=3e-4,
        gamma=0.9,
        policy_kwargs=dict(preset="cpu", init_std=0.5, value_function="shared"),
        seed=0,
    )
    model.learn(timesteps)
    result = sb3_trmrl.evaluate_meta(model, "HiddenTarget-v0", n_tasks=10, n_episodes=2)
    print(result.table())
    return result


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 100_000)
