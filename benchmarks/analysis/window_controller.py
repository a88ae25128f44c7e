"""Is ML1-Reach solvable from TrMRL's 5-transition window? A hand-written controller that reads only that window.

The controller sees exactly the policy's observation (the last N tokens ``[s_t, a_{t-1}, r_{t-1}, done]`` of
the current episode, no goal): it fits ``r ≈ c + g · hand_position`` by least squares over the window's
tokens that carry a reward (the reward of a step belongs to the hand position it produced; an episode's
first token holds a placeholder 0) and moves the hand along ``g``; optional uniform noise (``--noise``) makes
the window's positions span 3-D. Without it, the fit is a minimum-norm one along the recent path. It runs through
``evaluate_meta`` (same held-out goals, seeds and metrics as the trained models) with ``deterministic=True``;
its noise comes from its own seeded generator, so the numbers repeat.

Usage:
  python benchmarks/analysis/window_controller.py --output benchmarks/results/ml1_reach.window_controller.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th

import sb3_trmrl  # noqa: F401  (registers the env ids)
from sb3_trmrl.evaluation import evaluate_meta
from sb3_trmrl.layout import MASK_KEY, TRANSITIONS_KEY, TransitionLayout

ENV_ID = "TrMRL-ML1-Reach-v0"
HAND = slice(0, 3)  # MetaWorld v3 observations start with the hand (end-effector) position


class WindowGradientController:
    """
    Reward-gradient ascent on the window: the duck-typed ``predict`` of an SB3 model, for ``evaluate_meta``.

    :param observation_space: the window observation space of the env
    :param layout: the token layout (where the reward sits)
    :param noise: weight of the uniform exploration noise in each action (0: pure gradient, 1: pure noise)
    :param seed: seed of the noise
    """

    device = th.device("cpu")

    def __init__(self, observation_space: gym.spaces.Dict, layout: TransitionLayout, noise: float, seed: int = 0) -> None:
        self.observation_space = observation_space
        self.layout = layout
        self.noise = noise
        self.rng = np.random.default_rng(seed)

    def _direction(self, tokens: np.ndarray, mask: np.ndarray) -> np.ndarray:
        # an episode's first token is [s_0, 0, 0, 0]; every real step has a nonzero action or reward (Reach's is > 0)
        first = (tokens[:, self.layout.action] == 0).all(axis=1) & (tokens[:, self.layout.reward] == 0)
        valid = tokens[(mask > 0.5) & ~first]
        if len(valid) < 4:  # 3-D gradient + intercept: move towards the goal region (+y) until the window can fit it
            return np.array([0.0, 1.0, 0.0])
        design = np.c_[np.ones(len(valid)), valid[:, HAND]]
        coef, *_ = np.linalg.lstsq(design, valid[:, self.layout.reward], rcond=None)
        gradient = coef[1:]
        return gradient / (np.linalg.norm(gradient) + 1e-8)

    def predict(
        self, obs: dict[str, np.ndarray], state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        """
        :param obs: a batch of window observations
        :param state: unused (no recurrent state)
        :param episode_start: unused
        :param deterministic: unused: the noise is part of the controller, drawn from its own seeded generator
        :return: one action per env (gripper 0) and no recurrent state
        """
        actions = []
        for tokens, mask in zip(obs[TRANSITIONS_KEY], obs[MASK_KEY], strict=True):
            move = (1 - self.noise) * self._direction(tokens, mask) + self.noise * self.rng.uniform(-1, 1, 3)
            actions.append(np.r_[np.clip(move, -1, 1), 0.0])
        return np.array(actions, dtype=np.float32), None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--noise", type=float, nargs="+", default=[0.0, 0.3, 0.6])
    parser.add_argument("--n-tasks", type=int, default=20)
    parser.add_argument("--n-episodes", type=int, default=6, help="episodes per task (the window is cleared at each)")
    parser.add_argument("--output", required=True)
    args = parser.parse_args()
    probe = gym.make(ENV_ID)
    window_space, layout = probe.observation_space, probe.get_wrapper_attr("layout")  # the window wrapper's own layout
    probe.close()
    flags = ["--noise", *map(str, args.noise), "--n-tasks", str(args.n_tasks), "--n-episodes", str(args.n_episodes)]
    report: dict[str, Any] = {
        "env_id": ENV_ID,
        "command": "python benchmarks/analysis/window_controller.py " + " ".join([*flags, "--output", args.output]),
        "protocol": f"evaluate_meta: {args.n_tasks} held-out goals x {args.n_episodes} episodes, seed 0",
        "results": {},
    }
    for noise in args.noise:
        controller = WindowGradientController(window_space, layout, noise)  # type: ignore[arg-type]
        result = evaluate_meta(controller, ENV_ID, n_tasks=args.n_tasks, n_episodes=args.n_episodes)  # type: ignore[arg-type]
        assert result.success_per_episode is not None
        report["results"][str(noise)] = {
            "success_per_episode": result.success_per_episode,
            "returns_per_episode": result.returns_per_episode,
        }
        print(f"noise {noise}: held-out success {result.success_per_episode}, return {result.returns_per_episode}")
    Path(args.output).write_text(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
